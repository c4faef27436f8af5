"""The kinematic controller of Sec. 6.1, eq. (53): p_dot_d = dv/dlambda lambda_dot + K_p (p_ref - p).

Sec. 6.1 scales lambda_dot = f_AR lambda_dot_max and K_p = f_AR K_p_max. That equals f_AR times the command at
full rate, so ``command`` returns the full-rate p_dot_d and the supervisor multiplies the joint command by
f_AR (as Sec. 4.3 scales p_dot_d); the reference advances with lambda_dot = f_AR lambda_dot_max
(``smgym.control.tasks.TrackTask.advance``).
"""

from __future__ import annotations

import numpy as np

from .._checks import positive


def task_velocity(p: np.ndarray, p_ref: np.ndarray, v_ref: np.ndarray, Kp: float) -> np.ndarray:
    """eq. (53): p_dot_d = v_ref + K_p (p_ref - p) (m,) m/s, from the task position p, the reference p_ref (m,) m and
    its velocity v_ref (m,) m/s (any leading axes)."""
    return v_ref + Kp * (p_ref - p)


class KinematicController:
    """eq. (53) with gains K_p_max (1/s) and motion rate lambda_dot_max (rad/s)."""

    def __init__(self, Kp_max: float, lambda_dot_max: float):
        self.Kp_max = positive("Kp_max", Kp_max)
        self.lambda_dot_max = positive("lambda_dot_max", lambda_dot_max)

    def command(self, p: np.ndarray, p_ref: np.ndarray, dp_dlambda: np.ndarray) -> np.ndarray:
        """p_dot_d (m,) m/s at full rate (f_AR = 1) from p, p_ref (m,) m and dv/dlambda (m,) m/rad.

        e_p = p_ref - p, as in Sec. 6.1.
        """
        return task_velocity(p, p_ref, dp_dlambda * self.lambda_dot_max, self.Kp_max)
