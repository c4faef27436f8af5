"""The ``[[constraints]]`` tables: each a kind (half_space, inside/outside sphere or circle: points, normal/center
and offset/radius in m, an optional ``[constraints.motion]`` of velocity m/s, amplitude m, omega rad/s, phase rad;
joint_range: joints and max, mid and range, or lower and upper, rad; distance and self_collision: ``distance.py``),
with optional row names and K (s)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..constraints import ConstraintSet, HalfSpace, JointRange, Motion, Sphere
from ..robots import SerialChain
from .distance import Geometry, read_distance
from .reader import Reader, wrapped

#: what each key of [[constraints]] means: (unit, meaning); the manual's reference shows it
KEYS = {
    "constraints[]": {
        "kind": ("-", "what the rows are; distance and self_collision in ``smgym.scenario.distance``"),
        "names": ("-", "the rows' names (default from the kind and its points or joints)"),
        "K": ("s", "this constraint's K (one, or one per row); default the supervisor's"),
        "points": ("-", "the characteristic points each giving one row"),
        "normal": ("1", "half_space: the outward normal (3,); sigma = normal . p - offset"),
        "offset": ("m", "half_space: the plane's offset"),
        "center": ("m", "spheres and circles: the centre"),
        "radius": ("m", "spheres and circles: the radius"),
        "axis": ("1", "circles: the plane's normal (3,)"),
        "motion": ("table", "a moving plane, sphere or circle: ``[constraints.motion]``"),
        "joints": ("-", "joint_range: the joints, each one row"),
        "max": ("rad", "joint_range: |q| <= max (eqs. 57, 58)"),
        "mid": ("rad", "joint_range: the range's middle"),
        "range": ("rad", "joint_range: the range's width"),
        "lower": ("rad", "joint_range: the lower limits"),
        "upper": ("rad", "joint_range: the upper limits"),
    },
    "constraints[].motion": {
        "velocity": ("m/s", "a constant velocity (3,)"),
        "amplitude": ("m", "an oscillation's amplitude (3,)"),
        "omega": ("rad/s", "the oscillation's frequency"),
        "phase": ("rad", "the oscillation's phase"),
    },
}


KINDS = ("half_space", "inside_sphere", "outside_sphere", "inside_circle", "outside_circle", "joint_range",
         "distance", "self_collision")


def read_constraints(entries: list, file: Path, robot: SerialChain, geometry: Geometry,
                     default_K: float) -> ConstraintSet:
    """Every [[constraints]] entry, as one set (``default_K``, s, for the entries without their own K)."""
    fname = str(file)
    items = [read_constraint(Reader(e, f"constraints[{i}]", fname), geometry) for i, e in enumerate(entries)]
    with wrapped(f"{fname}: constraints"):
        return ConstraintSet(robot, items, default_K=default_K)


def _motion(r: Reader, count: int) -> Motion | None:
    spec = r.raw("motion", None)
    if spec is None:
        return None
    m = Reader(spec, f"{r.where}.motion", r.file)
    values = {"velocity": m.vec("velocity", 3, default=[0, 0, 0]),
              "amplitude": m.vec("amplitude", 3, default=[0, 0, 0]),
              "omega": m.num("omega", 0.0), "phase": m.num("phase", 0.0)}
    with m.building():
        motion = Motion(**values, count=count)
    m.done()
    return motion


def read_constraint(r: Reader, geometry: Geometry | None = None):
    kind = r.text("kind", choices=KINDS)
    names = r.texts("names", None)
    K = r.raw("K", None)
    K = None if K is None else (r.vec("K", gt=0) if isinstance(K, list) else r.num("K", gt=0))
    building = wrapped(f"{r.file}: {r.where} ({kind})")
    if kind in ("distance", "self_collision"):
        if geometry is None:
            raise r.err("kind", f"{kind} constraints need the scenario's geometry")
        c = read_distance(r, kind, geometry, names, K)
    elif kind == "joint_range":
        joints = r.texts("joints")
        if r.has("max"):  # eqs. (57), (58): |q| <= q_max
            q_max = r.vec("max", gt=0)
            with building:
                c = JointRange(joints, 0.0, q_max, names=names, K=K)
        elif r.has("range"):  # eq. (63)
            mid, motion_range = r.vec("mid"), r.vec("range", gt=0)
            with building:
                c = JointRange.from_range(joints, mid, motion_range, names=names, K=K)
        else:
            lower, upper = r.vec("lower"), r.vec("upper")
            if lower.shape == upper.shape and np.any(lower >= upper):
                raise r.err("upper", f"must exceed lower {lower.tolist()} in every joint, got {upper.tolist()}")
            with building:
                c = JointRange.from_limits(joints, lower, upper, names=names, K=K)
    else:
        points = r.texts("points")
        motion = _motion(r, len(points))
        if kind == "half_space":
            normal, offset = r.vec("normal", 3), r.vec("offset")
            with building:
                c = HalfSpace(points, normal, offset, names=names, K=K, motion=motion)
        else:
            inside = kind.startswith("inside")
            axis = r.vec("axis", 3, default=[0, 0, 1]) if kind.endswith("circle") else None
            center, radius = r.vec("center"), r.vec("radius", gt=0)
            with building:
                c = Sphere(points, center, radius, inside=inside, axis=axis, names=names, K=K, motion=motion)
    r.done()
    return c
