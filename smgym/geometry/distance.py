"""Signed distance between two placed shapes through python-fcl, with its witness points and normal.

A fresh ``DistanceResult`` per query (a reused one keeps the minimum of earlier queries, so its nearest points go
stale). A separated pair is asked without signed distance, where python-fcl uses its closed forms for primitive
pairs (sphere, capsule, box: exact to 1e-16, where its signed GJK/EPA path is off by up to 1e-6 m, which finite
differences of sigma would see); a penetrating pair (reported as -1 by that query) is asked again with signed
distance on, for d < 0 and its deepest points.
"""

from __future__ import annotations

import numpy as np

from .shapes import Shape

_REQUESTS: list = []


def _requests():
    """(unsigned, signed) distance requests, both with nearest points."""
    if not _REQUESTS:
        import fcl

        _REQUESTS.extend(fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=signed)
                         for signed in (False, True))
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
    ``b`` in the world frame (the closest points, or the deepest ones when they overlap)."""
    import fcl

    unsigned, signed = _requests()
    res = fcl.DistanceResult()
    d = fcl.distance(a.obj, b.obj, unsigned, res)
    if d <= 0.0:  # touching or penetrating: the signed query gives the depth and the deepest points
        res = fcl.DistanceResult()
        d = fcl.distance(a.obj, b.obj, signed, res)
    pa, pb = res.nearest_points
    return float(d), np.asarray(pa, dtype=float), np.asarray(pb, dtype=float)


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
