"""The ``[render]`` and ``[plot]`` tables: how a run is shown. [render] is the camera of the renders and GIFs (keys of
``smgym.envs.render.Camera``, m and degrees, read there); [plot] the figures' options (joints, frames, trace_points)."""

from __future__ import annotations

from collections.abc import Mapping

from ..robots import SerialChain
from .errors import ScenarioError
from .reader import Reader

#: what each key of [plot] means: (unit, meaning); the manual's reference shows it
KEYS = {"plot": {
    "joints": ("-", "the joint plot: raw (Fig. 9) or normalized (Fig. 12)"),
    "frames": ("-", "arm snapshots in the motion figure (Figs. 10a-b)"),
    "trace_points": ("-", "the points whose paths are drawn (Fig. 13)"),
}}


def read_render(table, file: str) -> dict:
    """[render], checked only to be a table (``smgym.envs.render`` reads its keys)."""
    if not isinstance(table, Mapping):
        raise ScenarioError(f"{file}: [render] must be a table, got {table!r}")
    return dict(table)


def read_plot(r: Reader, robot: SerialChain) -> dict:
    """[plot]: joints ("raw", Fig. 9, or "normalized", Fig. 12), frames (Figs. 10a-b), trace_points (Fig. 13)."""
    out = {}
    if r.has("joints"):
        out["joints"] = r.text("joints", choices=("raw", "normalized"))
    if r.has("frames"):
        out["frames"] = int(r.num("frames", ge=1, integer=True))
    if r.has("trace_points"):
        out["trace_points"] = r.texts("trace_points")
        with r.building("trace_points"):
            for p in out["trace_points"]:
                robot.point_index(p)
    r.done()
    return out
