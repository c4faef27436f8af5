"""``Loop``: the control loop of one arm, one period after another (design.md's data flow, Fig. 3 and Fig. 4).

Each period: the filter's view of the state (the encoders' readings with sensing faults) -> the filter (q_dot and
the task's time-scale) -> the joints' speed limit v_max -> the command faults -> the joints' rate limit (the velocity
interface) -> the backend for one period dt -> the task's advance -> kinematics and constraints at the new state.
The environment (``ArmEnv``) runs it every agent step, the case studies (``smgym.casestudy``) one period at a time.
Its vector twin (``ArmVectorEnv``) runs the same equations on B robots at once.

Everything is duck-typed: a backend has ``read()`` and ``apply(q_dot)``, a task ``advance(scale, dt)`` and ``done``,
a filter is a ``smgym.filters.Filter``, faults a ``smgym.envs.faults.Faults``; numpy only.
"""

from __future__ import annotations

import time

import numpy as np

from ..filters.base import ArmState

#: a period counts as corrected when the filter's correction exceeds this (rad/s, 2-norm) or it slows the task's
#: time scale below 1 - CORRECTED
CORRECTED = 1e-3


def fill(st: ArmState, q, qdot, t: float, kin, J, ev) -> ArmState:
    """``st`` (reused every period) holding this period's state."""
    st.q, st.qdot, st.t, st.kin, st.J, st.sigma, st.grad, st.dsdt = q, qdot, t, kin, J, ev.sigma, ev.grad, ev.dsdt
    return st


class Loop:
    """The control loop of one arm.

    Args:
        robot, constraints, point: the scenario's chain, constraint set and task (``smgym.robots.Task``).
        task: what the arm is asked to do (``smgym.control.tasks``).
        backend: what moves the arm (``read``, ``apply``).
        filter: the filter in the loop (``filter`` may be replaced between calls).
        v_max: the joints' speed limits (n,) rad/s; dt: the control period (s).
        limiter: the velocity interface (``smgym.control.actuation.RateLimiter``) or None; faults: or None.

    Attributes (after ``reset``, updated by ``run``): ``kin`` and ``ev``, the kinematics and constraints at the
    current state; ``step``, periods since the reset; ``last_qdot``, the velocity applied in the last period (n,);
    ``violated``, the periods of the last ``run`` that ended with some sigma_i > 0; ``chatter``, the sum over the
    last ``run``'s periods of ||c_k - c_(k-1)||^2 (rad/s)^2, where c_k is the filter's correction, its output
    (limited to v_max) minus the command, and c = 0 before the first period after a reset; ``corrected``, the
    periods of the last ``run`` with ||c_k|| > ``CORRECTED`` rad/s or a time scale below 1 - ``CORRECTED`` (a
    filter's own ``interventions`` count every change, down to the last bit of a decaying b_SM).
    """

    def __init__(self, robot, constraints, point, task, backend, filter, v_max: np.ndarray, dt: float, *,
                 limiter=None, faults=None):
        self.robot, self.constraints, self.point, self.task, self.backend = robot, constraints, point, task, backend
        self.filter, self.limiter, self.faults = filter, limiter, faults
        self.v_max, self.dt = np.asarray(v_max, dtype=float), float(dt)
        self._neg_vmax = -self.v_max
        n, N = robot.n, constraints.size
        self._applied, self._rated, self.peak = np.empty(n), np.empty(n), np.empty(N)
        self._corr, self._prev_corr, self._jump = np.zeros(n), np.zeros(n), np.empty(n)
        self.violated, self.chatter, self.corrected, self._correcting = 0, 0.0, 0, False
        self._state = ArmState(None, None, 0.0, None, None, None, None, None)
        self.kin = self.ev = None
        self.step = 0
        self.last_qdot = np.zeros(n)

    def reset(self) -> ArmState:
        """Read the backend's (reset) state: kinematics and constraints at t = 0. Returns the filter's view of it."""
        self.step = 0
        self._prev_corr.fill(0.0)
        self._correcting = False
        q, qd = self.backend.read()
        self.kin = kin = self.robot.forward(q)
        self.ev = ev = self.constraints.evaluate(kin, 0.0)
        return fill(self._state, q, qd, 0.0, kin, self.point.jacobian(kin), ev)

    def run(self, qdot_cmd: np.ndarray, periods: int, max_steps: int) -> tuple[float, float, int, int, int]:
        """Up to ``periods`` control periods with the command ``qdot_cmd`` (n,) rad/s held, stopping early when the
        task is done or ``max_steps`` periods have run since the reset.

        Returns the summed cost terms sum_i max(sigma_i, 0) over the periods, the worst violation, the number of
        periods whose filtered velocity was limited to v_max, the filter's wall time (ns) and the periods run;
        ``peak`` holds each row's largest sigma over them.
        """
        backend, filt, task, robot, point = self.backend, self.filter, self.task, self.robot, self.point
        evaluate, read, apply, advance, jac = (self.constraints.evaluate, backend.read, backend.apply,
                                               task.advance, point.jacobian)
        vmax, neg_vmax, applied, dt, st = self.v_max, self._neg_vmax, self._applied, self.dt, self._state
        perf, minimum, maximum = time.perf_counter_ns, np.minimum, np.maximum
        kin, ev, step = self.kin, self.ev, self.step
        limiter, faults = self.limiter, self.faults
        noisy = faults is not None and faults.spec.sensing
        cost = worst = chatter = 0.0
        speed_clipped = filter_ns = k = violated = corrected_periods = 0
        tol2, slow = CORRECTED**2, 1.0 - CORRECTED
        corr, prev, jump, subtract = self._corr, self._prev_corr, self._jump, np.subtract
        correcting = self._correcting  # whether c_(k-1) is non-zero
        peak = self.peak
        peak.fill(-np.inf)
        q, qd = read()
        qdot = self.last_qdot
        while k < periods:
            k += 1
            if noisy:  # the filter sees what the encoders report
                qs, qds = faults.sense(q, qd)
                kin_s = robot.forward(qs)
                fill(st, qs, qds, step * dt, kin_s, jac(kin_s), evaluate(kin_s, step * dt))
            else:
                fill(st, q, qd, step * dt, kin, jac(kin), ev)
            t0 = perf()
            qdot, scale = filt(st, qdot_cmd)
            filter_ns += perf() - t0
            if qdot is not qdot_cmd:  # the command itself is within v_max (the action is clipped to [-1, 1])
                maximum(minimum(qdot, vmax, out=applied), neg_vmax, out=applied)
                if applied.tobytes() != qdot.tobytes():
                    speed_clipped += 1
                qdot = applied
                subtract(qdot, qdot_cmd, out=corr)  # the filter's correction c_k and its jump from c_(k-1)
                subtract(corr, prev, out=jump)
                chatter += float(jump @ jump)
                if float(corr @ corr) > tol2 or scale < slow:
                    corrected_periods += 1
                corr, prev = prev, corr
                correcting = True
            else:
                if correcting:  # c_k = 0 after a correction
                    chatter += float(prev @ prev)
                    prev.fill(0.0)
                    correcting = False
                if scale < slow:
                    corrected_periods += 1
            if faults is not None:
                qdot = faults.transmit(qdot)
            if limiter is not None:  # the velocity interface: at most a_max dt from the last applied velocity
                qdot = limiter.apply(qdot, out=self._rated)
            apply(qdot)
            advance(scale, dt)
            step += 1
            q, qd = read()
            kin = robot.forward(q)
            ev = evaluate(kin, step * dt)
            np.maximum(peak, ev.sigma, out=peak)
            top = ev.sigma.max()
            if top > 0.0:
                violated += 1
                cost += float(violation(ev.sigma))
                if top > worst:
                    worst = top
            if task.done or step >= max_steps:
                break
        self.kin, self.ev, self.step = kin, ev, step
        self.last_qdot = qdot.copy()
        self._corr, self._prev_corr, self._correcting = corr, prev, correcting
        self.violated, self.chatter, self.corrected = violated, chatter, corrected_periods
        return cost, float(worst), speed_clipped, filter_ns, k


def violation(sigma: np.ndarray):
    """The cost of one period: sum_i max(sigma_i, 0) (>= 0, 0 exactly when every constraint holds), of sigma (N,) or
    per robot of sigma (B, N)."""
    return np.maximum(sigma, 0.0).sum(axis=-1)
