"""Joint range: sigma = |q_j - q_mid| / (range / 2) - 1 <= 0 (eqs. 57, 58, 63). Dimensionless."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._checks import positive
from ..robots.chain import SerialChain
from . import kernels
from .base import Constraint, batch_views, default_names, rows


class JointRange(Constraint):
    """Joints ``joints`` within ``mid`` +/- ``half_range`` (rad).

    Eq. (57) |q2| <= q2max is ``JointRange(["q2"], mid=0, half_range=q2max)``; eq. (63) uses
    ``half_range = range / 2`` (see ``from_range``).
    """

    kind = "joint_range"
    batched = True
    _rows = ("mid", "half_range")

    def __init__(
        self,
        joints: Sequence[str | int],
        mid,
        half_range,
        *,
        names: Sequence[str] | None = None,
        K=None,
    ):
        super().__init__(default_names("joint_range", joints, names), K)
        self.joints = tuple(joints)
        k = len(self.joints)
        self.mid = rows("joint mid position", mid, k)
        self.half_range = rows("joint half range", half_range, k)
        for h in self.half_range:
            positive("joint half range", h)
        self._cols = np.zeros(0, dtype=int)

    @classmethod
    def from_range(cls, joints, mid, motion_range, **kw) -> JointRange:
        """eq. (63): mid position and maximum range of motion Delta q_max (rad)."""
        return cls(joints, mid, np.asarray(motion_range, dtype=float) / 2.0, **kw)

    @classmethod
    def from_limits(cls, joints, lower, upper, **kw) -> JointRange:
        """Lower and upper joint limits (rad)."""
        lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        return cls(joints, (lo + hi) / 2.0, (hi - lo) / 2.0, **kw)

    @classmethod
    def concat(cls, items: Sequence[JointRange]) -> JointRange:
        out = super().concat(items)
        out.joints = tuple(j for i in items for j in i.joints)
        return out

    def bind(self, robot: SerialChain) -> None:
        super().bind(robot)
        self._cols = np.array([robot.joint_index(j) for j in self.joints], dtype=np.int64)
        self._inv = 1.0 / self.half_range

    def evaluate(self, kin, t, sigma, grad, dsdt) -> None:
        _, _, q, _, sigma, grad, dsdt = batch_views(kin, t, sigma, grad, dsdt)
        run = kernels.pick(kernels.joint, kernels.joint_parallel, len(sigma))
        run(q, self._cols, self.mid, self._inv, sigma, grad, dsdt)  # eqs. (57), (58), (63)
