"""``GradientProjection``: the gradient projection method (GPM) of Sec. 2.3, eqs. (6), (9), (10)."""

from __future__ import annotations

import math

import numpy as np

from .base import Observation, Source

INDICES = ("joint-limits", "reference")


def _wrap(d: np.ndarray, wrapped: np.ndarray) -> np.ndarray:
    """Angle differences of the joints ``wrapped`` mapped to [-pi, pi) (the others unchanged)."""
    return np.where(wrapped, np.remainder(d + math.pi, 2 * math.pi) - math.pi, d)


class GradientProjection(Source):
    """q_dot = J^+ p_dot_d + B b_c with b_c = -k grad H(q) (eqs. 6, 9): H decreases in the task's null space.

    Indices:
        "joint-limits": H = 1/(2n) sum_i ((q_i - qbar_i) / (q_max,i - q_min,i))^2, qbar the mid-range.
            Ranges come from the robot's limits where finite, else from the scenario's joint_range constraints
            (mid +/- half range; the tightest when several name a joint), else qbar = 0 and a 2 pi range.
            grad H_i = (q_i - qbar_i) / (n (q_max,i - q_min,i)^2), so k of order n (range)^2 s^-1 gives a
            null-space pull of about 1 rad/s per rad of offset.
        "reference": H = 1/2 ||q - q_ref||^2 (eq. 10 with W_s = I), q_ref default the scenario's q0;
            grad H = q - q_ref (rad), so k is a rate (1/s).

    For joints without limits (observed wrapped to [-pi, pi]) the offsets q - qbar, q - q_ref are wrapped too.
    H is dimensionless ("joint-limits") or rad^2 ("reference"); b_c is rad/s.

    Args:
        env: an smgym ``ArmEnv`` (possibly wrapped).
        Kp: position gain (1/s); default as ``PseudoInverse``.
        k: gain k_s of eq. (9), >= 0.
        index: "joint-limits" or "reference".
        q_ref: reference configuration (n,) rad for "reference" (default scenario.q0).
    """

    name = "gradient-projection"

    def __init__(self, env, Kp: float | None = None, k: float = 1.0, index: str = "joint-limits", q_ref=None):
        super().__init__(env, Kp)
        k = float(k)
        if not (math.isfinite(k) and k >= 0.0):
            raise ValueError(f"k must be a finite gain >= 0, got {k}")
        if index not in INDICES:
            raise ValueError(f"unknown index {index!r}; valid indices are {list(INDICES)}")
        self.k, self.index = k, index
        n = self.n
        if index == "reference":
            q_ref = self.scenario.q0 if q_ref is None else q_ref
            q_ref = np.asarray(q_ref, dtype=float)
            if q_ref.shape != (n,) or not np.all(np.isfinite(q_ref)):
                raise ValueError(f"q_ref must be {n} finite joint positions (rad), got {q_ref!r}")
            self.center, self.scale = q_ref.copy(), np.ones(n)
        else:
            if q_ref is not None:
                raise ValueError('q_ref is for index="reference"; "joint-limits" uses the mid-range')
            self.center, self.span = self._ranges()
            self.scale = 1.0 / (n * self.span**2)  # grad H = scale * (q - qbar)

    def _ranges(self) -> tuple[np.ndarray, np.ndarray]:
        """qbar (n,) and q_max - q_min (n,) rad, as the class docstring says."""
        lim = self.robot.limits
        finite = np.isfinite(lim.lower) & np.isfinite(lim.upper)
        lo, hi = np.where(finite, lim.lower, -math.pi), np.where(finite, lim.upper, math.pi)
        mid, span = (lo + hi) / 2.0, hi - lo  # 0 and 2 pi where the robot has no limits
        from_constraint = np.zeros(self.n, dtype=bool)
        for g in self.constraints.groups:
            if g.kind != "joint_range":
                continue
            for j, m, h in zip(g.joints, g.mid, g.half_range):
                i = self.robot.joint_index(j)
                if finite[i] or (from_constraint[i] and 2 * h >= span[i]):
                    continue
                mid[i], span[i], from_constraint[i] = m, 2 * h, True
        return mid, span

    def offset(self, q: np.ndarray) -> np.ndarray:
        """q - qbar (or q - q_ref) (n,) rad, wrapped for joints without limits."""
        return _wrap(np.asarray(q, dtype=float) - self.center, self.wrapped)

    def H(self, q: np.ndarray) -> float:
        """The performance index at q (n,) rad."""
        d = self.offset(q)
        if self.index == "reference":
            return 0.5 * float(d @ d)
        return float(np.sum((d / self.span) ** 2)) / (2 * self.n)

    def grad_H(self, q: np.ndarray) -> np.ndarray:
        """grad H (n,) at q: rad^-1 ("joint-limits") or rad ("reference")."""
        return self.scale * self.offset(q)

    def b_c(self, q: np.ndarray) -> np.ndarray:
        """The performance vector b_c = -k grad H (n,) rad/s of eq. (9)."""
        return -self.k * self.grad_H(q)

    def joint_velocity(self, o: Observation) -> np.ndarray:
        tr = self.tracking(o)
        return tr.qdot + tr.resolution.B @ self.b_c(o.q)
