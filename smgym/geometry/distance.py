"""Signed distance between two placed shapes through python-fcl, with its witness points and normal.

A fresh ``DistanceResult`` per query (a reused one keeps the minimum of earlier queries, so its nearest points go
stale). Two requests: python-fcl 0.7's signed mode sends every pair through libccd (GJK/EPA), whose tolerance leaves
separated round pairs off by up to ~2e-4 m (measured: capsule-capsule 2.4e-4 m at a 2.6 cm gap), while the unsigned
mode uses fcl's closed-form solvers where it has them (sphere-sphere, sphere-capsule, capsule-capsule, sphere-box;
exact to rounding) but gives no depth for an overlap. So the unsigned query first, and the signed one (d < 0 and
the deepest points) only when that finds no gap.
"""

from __future__ import annotations

import numpy as np

from .shapes import Shape

_REQUESTS = None


def _requests():
    """(unsigned, signed) python-fcl distance requests, both with the nearest points."""
    global _REQUESTS
    if _REQUESTS is None:
        import fcl

        _REQUESTS = (fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=False),
                     fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True))
    return _REQUESTS


class Body:
    """A shape placed in the world: a python-fcl collision object whose pose is set by ``place``."""

    def __init__(self, shape: Shape, pose: np.ndarray | None = None):
        import fcl

        self.shape = shape
        self.obj = fcl.CollisionObject(shape.fcl(), fcl.Transform())
        self.pose = np.eye(4)
        if pose is not None:
            self.place(pose)

    def place(self, pose: np.ndarray) -> None:
        """Put the shape's frame at ``pose`` (4, 4) in the world."""
        self.pose = pose
        self.obj.setRotation(pose[:3, :3])
        self.obj.setTranslation(pose[:3, 3])

    @property
    def center(self) -> np.ndarray:
        return self.pose[:3, 3]


def signed_distance(a: Body, b: Body) -> tuple[float, np.ndarray, np.ndarray]:
    """(d, p_a, p_b): the signed distance (m; < 0 when they overlap) and the witness points (3,) on ``a`` and on
    ``b`` in the world frame (the closest points, or the deepest ones when they overlap).

    Two spheres are computed here in closed form: python-fcl 0.7's sphere-sphere signed distance never returns
    when their centres (nearly) coincide."""
    import fcl

    if a.shape.kind == "sphere" and b.shape.kind == "sphere":
        return _spheres(a, b)
    unsigned, signed = _requests()
    res = fcl.DistanceResult()
    d = fcl.distance(a.obj, b.obj, unsigned, res)
    if not d > 0.0:  # touching or penetrating (or NaN): the signed query gives the depth and the deepest points
        res = fcl.DistanceResult()
        d = fcl.distance(a.obj, b.obj, signed, res)
    pa, pb = res.nearest_points
    return float(d), np.asarray(pa, dtype=float), np.asarray(pb, dtype=float)


def _spheres(a: Body, b: Body) -> tuple[float, np.ndarray, np.ndarray]:
    """Two spheres: d = |c_b - c_a| - r_a - r_b, witnesses c_a + r_a u and c_b - r_b u along u = (c_b - c_a) / |.|
    (z for coincident centres), so that p_b - p_a = d u for either sign of d, as fcl orders them."""
    ca, cb = a.center, b.center
    v = cb - ca
    dist = float(np.sqrt(v @ v))
    u = v / dist if dist > 0.0 else np.array([0.0, 0.0, 1.0])
    return dist - a.shape.r - b.shape.r, ca + a.shape.r * u, cb - b.shape.r * u


def normal(d: float, pa: np.ndarray, pb: np.ndarray, a: Body, b: Body) -> np.ndarray:
    """The unit direction (3,) in which moving ``b`` away from ``a`` increases d: (p_b - p_a) / d, which holds for
    both signs of d (overlapping witnesses are ordered the other way); where |p_b - p_a| vanishes (touching), the
    direction from a's centre to b's."""
    v = pb - pa
    n2 = float(v @ v)
    if n2 > 1e-18:
        return v * (np.sign(d) / np.sqrt(n2)) if d != 0.0 else v / np.sqrt(n2)
    v = b.center - a.center
    n2 = float(v @ v)
    return v / np.sqrt(n2) if n2 > 0.0 else np.array([0.0, 0.0, 1.0])
