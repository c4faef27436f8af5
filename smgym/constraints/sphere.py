"""Inside or outside a sphere or circle (eqs. 55, 56): sigma = s (|d| / R - 1), d = the point's offset from
the centre (measured in the plane normal to ``axis`` for a circle), s = +1 inside, -1 outside. Dimensionless.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._checks import positive
from . import kernels
from .base import batch_views, default_names, rows
from .motion import Motion
from .points import PointConstraint


class Sphere(PointConstraint):
    """Points ``points`` inside (``inside=True``, eq. 55) or outside (eq. 56) a sphere of ``radius`` (m).

    ``center`` is (3,) or (k, 3) in m; a planar (x, y) centre gets z = 0.
    With ``axis`` (a unit vector) the distance is measured in the plane normal to it: a circle in that plane
    for a planar arm, a cylinder for a spatial one. With ``motion`` the centre moves (Sec. 4.6).
    """

    kind = "sphere"
    batched = True
    _rows = ("center", "radius", "sign", "axis")

    def __init__(
        self,
        points: Sequence[str | int],
        center,
        radius,
        *,
        inside: bool,
        axis=None,
        names: Sequence[str] | None = None,
        K=None,
        motion: Motion | None = None,
    ):
        label = ("inside_" if inside else "outside_") + ("sphere" if axis is None else "circle")
        super().__init__(points, default_names(label, points, names), K, motion)
        k = len(self.points)
        center = np.asarray(center, dtype=float)
        if center.shape[-1:] == (2,):  # a planar centre (x, y): z = 0
            center = np.concatenate([center, np.zeros(center.shape[:-1] + (1,))], axis=-1)
        self.center = rows(f"{label} center", center, k, 3)
        self.radius = rows(f"{label} radius", radius, k)
        for r in self.radius:
            positive(f"{label} radius", r)
        self.sign = np.full(k, 1.0 if inside else -1.0)
        if axis is None:
            self.axis = np.zeros((k, 3))
        else:
            a = rows(f"{label} axis", axis, k, 3)
            length = np.linalg.norm(a, axis=1)
            if np.any(length < 1e-12):
                raise ValueError(f"{label} axis must be non-zero, got {axis!r}")
            self.axis = a / length[:, None]

    def bind(self, robot) -> None:
        super().bind(robot)
        self._proj = np.eye(3) - self.axis[:, :, None] * self.axis[:, None, :]  # (k, 3, 3) onto a circle's plane
        self._inv = self.sign / self.radius

    def evaluate(self, kin, t, sigma, grad, dsdt) -> None:
        points, jac, _, t, sigma, grad, dsdt = batch_views(kin, t, sigma, grad, dsdt)
        disp, vel = self.motion.at(t) if self.motion.moving else (kernels.STILL, kernels.STILL)
        run = kernels.pick(kernels.sphere, kernels.sphere_parallel, len(sigma))
        run(points, jac, self._idx, self.center, self._proj, self._inv, self.sign, disp, vel, self.motion.moving,
            sigma, grad, dsdt)  # eqs. (55), (56)


def inside_sphere(points, center, radius, **kw) -> Sphere:
    """eq. (55) in 3-D."""
    return Sphere(points, center, radius, inside=True, **kw)


def outside_sphere(points, center, radius, **kw) -> Sphere:
    """eq. (56) in 3-D: a keep-out sphere."""
    return Sphere(points, center, radius, inside=False, **kw)


def inside_circle(points, center, radius, axis=(0.0, 0.0, 1.0), **kw) -> Sphere:
    """eq. (55): inside the circle of the plane normal to ``axis``."""
    return Sphere(points, center, radius, inside=True, axis=axis, **kw)


def outside_circle(points, center, radius, axis=(0.0, 0.0, 1.0), **kw) -> Sphere:
    """eq. (56): outside the circle of the plane normal to ``axis``."""
    return Sphere(points, center, radius, inside=False, axis=axis, **kw)
