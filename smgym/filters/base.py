"""The filter slot of the control loop: what a safety filter sees at one control step and what it returns.

Every control period the loop hands the filter an ``ArmState`` and the commanded joint velocity q_dot_cmd; the
filter returns the joint velocity to apply and the task time-scale (the paper's f_AR, which slows the reference as
Sec. 6.1 does; 0 stops it). Two forms of the same contract:

- ``Filter``: one arm, arrays (n,), (N,), ...: what a user writes (the sliding-mode supervisor ``SlidingModeFilter``,
  the unfiltered arm ``PassThrough``, the CBF-QP rival).
- ``BatchFilter``: B arms at once, every array with a leading robot axis (q (B, n), J (B, m, n), sigma (B, N), ...),
  returning velocities (B, n) and time-scales (B,): what the loop runs (``ArmEnv`` with B = 1, ``ArmVectorEnv``).
  ``PerRobot`` runs B ``Filter`` objects, one call each; ``Filter.as_batch`` is a filter's batch of one.
"""

from __future__ import annotations

import numpy as np

from ..control import kernels
from ..robots.chain import KinState


class ArmState:
    """The arm at one control step. Shapes: n joints, m task coordinates, N constraints (for B robots at once,
    ``smgym.filters.batch``, every array has a leading robot axis B and ``t`` is (B,)).

    Attributes:
        q: joint positions (n,) rad.
        qdot: measured joint velocities (n,) rad/s.
        t: time (s) since reset.
        kin: forward kinematics at q (point positions and Jacobians).
        J: task Jacobian (m, n) (eq. 2).
        sigma: constraint values (N,) (<= 0 when fulfilled).
        grad: constraint gradients (N, n).
        dsdt: explicit time derivatives of the constraints (N,) 1/s (moving constraints, Sec. 4.6).
    """

    __slots__ = ("q", "qdot", "t", "kin", "J", "sigma", "grad", "dsdt")

    def __init__(self, q, qdot, t, kin: KinState, J, sigma, grad, dsdt):
        self.q = q
        self.qdot = qdot
        self.t = t
        self.kin = kin
        self.J = J
        self.sigma = sigma
        self.grad = grad
        self.dsdt = dsdt

    def robot(self, r: int) -> ArmState:
        """Robot r's state (views) out of a batched one."""
        kin = self.kin
        one = None if kin is None else KinState(kin.q[r], kin.frames[r], kin.points[r], kin.jacobians[r])
        return ArmState(self.q[r], self.qdot[r], float(self.t[r]), one, self.J[r], self.sigma[r], self.grad[r],
                        self.dsdt[r])

    def batch_of_one(self) -> ArmState:
        """This one arm's state as a batch of one (views with a leading robot axis of 1)."""
        kin = self.kin
        one = None if kin is None else KinState(kin.q[None], kin.frames[None], kin.points[None], kin.jacobians[None])
        return ArmState(self.q[None], self.qdot[None], np.array([self.t], dtype=float), one, self.J[None],
                        self.sigma[None], self.grad[None], self.dsdt[None])


class Filter:
    """Base of the filters. Subclasses implement ``__call__`` and may extend ``diagnostics``.

    Attributes:
        name: the filter's registry name.
        n: number of joints; N: number of constraints.
        chattering_bound: the largest sigma (N,) the filter promises to keep (inf where it promises nothing).
        interventions: calls whose returned velocity or time-scale differed from the command's (since construction;
            a filter may zero it at reset; ``SafetyFilter`` counts per step either way).
        stops: calls since the last reset that dropped the command to keep the constraints (the sliding-mode
            filter's blocking, the QP's fallback to a stop).
    """

    name = "filter"

    def __init__(self, n: int, N: int):
        self.n, self.N = int(n), int(N)
        self.chattering_bound = np.full(self.N, np.inf)
        self.interventions = 0
        self.stops = 0

    def reset(self) -> None:
        """Back to the initial state (called by the environment's reset)."""

    def check_start(self, state: ArmState) -> None:
        """Called by the environment's reset with the initial state: raise if the filter refuses to start there
        (the sliding-mode filter outside its constraints, unless told to drive the arm in). Default: accept."""

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, float]:
        """Joint velocity to apply (n,) rad/s and the task time-scale in [0, 1]."""
        raise NotImplementedError

    def diagnostics(self) -> dict:
        """What the last call did, as plain Python values (for ``info``)."""
        return {"name": self.name}

    def as_batch(self) -> BatchFilter:
        """This filter as the control loop runs it: a ``BatchFilter`` of one robot. By default ``PerRobot([self])``,
        which calls this filter with the robot's state; a filter with a batched form of its own
        (``SlidingModeFilter``) returns that."""
        return PerRobot([self])


def task_progress(J: np.ndarray, qdot: np.ndarray, qdot_cmd: np.ndarray, default: float) -> float:
    """The task time-scale that matches a filtered velocity: how far ``qdot`` (n,) rad/s moves the task along the
    command's task velocity J q_dot_cmd (J (m, n)), (J q_dot . J q_dot_cmd) / |J q_dot_cmd|^2 in [0, 1] (``default``
    when the command does not move the task). A filter whose output the joints' limits slow down (or a stop still
    braking) returns it, so the reference waits for the arm instead of running ahead of it. (A compiled loop,
    ``smgym.control.kernels``: one call instead of four numpy ones.)"""
    return kernels.task_progress(J[None], 0, qdot[None], qdot_cmd[None], float(default))


class PassThrough(Filter):
    """No filter: q_dot = q_dot_cmd, time-scale 1."""

    name = "none"

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, float]:
        return qdot_cmd, 1.0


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


class PerRobot(BatchFilter):
    """B scalar filters (``Filter``), each called with its robot's state: any filter, one call per robot and period
    (a CBF-QP solves one QP per robot). ``filters`` may be the same object B times only for B = 1."""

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

    def check_start(self, state: ArmState, mask: np.ndarray | None = None) -> None:
        for r in range(self.B) if mask is None else np.flatnonzero(mask):
            self.filters[r].check_start(state.robot(r))

    def __call__(self, state: ArmState, qdot_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qdot, scale = np.empty((self.B, self.n)), np.empty(self.B)
        for r, f in enumerate(self.filters):
            i0, s0 = f.interventions, f.stops
            qdot[r], scale[r] = f(state.robot(r), qdot_cmd[r])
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
