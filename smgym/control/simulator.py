"""The kinematic framework (Assumption 1): the joints follow the command exactly, q_dot = q_dot_d,
integrated by Euler over one sampling period (``euler``: one arm or B arms, with or without hard stops), and the
environment's kinematic backend built on it (``KinematicBackend``)."""

from __future__ import annotations

import numpy as np


def euler(q: np.ndarray, qdot: np.ndarray, dt: float, lower: np.ndarray | None = None,
          upper: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """q + dt q_dot for joint positions ``q`` (..., n) rad and velocities ``qdot`` (..., n) rad/s over ``dt`` s.

    With position limits ``lower``, ``upper`` (n,) rad as hard stops, a joint that would pass its limit stops on it
    and moved at (q_limit - q) / dt instead. Returns (the new q, the velocity each joint really moved with, the mask
    of joints that hit a limit, or None when none did); fresh arrays.
    """
    nxt = qdot * dt
    nxt += q
    if lower is None:
        return nxt, np.array(qdot, dtype=float), None
    hit = nxt > upper
    hit |= nxt < lower
    if not hit.any():
        return nxt, np.array(qdot, dtype=float), None
    np.clip(nxt, lower, upper, out=nxt)
    moved = np.where(hit, (nxt - q) / dt, qdot)
    return nxt, moved, hit


class KinematicBackend:
    """Assumption 1 of the paper, q_dot = q_dot_d, integrated by Euler: q <- q + dt q_dot (exact, fast).

    Finite position limits (``lower``, ``upper``, rad) act as hard stops, as PyBullet's joint limits do: a joint
    that would pass its limit stops on it, and ``read`` reports the velocity it really moved with over the period,
    (q_limit - q_before) / dt (0 for a joint already resting on its limit), not the command. Every other joint
    reports the command, so on both backends the reported velocity is the one that moved q over the last period
    (PyBullet integrates semi-implicitly: q_k+1 = q_k + dt q_dot_k+1). ``clamped`` counts the joint-periods cut
    short by a limit since the reset.
    """

    name = "kinematic"
    client = None

    def __init__(self, n: int, dt: float, lower: np.ndarray | None = None, upper: np.ndarray | None = None):
        self.n, self.dt = int(n), float(dt)
        self.q = np.zeros(self.n)
        self.qdot = np.zeros(self.n)
        self.clamped = 0
        lo = np.full(self.n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        hi = np.full(self.n, np.inf) if upper is None else np.asarray(upper, dtype=float)
        limited = bool(np.isfinite(lo).any() or np.isfinite(hi).any())
        self._lo, self._hi = (lo, hi) if limited else (None, None)

    def reset(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        self.q[:] = q
        self.qdot[:] = 0.0 if qdot is None else qdot
        self.clamped = 0

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.qdot.copy()

    def apply(self, qdot: np.ndarray) -> None:
        self.q, self.qdot, hit = euler(self.q, qdot, self.dt, self._lo, self._hi)  # hard stops at the limits
        if hit is not None:
            self.clamped += int(np.count_nonzero(hit))

    def close(self) -> None:
        pass
