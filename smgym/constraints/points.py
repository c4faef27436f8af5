"""The shared part of constraints on characteristic points (Sec. 4.5): which points, and their Jacobians."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..robots.chain import SerialChain
from .base import Constraint
from .motion import Motion


class PointConstraint(Constraint):
    """k constraints, each on one characteristic point, with an anchor that may move (``motion``)."""

    def __init__(self, points: Sequence[str | int], names, K, motion: Motion | None):
        super().__init__(names, K)
        self.points = tuple(points)
        self.motion = motion if motion is not None else Motion.static(len(self.points))
        if self.motion.velocity.shape[0] != len(self.points):
            raise ValueError(f"motion has {self.motion.velocity.shape[0]} rows for {len(self.points)} points")
        self._idx = np.zeros(0, dtype=np.int64)

    @classmethod
    def concat(cls, items: Sequence[PointConstraint]) -> PointConstraint:
        out = super().concat(items)
        out.points = tuple(p for i in items for p in i.points)
        out.motion = Motion.concat([i.motion for i in items])
        return out

    def bind(self, robot: SerialChain) -> None:
        super().bind(robot)
        self._idx = np.array([robot.point_index(p) for p in self.points], dtype=np.int64)
