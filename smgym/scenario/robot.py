"""The ``[robot]`` table and its ``[[robot.points]]``: the model (planar: n links of L m; puma560; or a URDF file),
its joint limits (velocity rad/s, effort N m, acceleration rad/s^2), fixed_joints (rad or m), link_shapes and
link_radius (m), and extra characteristic points (a link and a fraction of it, or an offset in m)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..robots import JointLimits, Point, SerialChain, from_urdf, planar, puma560
from .files import data_path
from .inertials import with_inertials
from .reader import Reader

#: what each key of [robot] and [[robot.points]] means: (unit, meaning); the manual's reference shows it
KEYS = {
    "robot": {
        "model": ("-", "planar (n links of L), puma560 (Corke's DH table) or urdf (a URDF file)"),
        "n": ("-", "planar: the number of links"),
        "L": ("m", "planar: each link's length"),
        "wrist_to_flange": ("m", "puma560: the distance from the wrist centre to the flange"),
        "tool_length": ("m", "puma560: the tool's length beyond the flange"),
        "file": ("path", "urdf: the URDF, relative to the scenario file or ``pybullet_data:PATH``"),
        "base_link": ("-", "urdf: the chain's first link (default the URDF's root)"),
        "tip_link": ("-", "urdf: the chain's last link (default the URDF's only leaf)"),
        "link_shapes": ("-", "urdf: the links' collision shapes: their meshes, capsules around them, or axis capsules"),
        "link_radius": ("m", "the capsules' radius of a parametric model's generated URDF"),
        "inertials": ("path", "urdf: a TOML file of link masses (kg), centres (m) and inertias (kg m^2)"),
        "velocity": ("rad/s", "per joint: the speed limits v_max (default the URDF's)"),
        "effort": ("N m", "per joint: the motors' torque limits on PyBullet (default the URDF's)"),
        "acceleration": ("rad/s^2", "per joint: the velocity interface's acceleration limits"),
        "fixed_joints": ("rad or m", "joints held at a value, off the chain (a table: name = value)"),
        "points": ("array of tables", "extra characteristic points: ``[[robot.points]]``"),
    },
    "robot.points[]": {
        "name": ("-", "the point's name, for the task and the constraints"),
        "link": ("-", "the link it rides on (0 the base)"),
        "fraction": ("1", "the point at this fraction of the way from the link's origin to the next"),
        "offset": ("m", "or the point at this offset (3,) in the link's frame"),
    },
}


def read_robot(r: Reader, file: Path) -> tuple[SerialChain, Path | None, dict, float | None]:
    """[robot] of the scenario ``file``: the chain, its URDF (None for a parametric model), the fixed joints and the
    link radius (m, or None)."""
    model = r.text("model", choices=("planar", "puma560", "urdf"))
    urdf = link_radius = shapes = None
    if model == "planar":
        n, L = int(r.num("n", ge=1, integer=True)), r.num("L", gt=0)
        with r.building():
            robot = planar(n, L)
    elif model == "puma560":
        flange, tool = r.num("wrist_to_flange", 0.0, ge=0), r.num("tool_length", 0.0, ge=0)
        with r.building():
            robot = puma560(wrist_to_flange=flange, tool_length=tool)
    else:
        urdf = _urdf_file(r, file)
        base_link, tip_link = r.raw("base_link", None), r.raw("tip_link", None)
        with r.building():
            robot = from_urdf(urdf, base_link=base_link, tip_link=tip_link)
        if r.has("inertials"):
            urdf = with_inertials(r, urdf, file)
        # the distance rows' link shapes (smgym.geometry.links): the URDF's collisions, capsules holding them, or
        # capsules of link_radius about the chain's axis (joint origin to joint origin)
        from ..geometry.links import LINK_SHAPES

        shapes = r.text("link_shapes", "collisions", choices=LINK_SHAPES)
    if model != "urdf" or shapes == "axes":  # m: the generated URDF's link cylinders (and the collision capsules)
        link_radius = r.num("link_radius", None, gt=0)
    robot = _limits(r, robot)
    fixed = r.raw("fixed_joints", {})
    if not isinstance(fixed, Mapping):
        raise r.err("fixed_joints", f"expected a table of joint name = position, got {fixed!r}")
    fixed = {str(k): r.to_num(f"fixed_joints.{k}", v) for k, v in fixed.items()}
    robot = _points(r, robot)
    r.done()
    return robot, urdf, fixed, link_radius


def _urdf_file(r: Reader, file: Path) -> Path:
    """[robot] file: relative to the scenario file, or ``pybullet_data:PATH`` inside PyBullet's data."""
    path = data_path(r.text("file"), file)
    if not path.is_file():
        raise r.err("file", f"no URDF at {path}")
    return path


def _limits(r: Reader, robot: SerialChain) -> SerialChain:
    """[robot] velocity (rad/s), effort (N m) and acceleration (rad/s^2), one number or one per joint, override the
    model's limits (a model has no acceleration limits of its own: inf, Assumption 1)."""
    lim = robot.limits
    new = {}
    for key in ("velocity", "effort", "acceleration"):
        v = r.vec(key, default=None, gt=0)
        if v is None:
            continue
        if v.size == 1:
            v = np.full(robot.n, v[0])
        if v.shape != (robot.n,):
            raise r.err(key, f"expected one positive number or {robot.n}, got {v.tolist()}")
        new[key] = v
    if not new:
        return robot
    return robot.with_limits(JointLimits(lim.lower, lim.upper, new.get("velocity", lim.velocity),
                                         new.get("effort", lim.effort), new.get("acceleration", lim.acceleration)))


def _points(r: Reader, robot: SerialChain) -> SerialChain:
    """[[robot.points]]: name, link (0 = base .. n) and either fraction (0..1 along the link) or offset (3,) m in
    the link's frame; the chain with them added."""
    extra = r.raw("points", [])
    if not extra:
        return robot
    pts = list(robot.points)
    for i, spec in enumerate(extra):
        pr = Reader(spec, f"robot.points[{i}]", r.file)
        name, link = pr.text("name"), int(pr.num("link", ge=0, integer=True))
        if pr.has("fraction"):
            fraction = pr.num("fraction", ge=0, le=1)
            with pr.building("link"):
                pts.append(robot.point_along(name, link, fraction))
        else:
            offset = tuple(pr.vec("offset", 3))
            with pr.building("link"):
                pts.append(Point(name, link, offset))
        pr.done()
    with r.building("points"):
        return robot.with_points(pts)
