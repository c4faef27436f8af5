"""``Loop``: the control loop of B arms, one period after another (design.md's data flow, Fig. 3 and Fig. 4).

Each period, for every robot at once: the filter's view of the state (the encoders' readings with sensing faults) ->
the filter (q_dot and the task's time-scale) -> the joints' speed limit v_max -> the command faults -> the joints'
rate limit (the velocity interface) -> the backend for one period dt -> the task's advance -> kinematics and
constraints at the new state. The environments run it every agent step (``ArmEnv`` with B = 1, ``ArmVectorEnv``
with B = N), the case studies one period at a time (B = 1).

Everything is duck-typed, with a leading robot axis B: a backend has ``read()`` and ``apply(q_dot, running)``, a task
``advance(scale, dt, running)`` and ``done``, a filter is a ``smgym.filters.batch.BatchFilter``, faults
``smgym.envs.faults.Faults``, the limiter a ``smgym.control.actuation.RateLimiter`` of B robots; numpy only.
"""

from __future__ import annotations

import time

import numpy as np

from ..filters.base import ArmState
from . import kernels

#: a period counts as corrected when the filter's correction exceeds this (rad/s, 2-norm) or it slows the task's
#: time scale below 1 - CORRECTED
CORRECTED = 1e-3


class Stats:
    """What one ``Loop.run`` did, per robot (B,): ``cost`` (the summed cost terms sum_i max(sigma_i, 0) over its
    periods), ``worst`` (its largest sigma, 0 if none was positive), ``speed_clipped`` (periods whose filtered
    velocity was limited to v_max), ``periods`` (periods run), ``violated`` (periods that ended with some
    sigma_i > 0), ``corrected`` (periods with a filter correction above ``CORRECTED`` rad/s or a time scale below
    1 - ``CORRECTED``), ``chatter`` (the sum over its periods of ||c_k - c_(k-1)||^2 (rad/s)^2, c_k the filter's
    correction, its output limited to v_max minus the command, c = 0 before the first period after a reset),
    ``peak`` (B, N) each row's largest sigma (-inf for a robot that ran no period); and ``filter_ns``, the filter's
    wall time over all periods (one number: the filter runs for all robots at once)."""

    __slots__ = ("cost", "worst", "speed_clipped", "periods", "violated", "corrected", "chatter", "peak", "filter_ns",
                 "_floats", "_counts")

    def __init__(self, B: int, N: int):
        self._floats, self._counts = np.zeros((3, B)), np.zeros((4, B), dtype=np.int64)
        self.cost, self.worst, self.chatter = self._floats
        self.speed_clipped, self.periods, self.violated, self.corrected = self._counts
        self.peak = np.full((B, N), -np.inf)
        self.filter_ns = 0

    def clear(self) -> None:
        """Back to zero (peak to -inf)."""
        self._floats.fill(0.0)
        self._counts.fill(0)
        self.peak.fill(-np.inf)
        self.filter_ns = 0


class Loop:
    """The control loop of B arms.

    Args:
        robot, constraints, point: the scenario's chain, constraint set and task (``smgym.robots.Task``).
        task: what the arms are asked to do (``smgym.control.tasks``, for B robots).
        backend: what moves the arms (``read``, ``apply``).
        filter: the filter in the loop (a ``BatchFilter`` of B robots; ``filter`` may be replaced between calls).
        v_max: the joints' speed limits (n,) rad/s; dt: the control period (s).
        limiter: the velocity interface (``RateLimiter`` of B robots) or None; faults: ``Faults`` of B robots, or None.
        robots: B.

    Attributes (after ``reset``, updated by ``run``): ``q``, ``qdot`` (B, n), ``kin``, ``ev`` and ``J``, the
    kinematics, constraints and task Jacobians at the current state; ``steps`` (B,), periods since each robot's
    reset; ``last_qdot`` (B, n), the velocity applied in each robot's last period.
    """

    def __init__(self, robot, constraints, point, task, backend, filter, v_max: np.ndarray, dt: float, *,
                 limiter=None, faults=None, robots: int = 1):
        self.robot, self.constraints, self.point, self.task, self.backend = robot, constraints, point, task, backend
        self.filter, self.limiter, self.faults = filter, limiter, faults
        self.v_max, self.dt = np.asarray(v_max, dtype=float), float(dt)
        self._neg_vmax = -self.v_max
        self.B = B = int(robots)
        n = robot.n
        self.steps = np.zeros(B, dtype=np.int64)
        self.last_qdot = np.zeros((B, n))
        self._prev_corr = np.zeros((B, n))  # c_(k-1)
        self._applied, self._run = np.zeros((B, n)), np.zeros(B, dtype=bool)
        self._stats = Stats(B, constraints.size)
        self._all = np.ones(B, dtype=bool)
        self.q = self.qdot = self.kin = self.ev = self.J = None

    def reset(self, mask: np.ndarray | None = None) -> ArmState:
        """The robots ``mask`` (B,) bool (default all) start again from their backend's (reset) state: t = 0, no
        correction before. Kinematics and constraints for every robot at the current state; returns the filter's view
        of it (batched)."""
        m = self._all if mask is None else mask
        self.steps[m] = 0
        self._prev_corr[m] = 0.0
        self.last_qdot[m] = 0.0
        self.refresh()
        return self.state()

    def refresh(self) -> None:
        """Read the backend and evaluate kinematics, constraints and task Jacobians at its state."""
        self.q, self.qdot = self.backend.read()
        self.kin = kin = self.robot.forward_batch(self.q)
        self.ev = self.constraints.evaluate(kin, self.steps * self.dt)
        self.J = self.point.jacobian(kin)

    def state(self) -> ArmState:
        """The robots' state as the filter sees it without sensing faults (views, valid until the next period)."""
        ev = self.ev
        return ArmState(self.q, self.qdot, self.steps * self.dt, self.kin, self.J, ev.sigma, ev.grad, ev.dsdt)

    def _sensed(self, running: np.ndarray) -> ArmState:
        """The state as the encoders report it (``faults.sense``): the readings, and the constraints at them to first
        order in the noise (kinematics, gradients and Jacobians of the true state)."""
        ev = self.ev
        qs, qds, sigma = self.faults.sense(self.q, self.qdot, ev.sigma, ev.grad, running)
        return ArmState(qs, qds, self.steps * self.dt, self.kin, self.J, sigma, ev.grad, ev.dsdt)

    def run(self, qdot_cmd: np.ndarray, periods: int, max_steps: int, running: np.ndarray | None = None) -> Stats:
        """Up to ``periods`` control periods with the commands ``qdot_cmd`` (B, n) rad/s held, for the robots
        ``running`` (B,) bool (default all); a robot stops early when its task is done or ``max_steps`` periods have
        run since its reset. Returns per robot what the periods did (``Stats``, valid until the next run)."""
        dt, vmax = self.dt, self.v_max
        filt, task, backend, limiter, faults = self.filter, self.task, self.backend, self.limiter, self.faults
        noisy = faults is not None and faults.sensing
        st = self._stats
        st.clear()
        prev, applied, run = self._prev_corr, self._applied, self._run
        perf = time.perf_counter_ns
        command, end = kernels.period_command, kernels.period_end
        left = kernels.runnable(self._all if running is None else running, task.done, self.steps, max_steps, run)
        for _ in range(periods):
            if not left:
                break
            state = self._sensed(run) if noisy else self.state()
            t0 = perf()
            qdot, scale = filt(state, qdot_cmd)
            st.filter_ns += perf() - t0
            # the joints' speed limit; the filter's correction, its jump from the last period's, and what it did
            command(qdot, qdot_cmd, scale, vmax, run, qdot is not qdot_cmd, CORRECTED**2, 1.0 - CORRECTED, applied,
                    prev, st.periods, self.steps, st.speed_clipped, st.chatter, st.corrected)
            qdot = applied
            if faults is not None:
                qdot = faults.transmit(qdot, run)
            if limiter is not None:  # the velocity interface: at most a_max dt from the last applied velocity
                qdot = limiter.apply(qdot, running=run)
            backend.apply(qdot, run)
            task.advance(scale, dt, run)
            self.refresh()
            left = end(qdot, self.ev.sigma, run, task.done, self.steps, max_steps, self.last_qdot, st.peak,
                       st.violated, st.cost, st.worst)
        return st


def violation(sigma: np.ndarray):
    """The cost of one period: sum_i max(sigma_i, 0) (>= 0, 0 exactly when every constraint holds), of sigma (N,) or
    per robot of sigma (B, N)."""
    return np.maximum(sigma, 0.0).sum(axis=-1)
