"""The sliding-mode supervisor of Fig. 4 as a filter in the control loop, for B robots (``BatchSlidingMode``, one
compiled call for all of them) and for one arm (``SlidingModeFilter``, its batch of one).

mode "task": the paper's form. The correction B b_SM acts in the null space of the task Jacobian (B = I - J^+ J,
eq. 6, made only in samples that need it) and f_AR slows the task (Sec. 4.3).
mode "joint": B = I, so the correction may use every joint (for sources that know no task).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..control.actuation import ACTUATION, BRAKE_SHARE, RateLimiter
from ..supervisor import SlidingModeSupervisor, SupervisorParams
from ..supervisor.batch import BatchSupervisor
from ..supervisor.kernels import STOPS
from .base import ArmState, BatchFilter, Filter

MODES = ("task", "joint")
GUARD = 1.0  # the default block_violation: the filter stops the task beyond its own bound (51)


def filter_params(scenario, params: dict) -> SupervisorParams:
    """The scenario's supervisor settings with a filter's overrides ``params`` (any field of ``SupervisorParams`` but
    Ts); the guard ``block_violation`` armed at ``GUARD`` unless set, ``report_bound`` off unless set."""
    valid = [f.name for f in dataclasses.fields(SupervisorParams) if f.name != "Ts"]
    bad = sorted(set(params) - set(valid))
    if bad:
        raise ValueError(f"unknown sliding-mode parameters {bad}; valid parameters are {valid}")
    params = dict(params)
    if "block_violation" not in params and scenario.supervisor.block_violation is None:
        params["block_violation"] = GUARD
    params.setdefault("report_bound", False)  # the per-step estimate of (37) costs a few us when active
    return dataclasses.replace(scenario.supervisor, **params)


class BatchSlidingMode(BatchFilter):
    """q_dot = f_AR q_dot_cmd + B b_SM (eqs. 6, 38) for B robots of a scenario, in one compiled call per period
    (``smgym.supervisor.BatchSupervisor``). The arguments are ``SlidingModeFilter``'s, with B robots."""

    name = "sliding-mode"

    def __init__(self, scenario, B: int, mode: str = "task", *, actuation: str = "ideal",
                 brake_share: float | None = BRAKE_SHARE, **params):
        sc = scenario
        super().__init__(B, sc.robot.n, sc.constraints.size)
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; valid modes are {list(MODES)}")
        if actuation not in ACTUATION:
            raise ValueError(f"unknown actuation {actuation!r}; valid ones are {list(ACTUATION)}")
        self.mode, self.actuation = mode, actuation
        p = filter_params(sc, params)
        limiter = None
        if actuation == "limited":  # the filter's own model of the joints' velocity interface, robot by robot
            lim = sc.robot.limits
            limiter = RateLimiter(lim.velocity, lim.acceleration, sc.Ts, robots=self.B)
        else:
            brake_share = None
        self.supervisor = BatchSupervisor(sc.constraints.K, self.n, self.B, p, names=sc.constraints.names,
                                          resolver=sc.resolver if mode == "task" else None, limiter=limiter,
                                          brake_share=brake_share)
        self.chattering_bound = self.supervisor.chattering_bound
        self.interventions, self.stops = self.supervisor.interventions, self.supervisor.stops  # (the kernel counts)
        self.names = sc.constraints.names
        self._J = mode == "task" or limiter is not None  # the task Jacobians: B, or the progress of a limited output

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.supervisor.reset(mask)  # (its counts too)

    def check_start(self, state: ArmState, mask: np.ndarray | None = None) -> None:
        """Refuse an initial state outside the constraints unless the supervisor may drive it in
        (``initial="reach"``): InitialStateError naming the constraints (``BatchSupervisor.check_initial``)."""
        self.supervisor.check_initial(state.sigma, mask)

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sup = self.supervisor
        if sup.limiter is not None:
            sup.limiter.measured(state.qdot)
        qdot = sup.step(state.sigma, state.grad, state.dsdt, state.J if self._J else None, qdot_cmd)
        # the time scale: f_AR (0 while stopped); with limits, how far the output really moves the task (the
        # reference waits for the arm; an output within reach is f_AR q_dot_cmd + B b_SM, whose progress is f_AR)
        return qdot, sup.progress

    def diagnostics(self) -> dict:
        sup = self.supervisor
        return {**super().diagnostics(), "mode": self.mode, "active": sup.active.copy(), "f_ar": sup.f_used.copy(),
                "blocked": np.array([STOPS[c] if c > 0 else None for c in sup.stop], dtype=object),
                "b_sm_norm": np.linalg.norm(sup.b_sm, axis=1)}


class SlidingModeFilter(Filter):
    """q_dot = f_AR q_dot_cmd + B b_SM (eqs. 6, 38) for a scenario's constraints, on one arm (``BatchSlidingMode``
    of one robot, ``batch``).

    Args:
        scenario: the scenario (robot, constraints with their K, resolver, supervisor parameters).
        mode: "task" or "joint" (see the module docstring).
        actuation: "ideal" (Assumption 1, the paper: the joints reach any commanded velocity at once) or "limited"
            (the filter knows the scenario's acceleration limits, [robot] acceleration: phi is evaluated with the
            velocity the joints will really reach, K is braking-aware, the guards judge where a stop would end, the
            output is one the joints can reach, and the reference advances as far as that output really moves the
            task (``task_progress``); see ``smgym.control.actuation``). An environment passes its own actuation to
            the filters it makes.
        brake_share: with "limited", the share of the joints' braking the braking-aware K counts on (default 0.5;
            None evaluates phi with the reachable velocity but keeps K).
        **params: overrides of the scenario's supervisor settings (the fields of ``SupervisorParams``
            except Ts, which is the control period): alpha, u_plus, law, alpha_ar, ...; ``report_bound``
            (the per-step lower bound u^phi of (37), in the diagnostics as ``u_lower``) is off unless set.

    The filter's promise (``chattering_bound``) is eq. (51) for every supervised constraint: sigma_i stays below
    Ts alpha K_i u_plus, or the filter reports blocking (``diagnostics()["blocked"]``) and drops the command, or
    the applied motion is already bringing sigma_i back.
    The paper's supervisor keeps that promise only while u_plus exceeds the bound (37) or f_AR scales the command
    down in time; a source that knows nothing of the constraints (an RL policy at full speed, an adversary) can
    outrun both. So the filter arms the guard ``block_violation`` (default 1.0, unless the scenario sets it;
    pass ``block_violation=None`` for the paper's supervisor): a transversal constraint beyond block_violation
    times its bound counts as active, and while the command still drives it out the task is stopped and only the
    correction B b_SM moves the arm.

    In task mode the task point's own rows fail eq. (44) (footnote 6): by default (``non_transversal="block"``,
    the paper's Sec. 4.4) the arm is stopped when the command drives one of them out. ``non_transversal="yield"``
    supervises them with B = I instead: the task gives way along them and the arm keeps moving; the promise (51)
    then covers them too.

    Attributes:
        batch: the ``BatchSlidingMode`` of one robot that runs it (``as_batch``).
        supervisor: its supervisor, as ``SlidingModeSupervisor`` (``info``: the last sample's ``StepInfo``).
    """

    name = "sliding-mode"

    def __init__(self, scenario, mode: str = "task", *, actuation: str = "ideal",
                 brake_share: float | None = BRAKE_SHARE, **params):
        self.batch = BatchSlidingMode(scenario, 1, mode, actuation=actuation, brake_share=brake_share, **params)
        super().__init__(self.batch.n, self.batch.N)
        self.mode, self.actuation, self.names = mode, actuation, self.batch.names
        self.supervisor = SlidingModeSupervisor.of(self.batch.supervisor)
        self.chattering_bound = self.batch.chattering_bound

    @property
    def interventions(self) -> int:
        return int(self.batch.interventions[0])

    @interventions.setter
    def interventions(self, value: int) -> None:
        self.batch.interventions[0] = value

    @property
    def stops(self) -> int:
        return int(self.batch.stops[0])

    @stops.setter
    def stops(self, value: int) -> None:
        self.batch.stops[0] = value

    def as_batch(self) -> BatchSlidingMode:
        return self.batch

    def reset(self) -> None:
        self.batch.reset()

    def check_start(self, state: ArmState) -> None:
        """Refuse an initial state outside the constraints unless the supervisor may drive it in
        (``initial="reach"``): InitialStateError naming the constraints (``SlidingModeSupervisor.check_initial``)."""
        self.batch.check_start(state.batch_of_one())

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, float]:
        qdot, scale = self.batch(state.batch_of_one(), qdot_cmd[None])
        return qdot[0], float(scale[0])

    def diagnostics(self) -> dict:
        sup = self.supervisor
        info = sup.info
        if info is None:
            return {"name": self.name, "mode": self.mode}
        b = sup.b_sm
        return {
            "name": self.name,
            "mode": self.mode,
            "actuation": self.actuation,
            "active": [self.names[i] for i in np.flatnonzero(info.active)],
            "unsupervised": [self.names[i] for i in info.unsupervised],
            "yielding": [self.names[i] for i in info.yielding],
            "f_ar": float(info.f_ar),
            "blocked": info.blocked,
            "stops": self.stops,
            "b_sm_norm": math.sqrt(float(b @ b)),
            "b_y_norm": 0.0 if sup.b_y is None else math.sqrt(float(sup.b_y @ sup.b_y)),
            # None where not computed (the report is off): a NaN would fail Gymnasium's determinism check
            "u_lower": None if math.isnan(info.u_lower) else float(info.u_lower),
            "law_fallbacks": sup.law_fallbacks + sup.yield_fallbacks,
        }
