"""What the joints can do in one control period: a joint velocity interface with speed and acceleration limits.

A real arm's velocity interface does not jump to a commanded velocity: like libfranka's ``limitRate``, it moves
each joint's velocity from the last one it applied by at most a_max dt per period, within +- v_max:

    q_dot_k = clip(q_dot_cmd, max(q_dot_k-1 - a_max dt, -v_max), min(q_dot_k-1 + a_max dt, v_max))

``RateLimiter`` is that interface, used twice with the same formula: by the environment, between the filter and
the motors (``actuation="limited"``), and by a filter that knows the limits, to predict the velocity the joints
will really reach. ``RateLimiter.braking_phi`` (the sliding-mode filter's surface, eq. 39) and ``braking_K`` (the
same relation as an approach parameter, for the QP's rows) leave a constraint room to stop under them. The loops
over joints and rows are compiled (``smgym.control.kernels``).
"""

from __future__ import annotations

import numpy as np

from . import kernels

ACTUATION = ("ideal", "limited")
BRAKE_SHARE = 0.5  # the default share of the joints' braking that a braking-aware K counts on (measured choice)


class RateLimiter:
    """Per-joint speed and acceleration limits on a velocity command, one control period at a time.

    Args:
        velocity: speed limits v_max (n,) rad/s.
        acceleration: acceleration limits a_max (n,) rad/s^2 (finite, > 0).
        dt: control period (s).
        robots: None for one arm, or B: the interface of B arms at once (``last`` (B, n), ``limited`` (B,); ``box``,
            ``reachable``, ``apply`` and ``reset`` take the leading robot axis, the filters' methods do not).

    Attributes:
        last: the velocity applied in the last period (n,) rad/s.
        actual: the last measured velocity (n,) rad/s (``measured``; ``last`` until one is noted).
        limited: periods since the reset in which some joint's command was cut.
    """

    def __init__(self, velocity: np.ndarray, acceleration: np.ndarray, dt: float, robots: int | None = None):
        self.vmax = np.asarray(velocity, dtype=float)
        self.acceleration = np.asarray(acceleration, dtype=float)
        n = self.vmax.size
        if self.acceleration.shape != (n,) or not np.all(np.isfinite(self.acceleration)) \
                or np.any(self.acceleration <= 0.0):
            raise ValueError(f"acceleration limits must be {n} finite positive numbers (rad/s^2), got "
                             f"{self.acceleration.tolist()}; set [robot] acceleration in the scenario")
        self.dt = float(dt)
        self.step = self.acceleration * self.dt  # rad/s per period
        self.robots = robots
        shape = (n,) if robots is None else (int(robots), n)
        self.last = np.zeros(shape)
        self.actual = np.zeros(shape)
        self._lo, self._hi, self._ahead = np.empty(shape), np.empty(shape), np.empty(0)
        self._inv_step = 1.0 / self.step
        self._neg_vmax = -self.vmax
        self._half_over_a = 0.5 / self.acceleration
        self._share, self._coef_share = 1.0, self._half_over_a
        self.limited = 0 if robots is None else np.zeros(int(robots), dtype=np.int64)
        self.scale = 1.0

    def reset(self, qdot: np.ndarray | None = None, mask: np.ndarray | None = None) -> None:
        """Start from rest, or from the measured velocity ``qdot`` (n,) rad/s; for a limiter of B robots, the robots
        ``mask`` (B,) bool (default all)."""
        if self.robots is not None:
            m = slice(None) if mask is None else mask
            self.last[m] = 0.0 if qdot is None else qdot
            self.actual[m] = self.last[m]
            self.limited[m] = 0
            return
        self.last[:] = 0.0 if qdot is None else qdot
        self.actual = self.last.copy()
        self.limited = 0

    def measured(self, qdot: np.ndarray) -> None:
        """Note the measured velocity ``qdot`` (n,) rad/s as ``actual`` (kept by reference: a backend reads fresh
        arrays): motors weaker than their limits lag behind the commands, so a filter judges how far a row would run
        on from the faster of the two."""
        self.actual = qdot

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The velocities (n,) rad/s reachable this period, lo <= q_dot <= hi: max(-v_max, last - a_max dt) and
        min(v_max, last + a_max dt) (the limiter's own arrays, valid until its next call)."""
        lo, hi = self._lo, self._hi
        np.subtract(self.last, self.step, out=lo)
        np.maximum(lo, self._neg_vmax, out=lo)
        np.add(self.last, self.step, out=hi)
        np.minimum(hi, self.vmax, out=hi)
        return lo, hi

    def reachable(self, qdot: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The velocity (n,) rad/s the joints would apply this period for the command ``qdot`` (n,), without
        committing it. ``out`` may be ``qdot`` itself."""
        lo, hi = self.box()
        out = np.maximum(qdot, lo, out=out)
        return np.minimum(out, hi, out=out)

    def apply(self, qdot: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Limit the command ``qdot`` (n,) rad/s (or (B, n) for B robots), commit it as this period's velocity and
        return it."""
        v = self.reachable(qdot, out=out)
        if self.robots is not None:
            self.limited += (v != qdot).any(axis=1)
        elif v.tobytes() != np.asarray(qdot, dtype=float).tobytes():
            self.limited += 1
        self.last[:] = v
        return v

    def commit(self, qdot: np.ndarray) -> None:
        """Take ``qdot`` (n,) rad/s, already within reach, as this period's velocity."""
        self.last[:] = qdot

    def toward(self, qdot: np.ndarray) -> float:
        """Move ``qdot`` (n,) rad/s, in place, as far towards itself as the limits allow this period, along the
        straight line from ``last``: last + s (qdot - last), s = min(1, min_j a_max_j dt / |qdot_j - last_j|), without
        committing it. Unlike ``reachable`` (each joint clipped on its own), it keeps the change's direction, so a
        correction in the task's null space stays there while it is rate-limited; then within +-v_max. Returns s (also
        in ``scale``)."""
        self.scale = kernels.toward(qdot, self.last, self._inv_step, self.vmax)
        return self.scale

    def _coef(self, share: float) -> np.ndarray:
        """1 / (2 share a_max) (n,) s^2/rad, kept for the last share asked."""
        if share != self._share:
            self._share, self._coef_share = share, self._half_over_a / share
        return self._coef_share

    def stopping_distance(self, grad: np.ndarray, qdot: np.ndarray, share: float,
                          other: np.ndarray | None = None) -> np.ndarray:
        """How far each row runs on (N,) if every joint brakes on its own from ``qdot`` (n,) rad/s to rest at ``share``
        of its acceleration limit (as ``apply`` towards 0 does): joint j covers q_dot_j |q_dot_j| / (2 share a_max_j)
        rad, so row i moves by sum_j grad_ij q_dot_j |q_dot_j| / (2 share a_max_j) (to first order; ``share`` < 1
        leaves room for the curvature of sigma and for an arm that brakes slower than its limits). With ``other``
        (n,), a second velocity, the larger of the two distances per row."""
        out = np.empty(grad.shape[0])
        return kernels.stopping_distance(grad, qdot, qdot if other is None else other, self._coef(share), out)

    def braking_phi(self, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray, K: np.ndarray, qdot: np.ndarray,
                    share: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """phi (N,) of eq. (39) with room to brake for the velocity ``qdot`` (n,) about to be sent: sigma_i + max(K_i
        sdot_i, D_i), D_i the row's ``stopping_distance`` at ``share`` from ``qdot`` or ``actual``, whichever runs on
        further. Where sdot_i > 0 it is sigma_i + K_eff sdot_i with K_eff = ``braking_K``; it is never below the
        paper's phi. Returns (sdot (N,) 1/s, phi (N,), ahead (N,) = sigma + max(D, 0), where a stop would end (the
        limiter's own array, valid until its next call), max phi (NaN if some phi is))."""
        N = grad.shape[0]
        if self._ahead.shape[0] != N:
            self._ahead = np.empty(N)
        sdot, phi = np.empty(N), np.empty(N)
        top = kernels.braking_phi(sigma, grad, dsdt, K, qdot, self.actual, self._coef(share), sdot, phi, self._ahead)
        return sdot, phi, self._ahead, top


def braking_K(K: np.ndarray, sdot: np.ndarray, distance: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The approach parameter (N,) s that leaves each row room to stop: max(K_i, distance_i / sdot_i) where
    sdot_i > 0 (K_i elsewhere), ``distance`` the rows' stopping distances (``RateLimiter.stopping_distance``).

    With it, phi_i = sigma_i + K sigma_dot_i <= 0 is sigma_dot_i <= -sigma_i / K_i (eq. 39) and sigma_i +
    distance_i <= 0: a constraint is approached no faster than it can be braked to rest before sigma_i = 0. Near
    rest (distance_i <= K_i sdot_i) it is K_i itself, so eq. (51) is unchanged.
    """
    out = np.divide(distance, sdot, out=out, where=sdot > 0.0)
    out[sdot <= 0.0] = 0.0
    return np.maximum(out, K, out=out)
