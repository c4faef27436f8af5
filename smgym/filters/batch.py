"""The filter slot for B robots at once: what the vector environment's control loop calls every period.

The state is an ``ArmState`` whose arrays have a leading robot axis (q (B, n), J (B, m, n), sigma (B, N), ...); a
filter returns the joint velocities to apply (B, n) rad/s and the task time-scales (B,). Three kinds:

- ``BatchPassThrough``: no filter.
- ``BatchSlidingMode``: the sliding-mode filter (``SlidingModeFilter``) in one compiled call for all robots
  (``smgym.supervisor.BatchSupervisor``), with every setting: the laws, yielding, variants, ideal or rate-limited
  joints.
- ``PerRobot``: B scalar filters, one call each: the CBF-QP rival (one daqp solve per robot), a user's filter.
"""

from __future__ import annotations

import numpy as np

from ..control.actuation import ACTUATION, BRAKE_SHARE, RateLimiter
from ..robots.chain import KinState
from ..supervisor.batch import BatchSupervisor
from ..supervisor.kernels import STOPS
from .base import ArmState, Filter
from .sliding_mode import MODES, filter_params


class BatchFilter:
    """Base of the batched filters: B robots, n joints, N constraints.

    Attributes:
        interventions: (B,) calls per robot whose output differed from the command (since the robot's reset).
        stops: (B,) calls per robot that dropped the command to keep the constraints (since its reset).
        chattering_bound: (N,) the largest sigma the filter promises to keep (inf where it promises nothing).
    """

    name = "filter"

    def __init__(self, B: int, n: int, N: int):
        self.B, self.n, self.N = int(B), int(n), int(N)
        self.interventions = np.zeros(self.B, dtype=np.int64)
        self.stops = np.zeros(self.B, dtype=np.int64)
        self.chattering_bound = np.full(self.N, np.inf)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Robots ``mask`` (B,) bool (default all) back to their initial state."""
        m = slice(None) if mask is None else mask
        self.interventions[m] = 0
        self.stops[m] = 0

    def check_start(self, state: ArmState, mask: np.ndarray | None = None) -> None:
        """Called at a reset with the robots' initial states (only those in ``mask`` are new). Default: accept."""

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint velocities (B, n) rad/s and task time-scales (B,) in [0, 1]."""
        raise NotImplementedError

    def diagnostics(self) -> dict:
        """What the last call did, per robot, as arrays (B, ...)."""
        return {"name": self.name, "interventions": self.interventions.copy(), "stops": self.stops.copy()}


class BatchPassThrough(BatchFilter):
    """No filter: q_dot = q_dot_cmd, time-scale 1."""

    name = "none"

    def __init__(self, B: int, n: int, N: int):
        super().__init__(B, n, N)
        self._ones = np.ones(self.B)

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return qdot_cmd, self._ones


class BatchSlidingMode(BatchFilter):
    """``SlidingModeFilter`` for B robots in one compiled call per period (``BatchSupervisor``).

    Args:
        scenario: the scenario; B: robots; mode: "task" (B b_SM in the task's null space) or "joint" (B = I).
        actuation, brake_share: as ``SlidingModeFilter`` takes them ("limited": the filter's own model of the joints'
            velocity interface, a ``RateLimiter`` of B robots, told each robot's measured velocity every period).
        **params: overrides of the scenario's supervisor settings, as ``SlidingModeFilter`` takes them.
    """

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
        if actuation == "limited":
            lim = sc.robot.limits
            limiter = RateLimiter(lim.velocity, lim.acceleration, sc.Ts, robots=self.B)
        else:
            brake_share = None
        self.supervisor = BatchSupervisor(sc.constraints.K, self.n, self.B, p, names=sc.constraints.names,
                                          resolver=sc.resolver if mode == "task" else None, limiter=limiter,
                                          brake_share=brake_share)
        self.chattering_bound = self.supervisor.chattering_bound
        self.names = sc.constraints.names
        self._J = mode == "task" or limiter is not None  # the task Jacobians: B, or the progress of a limited output

    def reset(self, mask: np.ndarray | None = None) -> None:
        super().reset(mask)
        self.supervisor.reset(mask)

    def check_start(self, state: ArmState, mask: np.ndarray | None = None) -> None:
        self.supervisor.check_initial(state.sigma, mask)

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sup = self.supervisor
        if sup.limiter is not None:
            sup.limiter.measured(state.qdot)
        qdot = sup.step(state.sigma, state.grad, state.dsdt, state.J if self._J else None, qdot_cmd)
        # with limits the reference waits for the arm: the time-scale the output really moves the task at
        scale = sup.time_scale if sup.limiter is None else sup.progress
        self.stops += sup.stop > 0
        self.interventions += (scale != 1.0) | (sup.corrected & (qdot != qdot_cmd).any(axis=1))
        return qdot, scale.copy()

    def diagnostics(self) -> dict:
        sup = self.supervisor
        return {**super().diagnostics(), "mode": self.mode, "active": sup.active.copy(), "f_ar": sup.f_used.copy(),
                "blocked": np.array([STOPS[c] if c > 0 else None for c in sup.stop], dtype=object),
                "b_sm_norm": np.linalg.norm(sup.b_sm, axis=1)}


class PerRobot(BatchFilter):
    """B scalar filters (``smgym.filters.Filter``), each called with its robot's state: any filter, one call per
    robot and period (a CBF-QP solves one QP per robot)."""

    def __init__(self, filters: list[Filter]):
        f0 = filters[0]
        super().__init__(len(filters), f0.n, f0.N)
        self.filters = filters
        self.name = f0.name
        self.chattering_bound = f0.chattering_bound

    def reset(self, mask: np.ndarray | None = None) -> None:
        super().reset(mask)
        for r in range(self.B) if mask is None else np.flatnonzero(mask):
            self.filters[r].reset()

    @staticmethod
    def robot(state: ArmState, r: int) -> ArmState:
        """Robot r's state (views) out of a batched one."""
        kin = state.kin
        one = None if kin is None else KinState(kin.q[r], kin.frames[r], kin.points[r], kin.jacobians[r])
        return ArmState(state.q[r], state.qdot[r], float(state.t[r]), one, state.J[r], state.sigma[r],
                        state.grad[r], state.dsdt[r])

    def check_start(self, state: ArmState, mask: np.ndarray | None = None) -> None:
        for r in range(self.B) if mask is None else np.flatnonzero(mask):
            self.filters[r].check_start(self.robot(state, r))

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qdot, scale = np.empty((self.B, self.n)), np.empty(self.B)
        for r, f in enumerate(self.filters):
            i0, s0 = f.interventions, f.stops
            qdot[r], scale[r] = f(self.robot(state, r), qdot_cmd[r])
            self.interventions[r] += f.interventions != i0
            self.stops[r] += f.stops != s0
        return qdot, scale

    def diagnostics(self) -> dict:
        per = [f.diagnostics() for f in self.filters]
        out = super().diagnostics()
        for key in ("f_ar", "blocked"):
            if key in per[0]:
                out[key] = np.array([d[key] for d in per], dtype=object if key == "blocked" else float)
        return out


def make_batch_filter(name, scenario, B: int, *, actuation: str = "ideal", **params) -> BatchFilter:
    """A batched filter for B robots of ``scenario``: "none", "sliding-mode" (one compiled call for all robots) or
    "cbf-qp" (robot by robot), with the same parameters as ``make_filter``."""
    from . import make_filter

    if name is None or name == "none":
        if params:
            raise ValueError(f"the 'none' filter takes no parameters, got {sorted(params)}")
        return BatchPassThrough(B, scenario.robot.n, scenario.constraints.size)
    if isinstance(name, Filter):
        raise ValueError("a vector environment needs a filter per robot: pass the filter's name and parameters "
                         f"(filter='sliding-mode', ...), not a {type(name).__name__} object")
    if name == "sliding-mode":
        return BatchSlidingMode(scenario, B, actuation=actuation, **params)
    told = {"actuation": actuation} if name in ("sliding-mode", "cbf-qp") else {}
    return PerRobot([make_filter(name, scenario, **told, **params) for _ in range(B)])
