"""The kinematic framework (Assumption 1): the joints follow the command exactly, q_dot = q_dot_d,
integrated by Euler over one sampling period (``euler``: B arms at once, with their speed limits and hard stops), and
the environments' kinematic backend of B arms built on it (``KinematicBackend``)."""

from __future__ import annotations

import numpy as np

from . import kernels


def euler(q: np.ndarray, qdot: np.ndarray, dt: float, lower: np.ndarray, upper: np.ndarray, vmax: np.ndarray,
          running: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One period of Assumption 1 for B robots: q (B, n) rad and the filter's q_dot (B, n) rad/s, limited to +-vmax
    (n,), then q + dt q_dot over ``dt`` s with the position limits ``lower``, ``upper`` (n,) rad (+-inf where none) as
    hard stops: a joint that would pass its limit stops on it and moved at (q_limit - q) / dt instead. Robots not
    ``running`` (B,) bool stay where they are. Returns fresh arrays: the new q (B, n), the velocity each joint really
    moved with (B, n; a robot not running keeps 0), whether the speed limit cut each robot's velocity (B,) and how
    many of its joints hit a limit (B,). Compiled (``smgym.control.kernels.joint_step``)."""
    B, n = q.shape
    q_out, moved = np.empty((B, n)), np.zeros((B, n))
    clipped, hits = np.empty(B, dtype=np.bool_), np.empty(B, dtype=np.int64)
    if running is None:
        running = np.ones(B, dtype=np.bool_)
    kernels.joint_step(q, qdot, vmax, dt, lower, upper, running, q_out, moved, clipped, hits)
    return q_out, moved, clipped, hits


class KinematicBackend:
    """Assumption 1 of the paper for B arms, q_dot = q_dot_d, integrated by Euler: q <- q + dt q_dot (exact, fast).

    Finite position limits (``lower``, ``upper``, rad) act as hard stops, as PyBullet's joint limits do: a joint
    that would pass its limit stops on it, and ``read`` reports the velocity it really moved with over the period,
    (q_limit - q_before) / dt (0 for a joint already resting on its limit), not the command. Every other joint
    reports the command, so on both backends the reported velocity is the one that moved q over the last period
    (PyBullet integrates semi-implicitly: q_k+1 = q_k + dt q_dot_k+1). ``clamped`` (B,) counts the joint-periods cut
    short by a limit since each robot's reset.

    Args:
        n: joints; dt: the period (s); lower, upper: position limits (n,) rad (None: none); robots: B.
    """

    name = "kinematic"
    client = None

    def __init__(self, n: int, dt: float, lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                 robots: int = 1):
        self.n, self.dt, self.B = int(n), float(dt), int(robots)
        self.q, self.qdot = np.zeros((self.B, self.n)), np.zeros((self.B, self.n))
        self.clamped = np.zeros(self.B, dtype=np.int64)
        self._lo = np.full(self.n, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        self._hi = np.full(self.n, np.inf) if upper is None else np.asarray(upper, dtype=float)
        self._free = np.full(self.n, np.inf)  # no speed limit here: the loop has applied it
        self._all = np.ones(self.B, dtype=np.bool_)
        self._clipped, self._hits = np.empty(self.B, dtype=np.bool_), np.empty(self.B, dtype=np.int64)

    def reset(self, q: np.ndarray, qdot: np.ndarray | None = None, mask: np.ndarray | None = None) -> None:
        """The robots ``mask`` (B,) bool (default all) to q (B, n) rad and qdot (B, n) rad/s (default 0)."""
        m = self._all if mask is None else mask
        q_new, v_new = self.q.copy(), self.qdot.copy()
        q_new[m] = np.asarray(q, dtype=float)[m]
        v_new[m] = 0.0 if qdot is None else np.asarray(qdot, dtype=float)[m]
        self.q, self.qdot = q_new, v_new
        self.clamped[m] = 0

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """q (B, n) rad and q_dot (B, n) rad/s (new arrays every period: ``apply`` replaces them)."""
        return self.q, self.qdot

    def apply(self, qdot: np.ndarray, running: np.ndarray | None = None) -> None:
        """One period with the velocities qdot (B, n) rad/s for the robots ``running`` (B,) bool (default all; the
        others stay as they are)."""
        run = self._all if running is None else running
        qdot = np.asarray(qdot, dtype=float)
        B, n = self.q.shape
        q, moved = np.empty((B, n)), self.qdot.copy()  # (a robot not running keeps its velocity)
        kernels.joint_step(self.q, qdot, self._free, self.dt, self._lo, self._hi, run, q, moved, self._clipped,
                           self._hits)  # Euler, with the hard stops
        self.q, self.qdot = q, moved
        self.clamped += self._hits

    def close(self) -> None:
        pass
