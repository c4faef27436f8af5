"""``PseudoInverse``: the paper's tracking loop alone, eq. (53) through eq. (6) with b = 0."""

from __future__ import annotations

import numpy as np

from .base import Observation, Source


class PseudoInverse(Source):
    """q_dot = J^+ (target_vel + Kp (target - p(q))): the minimum-norm resolved-rate command (eqs. 6, 53).

    It tracks the path but knows nothing of the constraints: without a filter the arm leaves the allowed
    region wherever its natural self-motion takes it.

    Args:
        env: an smgym ``ArmEnv`` (possibly wrapped).
        Kp: position gain (1/s); default the scenario's controller Kp_max, or 5 for reach scenarios.
    """

    name = "pseudo-inverse"

    def joint_velocity(self, o: Observation) -> np.ndarray:
        return self.tracking(o).qdot
