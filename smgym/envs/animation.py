"""Animations of a case study: the recorded joint trajectory replayed in PyBullet, written as a GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p

from .backends import connect_arm
from .viewer import build_scene


def frames(trace, *, fps: float = 20.0, width: int = 400, height: int = 300) -> list[np.ndarray]:
    """Images (height, width, 3) uint8 of ``trace`` (a ``casestudy.Trace``) at ``fps`` frames per simulated s."""
    sc = trace.scenario
    client, arm = connect_arm(sc)
    try:
        drawing, camera = build_scene(client, sc, width=width, height=height)
        times = np.arange(0.0, trace.t[-1] + 1e-9, 1.0 / fps)
        idx = np.minimum(np.searchsorted(trace.t, times), trace.steps - 1)
        out = []
        for k in idx:
            arm.reset(trace.q[k])
            drawing.update(float(trace.t[k]))
            out.append(camera.capture(client, drawing))
        return out
    finally:
        p.disconnect(client)


def write_gif(trace, path: str | Path, *, fps: float = 20.0, width: int = 400, height: int = 300) -> Path:
    """Write ``trace`` as an animated GIF at ``path`` (real time: ``fps`` frames per simulated second)."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = np.stack(frames(trace, fps=fps, width=width, height=height))
    iio.imwrite(path, images, extension=".gif", duration=1000.0 / fps, loop=0)  # duration per frame in ms
    return path
