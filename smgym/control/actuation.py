"""What the joints can do in one control period: a joint velocity interface with speed and acceleration limits.

A real arm's velocity interface does not jump to a commanded velocity: like libfranka's ``limitRate``, it moves
each joint's velocity from the last one it applied by at most a_max dt per period, within +- v_max:

    q_dot_k = clip(q_dot_cmd, max(q_dot_k-1 - a_max dt, -v_max), min(q_dot_k-1 + a_max dt, v_max))

``RateLimiter`` is that interface, used twice with the same formula: by the environment, between the filter and
the motors (``actuation="limited"``), and by a filter that knows the limits, to predict the velocity the joints
will really reach. A row's stopping distance under them (``stopping_distance``) gives the sliding-mode filter's
braking-aware surface (eq. 39, ``smgym.supervisor.kernels``) and ``braking_K``, the same relation as an approach
parameter for the QP's rows. The loops over joints and rows are compiled (``smgym.control.kernels``).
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
        self.robots = robots
        shape = (n,) if robots is None else (int(robots), n)
        self.step = np.broadcast_to(self.acceleration * self.dt, shape).copy()  # rad/s per period, per robot (B, n)
        self.last = np.zeros(shape)
        self.actual = np.zeros(shape)
        self._lo, self._hi = np.empty(shape), np.empty(shape)
        self._inv_step = 1.0 / (self.acceleration * self.dt)
        self._half_over_a = 0.5 / self.acceleration
        self._share, self._coef_share = 1.0, self._half_over_a
        self.limited = 0 if robots is None else np.zeros(int(robots), dtype=np.int64)
        self._all, self._one = np.ones(shape[0] if robots is not None else 1, dtype=np.bool_), np.ones(1, np.bool_)
        self.scale = 1.0  # how far the last filter sample let its command through (the supervisor's ``toward``)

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

    def scale_acceleration(self, scale: np.ndarray) -> None:
        """For B robots: each robot's acceleration limits times ``scale`` (B,) (> 0; domain randomisation), so that
        ``step`` becomes (B, n). The filters' methods (``table``, ``stopping_distance``) keep the nominal limits."""
        if self.robots is None:
            raise ValueError("scale_acceleration needs a limiter of B robots (robots=B)")
        self.step[:] = np.asarray(scale, dtype=float)[:, None] * (self.acceleration * self.dt)

    def measured(self, qdot: np.ndarray) -> None:
        """Note the measured velocity ``qdot`` (n,) rad/s as ``actual`` (kept by reference: a backend reads fresh
        arrays): motors weaker than their limits lag behind the commands, so a filter judges how far a row would run
        on from the faster of the two."""
        self.actual = qdot

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The velocities (n,) rad/s reachable this period, lo <= q_dot <= hi: max(-v_max, last - a_max dt) and
        min(v_max, last + a_max dt) (the limiter's own arrays, valid until its next call)."""
        lo, hi = self._lo, self._hi
        if self.robots is None:
            kernels.box(self.last[None], self.step[None], self.vmax, lo[None], hi[None])
        else:
            kernels.box(self.last, self.step, self.vmax, lo, hi)
        return lo, hi

    def reachable(self, qdot: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The velocity (n,) rad/s the joints would apply this period for the command ``qdot`` (n,), without
        committing it. ``out`` may be ``qdot`` itself."""
        lo, hi = self.box()
        out = np.maximum(qdot, lo, out=out)
        return np.minimum(out, hi, out=out)

    def apply(self, qdot: np.ndarray, out: np.ndarray | None = None, running: np.ndarray | None = None) -> np.ndarray:
        """Limit the command ``qdot`` (n,) rad/s (or (B, n) for B robots), commit it as this period's velocity and
        return it. For B robots, those not ``running`` (B,) bool keep their last velocity (and get it back)."""
        qdot = np.asarray(qdot, dtype=float)
        v = np.empty_like(qdot) if out is None else out
        if self.robots is not None:
            kernels.rate_limit(qdot, self.last, self.step, self.vmax, self._all if running is None else running, v,
                               self.limited)
            return v
        count = np.zeros(1, dtype=np.int64)
        kernels.rate_limit(qdot[None], self.last[None], self.step[None], self.vmax, self._one, v[None], count)
        self.limited += int(count[0])
        return v

    def commit(self, qdot: np.ndarray) -> None:
        """Take ``qdot`` (n,) rad/s, already within reach, as this period's velocity."""
        self.last[:] = qdot

    def braking_coef(self, share: float) -> np.ndarray:
        """1 / (2 share a_max) (n,) s^2/rad, kept for the last share asked: joint j braking from v_j to rest at
        ``share`` of its acceleration limit covers v_j |v_j| coef_j rad."""
        if share != self._share:
            self._share, self._coef_share = share, self._half_over_a / share
        return self._coef_share

    def table(self, share: float = 1.0) -> np.ndarray:
        """The limits as the compiled kernels take them (``smgym.control.kernels``): (NLP, n) with the rows INV_STEP
        1 / (a_max dt) s/rad, VMAX v_max rad/s, COEF ``braking_coef(share)`` s^2/rad and STEP a_max dt rad/s."""
        t = np.empty((kernels.NLP, self.vmax.size))
        t[kernels.INV_STEP], t[kernels.VMAX] = self._inv_step, self.vmax
        t[kernels.COEF], t[kernels.STEP] = self.braking_coef(share), self.acceleration * self.dt
        return t

    def stopping_distance(self, grad: np.ndarray, qdot: np.ndarray, share: float,
                          other: np.ndarray | None = None) -> np.ndarray:
        """How far each row runs on (N,) if every joint brakes on its own from ``qdot`` (n,) rad/s to rest at ``share``
        of its acceleration limit (as ``apply`` towards 0 does): joint j covers q_dot_j |q_dot_j| / (2 share a_max_j)
        rad, so row i moves by sum_j grad_ij q_dot_j |q_dot_j| / (2 share a_max_j) (to first order; ``share`` < 1
        leaves room for the curvature of sigma and for an arm that brakes slower than its limits). With ``other``
        (n,), a second velocity, the larger of the two distances per row."""
        out = np.empty((1, grad.shape[0]))
        v2 = qdot if other is None else other
        return kernels.stopping_distance(grad[None], qdot[None], v2[None], self.braking_coef(share), out)[0]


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
