"""The ``[[obstacles]]`` tables: each a name, a shape (sphere r, box size (3,), cylinder and capsule r and length,
all m; or mesh: file and scale (3,)), a position (3,) m, rpy (3,) rad (URDF order), collide (false: a keep-out zone)
and an optional ``[obstacles.motion]`` table (kind and its keys, ``smgym.geometry.motion``)."""

from __future__ import annotations

from pathlib import Path

from .errors import ScenarioError
from .files import data_path
from .reader import Reader

#: what each key of [[obstacles]] and their motion means: (unit, meaning); the manual's reference shows it
KEYS = {
    "obstacles[]": {
        "name": ("-", "the obstacle's name, for the distance constraints"),
        "shape": ("-", "its shape"),
        "r": ("m", "sphere, cylinder, capsule: the radius"),
        "length": ("m", "cylinder, capsule: the length"),
        "size": ("m", "box: the side lengths (3,)"),
        "file": ("path", "mesh: the mesh file (its convex hull)"),
        "scale": ("1", "mesh: the scale per axis (3,)"),
        "position": ("m", "its pose's origin (3,)"),
        "rpy": ("rad", "its pose's roll, pitch, yaw (URDF order)"),
        "collide": ("-", "false: a keep-out zone, no body for PyBullet's contacts"),
        "motion": ("table", "how it moves: ``[obstacles.motion]`` (default static)"),
    },
    "obstacles[].motion": {
        "kind": ("-", "static, linear, circular, waypoints or crossing (``smgym.geometry.motion``)"),
        "velocity": ("m/s", "linear: the velocity (3,)"),
        "center": ("m", "circular: the centre (3,)"),
        "axis": ("1", "circular: the rotation axis (3,)"),
        "points": ("m", "waypoints: the points visited (k, 3)"),
        "loop": ("-", "waypoints: back to the first after the last (default true)"),
        "speed": ("m/s", "circular, waypoints: the speed; crossing: [min, max], drawn per episode"),
        "low": ("m", "crossing: one corner of the box the path crosses"),
        "high": ("m", "crossing: the opposite corner"),
        "along": ("-", "crossing: the axis the path runs along, 0, 1 or 2 for x, y, z (default 1)"),
        "reverse": ("-", "crossing: start from the face at high instead of low (default false)"),
    },
}


_SIZES = {"sphere": ("r",), "box": ("size",), "cylinder": ("r", "length"), "capsule": ("r", "length")}


def read_obstacles(entries, file: Path) -> list:
    """[[obstacles]]: name, shape (sphere, box, cylinder, capsule with their sizes, or mesh: file, scale), position,
    rpy (rad, URDF order), and an optional [obstacles.motion] table (kind and its keys, smgym.geometry.motion)."""
    from ..geometry import make
    from ..geometry.motion import make_motion
    from ..geometry.obstacles import Obstacle
    from ..robots.transforms import pose, rpy

    if not isinstance(entries, list):
        raise ScenarioError(f"{file}: obstacles must be an array of tables ([[obstacles]])")
    out, seen = [], set()
    for i, e in enumerate(entries):
        r = Reader(e, f"obstacles[{i}]", str(file))
        name = r.text("name")
        if name in seen:
            raise r.err("name", f"repeated obstacle name {name!r}")
        seen.add(name)
        kind = r.text("shape", choices=("sphere", "box", "cylinder", "capsule", "mesh"))
        if kind == "mesh":
            from ..geometry.meshes import load_convex

            mesh = r.text("file")
            scale = r.vec("scale", 3, default=[1.0, 1.0, 1.0], gt=0)
            with r.building("file"):
                shape = load_convex(data_path(mesh, file), scale)
        else:
            size = {k: (r.vec(k, 3, gt=0) if k == "size" else r.num(k, gt=0)) for k in _SIZES[kind]}
            with r.building("shape"):
                shape = make(kind, **size)
        start = pose(r.vec("position", 3), rpy(*r.vec("rpy", 3, default=[0.0, 0.0, 0.0])))
        spec = r.raw("motion", None)
        with r.building("motion"):
            if spec is None:
                motion = make_motion("static", start)
            else:
                m = Reader(spec, f"{r.where}.motion", r.file)
                mkind = m.text("kind")
                params = {k: m.raw(k, None) for k in spec if k != "kind"}  # what the motion takes: make_motion
                motion = make_motion(mkind, start, **params)
        collide = r.raw("collide", True)  # false: a keep-out zone, no body for PyBullet's contacts
        if not isinstance(collide, bool):
            raise r.err("collide", f"expected true or false, got {collide!r}")
        r.done()
        out.append(Obstacle(name, shape, motion, collide))
    return out
