"""Inside or outside a sphere or circle (eqs. 55, 56): sigma = s (|d| / R - 1), d = the point's offset from
the centre (measured in the plane normal to ``axis`` for a circle), s = +1 inside, -1 outside. Dimensionless.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._checks import positive
from .base import Plan, Step, default_names, rows
from .motion import Motion
from .points import PointConstraint

_TINY = 1e-12


class Sphere(PointConstraint):
    """Points ``points`` inside (``inside=True``, eq. 55) or outside (eq. 56) a sphere of ``radius`` (m).

    ``center`` is (3,) or (k, 3) in m; a planar (x, y) centre gets z = 0.
    With ``axis`` (a unit vector) the distance is measured in the plane normal to it: a circle in that plane
    for a planar arm, a cylinder for a spatial one. With ``motion`` the centre moves (Sec. 4.6).
    """

    kind = "sphere"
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

    def layout(self) -> tuple[int, int]:
        return 3 * len(self), 0  # the offsets d, (k, 3)

    def compile(self, plan: Plan, span: slice, aux: slice, extra: slice) -> Step | None:
        k = len(self)
        # d = P_r (p - c_r) in auxiliary rows of y, P_r = I - a a^T projecting onto a circle's plane (I for a sphere)
        proj = np.eye(3) - self.axis[:, :, None] * self.axis[:, None, :]  # (k, 3, 3), symmetric
        r = np.arange(aux.start, aux.stop).reshape(k, 3)
        plan.L[r[:, :, None], plan.point_cols(self._idx)[:, None, :]] = proj
        plan.L[r, plan.one] = -np.einsum("kij,kj->ki", proj, self.center)
        plan.uses_points = True
        d = plan.y[aux]  # (3 k,): d_1, d_2, ...
        d3 = d.reshape(k, 3)
        sigma, dsdt = plan.sigma[span], plan.dsdt[span]
        square = np.empty(3 * k)
        norm = np.empty(3 * k)  # |d_r| repeated over row r's three coordinates, then s / (R |d_r|)
        norm_r = norm[::3]
        sums = np.kron(np.eye(k), np.ones((3, 3)))  # sums each row's three squares, in every coordinate
        inv = self.sign / self.radius
        inv3 = np.repeat(inv, 3)
        sign = self.sign
        tiny = np.full(3 * k, _TINY)
        W_flat = plan.W_flat
        # the gradient row s/(R |d|) d^T J (d^T P_r = d^T as P_r is a symmetric projector): its weights go to
        # the point's three columns of W
        w_at = (np.arange(span.start, span.stop)[:, None] * plan.W.shape[1] + plan.point_cols(self._idx)).ravel()
        motion = self.motion if self.motion.moving else None
        plan.moving |= motion is not None

        def step(t: float) -> None:
            if motion is not None:  # the centre moves by disp(t) (Sec. 4.6)
                disp, vel = motion.at(t)
                np.subtract(d3, np.einsum("kij,kj->ki", proj, disp), out=d3)
            np.square(d, out=square)
            np.dot(sums, square, out=norm)
            np.sqrt(norm, out=norm)
            np.multiply(inv, norm_r, out=sigma)
            np.subtract(sigma, sign, out=sigma)  # eqs. (55), (56): s (|d| / R - 1)
            # at the centre the gradient is undefined (and far from the boundary): use |d| >= tiny
            np.maximum(norm, tiny, out=norm)
            np.divide(inv3, norm, out=norm)
            np.multiply(d, norm, out=d)
            W_flat[w_at] = d
            if motion is not None:
                dsdt[:] = -(d3 * vel).sum(axis=1)

        return step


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
