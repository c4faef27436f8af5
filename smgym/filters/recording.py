"""``Recording``: a filter that runs another one and keeps what it saw and did at every control period.

For checking a filter's promise period by period (the adversarial tests), and for replaying the exact inputs
of one run through other filters (the filter timing benchmarks).
"""

from __future__ import annotations

import numpy as np

from .base import ArmState, Filter


class Recording(Filter):
    """Delegates to ``inner`` and appends one entry per control period to its lists.

    Args:
        inner: the filter to run.
        v_max: joint speed limits (n,) rad/s; the applied velocity is recorded clipped to them, as the
            environment applies it (None: unclipped).
        keep_states: also keep a copy of every ArmState (without ``kin``) and command, in ``states``.

    The attributes are lists, one entry per call since construction or ``clear``.

    Attributes:
        sigma: the constraint values the filter saw (N,).
        rate: d sigma / dt over the period, nabla sigma q_dot + d sigma/dt (N,) 1/s, under the joint velocity that
            really moved the arm: the velocity measured at the next period (``ArmState.qdot``; on both backends the
            one that carried q from this period to the next, hard stops and motor limits included). The last period
            before a reset (or of the recording so far) has no next one yet: it holds ``commanded_rate`` until the
            next call replaces it.
        commanded_rate: d sigma / dt under the velocity sent to the joints (the filter's output clipped to v_max):
            what the filter asked for. The two agree under Assumption 1 away from hard stops.
        speed: |q_dot| of the velocity sent to the joints (the filter's output clipped to v_max), rad/s.
        stopped: whether the call dropped the command (``inner.stops`` grew: blocking, or a QP stop).
        states: (ArmState, q_dot_cmd) pairs, when ``keep_states``.
    """

    def __init__(self, inner: Filter, v_max: np.ndarray | None = None, keep_states: bool = False):
        super().__init__(inner.n, inner.N)
        self.inner = inner
        self.name = inner.name
        self.actuation = getattr(inner, "actuation", None)
        self.chattering_bound = inner.chattering_bound
        self.v_max = None if v_max is None else np.asarray(v_max, dtype=float)
        self.keep_states = bool(keep_states)
        self.clear()

    def clear(self) -> None:
        """Forget everything recorded."""
        self.sigma, self.rate, self.commanded_rate, self.speed, self.stopped, self.states = [], [], [], [], [], []
        self.sigma_max = None  # the arm's own per-row peak sigma (N,), when a driver such as smgym.stress.run keeps it
        self._pending = None

    def reset(self) -> None:
        self._pending = None  # the next state starts an episode: it says nothing of the last period's motion
        self.inner.reset()
        self.interventions, self.stops = self.inner.interventions, self.inner.stops

    def check_start(self, state: ArmState) -> None:
        self.inner.check_start(state)

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, float]:
        if self._pending is not None:  # the previous period's motion, now measured
            k, grad, dsdt = self._pending
            self.rate[k] = grad @ state.qdot + dsdt
        before = self.inner.stops
        qdot, scale = self.inner(state, qdot_cmd)
        applied = qdot if self.v_max is None else np.clip(qdot, -self.v_max, self.v_max)
        self.sigma.append(state.sigma.copy())
        commanded = state.grad @ applied + state.dsdt
        self.commanded_rate.append(commanded)
        self.rate.append(commanded)  # until the next call measures it
        self._pending = (len(self.rate) - 1, state.grad.copy(), state.dsdt.copy())
        self.speed.append(float(np.sqrt(applied @ applied)))
        self.stopped.append(self.inner.stops > before)
        if self.keep_states:
            self.states.append((ArmState(state.q.copy(), state.qdot.copy(), state.t, None, state.J.copy(),
                                         state.sigma.copy(), state.grad.copy(), state.dsdt.copy()),
                                qdot_cmd.copy()))
        self.interventions = self.inner.interventions
        self.stops = self.inner.stops
        return qdot, scale

    def diagnostics(self) -> dict:
        return self.inner.diagnostics()
