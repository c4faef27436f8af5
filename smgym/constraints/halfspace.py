"""Half-space bound to a point: sigma = n^T p - c <= 0 with a unit normal n (eqs. 60-62), in metres."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import kernels
from .base import batch_views, default_names, rows
from .motion import Motion
from .points import PointConstraint


class HalfSpace(PointConstraint):
    """Points ``points`` must stay on the side n^T p <= offset of a plane (any normal; it is normalised).

    Eq. (60) sigma = y - y_a is ``normal=(0, 1, 0), offset=y_a``; eq. (61) is ``normal=(0, -1, 0),
    offset=-y_b``. With ``motion`` the plane translates: sigma = n^T (p - d(t)) - offset.
    """

    kind = "half_space"
    batched = True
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

    def evaluate(self, kin, t, sigma, grad, dsdt) -> None:
        points, jac, _, t, sigma, grad, dsdt = batch_views(kin, t, sigma, grad, dsdt)
        disp, vel = self.motion.at(t) if self.motion.moving else (kernels.STILL, kernels.STILL)
        run = kernels.pick(kernels.half_space, kernels.half_space_parallel, len(sigma))
        run(points, jac, self._idx, self.normal, self.offset, disp, vel, self.motion.moving, sigma, grad,
            dsdt)  # eqs. (60)-(62)
