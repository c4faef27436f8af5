"""Half-space bound to a point: sigma = n^T p - c <= 0 with a unit normal n (eqs. 60-62), in metres."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .base import Plan, Step, default_names, rows
from .motion import Motion
from .points import PointConstraint


class HalfSpace(PointConstraint):
    """Points ``points`` must stay on the side n^T p <= offset of a plane (any normal; it is normalised).

    Eq. (60) sigma = y - y_a is ``normal=(0, 1, 0), offset=y_a``; eq. (61) is ``normal=(0, -1, 0),
    offset=-y_b``. With ``motion`` the plane translates: sigma = n^T (p - d(t)) - offset.
    """

    kind = "half_space"
    _rows = ("normal", "offset")

    def __init__(
        self,
        points: Sequence[str | int],
        normal,
        offset,
        *,
        names: Sequence[str] | None = None,
        K=None,
        motion: Motion | None = None,
    ):
        super().__init__(points, default_names("half_space", points, names), K, motion)
        k = len(self.points)
        nrm = rows("half-space normal", normal, k, 3)
        length = np.linalg.norm(nrm, axis=1)
        if np.any(length < 1e-12):
            raise ValueError(f"half-space normal must be non-zero, got {normal!r}")
        self.normal = nrm / length[:, None]
        self.offset = rows("half-space offset", offset, k) / length

    def compile(self, plan: Plan, span: slice, aux: slice, extra: slice) -> Step | None:
        # eqs. (60)-(62): sigma = n^T p - offset and grad = n^T J, both affine: a row of L and a row of W
        r = np.arange(span.start, span.stop)[:, None]
        cols = plan.point_cols(self._idx)
        plan.L[r, cols] = self.normal
        plan.L[r[:, 0], plan.one] = -self.offset
        plan.W[r, cols] = self.normal
        plan.uses_points = True
        if not self.motion.moving:
            return None
        plan.moving = True
        sigma, dsdt, normal, motion = plan.sigma[span], plan.dsdt[span], self.normal, self.motion

        def step(t: float) -> None:  # the plane moves by d(t): sigma -= n^T d(t), d sigma / dt = -n^T v(t)
            d, v = motion.at(t)
            np.subtract(sigma, (normal * d).sum(axis=1), out=sigma)
            dsdt[:] = -(normal * v).sum(axis=1)

        return step
