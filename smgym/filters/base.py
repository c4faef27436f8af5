"""The filter slot of the control loop: what a safety filter sees at one control step and what it returns.

Every control period the environment hands the filter an ``ArmState`` and the commanded joint velocity
q_dot_cmd; the filter returns the joint velocity to apply and the task time-scale (the paper's f_AR, which
slows the reference as Sec. 6.1 does; 0 stops it). Filters are small objects with one job each: the
sliding-mode supervisor (``SlidingModeFilter``), the unfiltered arm (``PassThrough``), and later rivals
(a CBF-QP) plug into the same slot.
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
