"""The sliding-mode supervisor of Fig. 4 (Sections 3-4) for one arm: ``BatchSupervisor``'s batch of one.

q_dot = f_AR q_dot_cmd + B b_SM,                 eq. (6)/(38) with b_c inside q_dot_cmd, scaled as Sec. 4.3
phi   = sigma + K (nabla sigma^T q_dot + d sigma/dt)   eq. (39), Sec. 4.6
u     = 0 if no supervised phi_i > 0, else u_plus d/||d|| from the law        eqs. (18), (36) / (35) / (25)
b_SM <- b_SM + Ts alpha (u - b_SM)                eq. (40), Euler

The sample itself is written once, in ``smgym.supervisor.kernels``; this class holds one robot's arrays of it and
reports each sample as a ``StepInfo``.

Beyond the paper, optional (``SupervisorParams.block_violation``, the environments' filter arms it): a transversal
constraint whose sigma exceeds block_violation times its chattering bound (51) counts as active whatever its phi,
and while the commanded motion still drives it out the task is stopped (q_dot = B b_SM, reported as
blocked = "violation", which takes precedence over "repeated").

Beyond the paper, optional (``SupervisorParams.non_transversal = "yield"``): a row failing eq. (44) is supervised
with B = I through a second filter state b_Y instead of stopping the arm: q_dot = f_AR q_dot_cmd + B b_SM + b_Y.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..control.actuation import RateLimiter
from .batch import BatchSupervisor, InitialStateError, StepInfo
from .params import SupervisorParams

__all__ = ["InitialStateError", "SlidingModeSupervisor", "StepInfo"]


class SlidingModeSupervisor:
    """The supervisor block for N constraints on an n-joint arm (``BatchSupervisor`` of one robot).

    Args:
        K: approach parameter per constraint (s), scalar or (N,), eq. (39).
        n: number of joints.
        params: the other settings.
        names: the constraints' names (N,), for messages (default "#0", "#1", ...).
        limiter: the joints' velocity interface (``smgym.control.actuation.RateLimiter``), or None for Assumption 1
            (the paper). With it, phi (39) is evaluated with the velocity the joints will really reach this period and
            the returned velocity is one they can reach (the limiter is advanced by each sample).
        brake_share: with a limiter, the share of the joints' acceleration limits a stop is counted on to use: phi_i
            = sigma_i + max(K_i sigma_dot_i, D_i) with D_i the row's stopping distance, and the guard and the
            non-transversal block (Sec. 4.4) judge sigma_i + max(D_i, 0), where a stop would end; None keeps K and
            sigma.

    Attributes:
        batch: the ``BatchSupervisor`` of one robot that runs the samples.
        law_fallbacks: samples since the reset in which the qp law fell back to eq. (35) (rows in B; the yielding
            rows' in ``yield_fallbacks``).
    """

    def __init__(self, K, n: int, params: SupervisorParams, names: Sequence[str] | None = None, *,
                 limiter: RateLimiter | None = None, brake_share: float | None = None):
        self._view(BatchSupervisor(K, n, 1, params, task=True, names=names, limiter=limiter,
                                   brake_share=brake_share))
        self.reset()

    @classmethod
    def of(cls, batch: BatchSupervisor) -> SlidingModeSupervisor:
        """The supervisor of an existing ``BatchSupervisor`` of one robot (its state, not a copy)."""
        if batch.B != 1:
            raise ValueError(f"a SlidingModeSupervisor is a batch of one robot, got B = {batch.B}")
        view = cls.__new__(cls)
        view._view(batch)
        return view

    def _view(self, batch: BatchSupervisor) -> None:
        self.batch = b = batch
        self.N, self.n, self.K, self.names, self.params = b.N, b.n, b.K, b.names, b.params
        self.Ts, self.u_plus, self.alpha = b.params.Ts, b.params.u_plus, b.params.alpha
        self.chattering_bound = b.chattering_bound
        self.limiter, self.brake_share = b.limiter, b.brake_share
        self._yield = b.params.non_transversal == "yield"

    def reset(self) -> None:
        """Back to the initial state: b_SM = 0, f_AR = 1."""
        self.batch.reset()
        if self.limiter is not None and self.limiter.robots is None:
            self.limiter.reset()

    @property
    def info(self) -> StepInfo | None:
        """The last sample's ``StepInfo`` (a fresh copy at each access; None before the first sample after a
        reset)."""
        return self.batch.info(0) if self.batch.sampled[0] else None

    @property
    def time_scale(self) -> float:
        """The factor for the reference's motion rate after the last sample (f_AR, 0 while blocked)."""
        return float(self.batch.time_scale[0])

    @property
    def law_fallbacks(self) -> int:
        return int(self.batch.law_fallbacks[0])

    @property
    def yield_fallbacks(self) -> int:
        """Samples since the reset in which the qp law fell back to eq. (35) for the yielding rows."""
        return int(self.batch.yield_fallbacks[0])

    @property
    def b_sm(self) -> np.ndarray:
        """The filter state b_SM (n,), rad/s."""
        return self.batch.b_sm[0]

    @property
    def b_y(self) -> np.ndarray | None:
        """The yield state b_Y (n,), rad/s, with ``non_transversal="yield"``; None otherwise."""
        return self.batch.b_y[0] if self._yield else None

    @property
    def f_ar(self) -> float:
        return float(self.batch.f_ar[0])

    @property
    def idle(self) -> bool:
        """b_SM (and b_Y) is exactly 0: with f_AR = 1 and no block, the next sample returns the command unchanged
        (with a limiter: as far as the joints can follow it)."""
        return bool(self.batch.idle()[0])

    @property
    def progress(self) -> float:
        """With a limiter: the task time-scale that the last output really moves the task at (``task_progress``)."""
        return float(self.batch.progress[0])

    def check_initial(self, sigma: np.ndarray) -> None:
        """The initial state's constraint values (N,): raise InitialStateError naming the constraints outside
        (sigma > initial_tol) when ``params.initial`` is "raise"; with "reach", drive the state in (footnote 4).
        Called by the first sample after a reset; an environment calls it at reset, before any step."""
        self.batch.check_initial(np.asarray(sigma, dtype=float).reshape(1, -1))

    # ------------------------------------------------------------------ the sample
    def step(self, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray, B, qdot_cmd: np.ndarray,
             J: np.ndarray | None = None) -> np.ndarray:
        """One sample. Returns the joint velocity to apply (n,) rad/s; see ``info`` and ``time_scale``.

        Args:
            sigma: constraint values (N,).
            grad: constraint gradients (N, n).
            dsdt: explicit time derivatives of the constraints (N,) 1/s.
            B: null-space map (n, n) of the task, None for joint-space supervision (B = I), or a
                ``smgym.resolution.NullSpace`` (the task Jacobian and its resolver: B is made only in the samples that
                need it, b_SM not yet 0 or a constraint active).
            qdot_cmd: commanded joint velocity J^+ p_dot_d + B b_c at full task rate (n,) rad/s.
            J: the task Jacobian (m, n), for ``progress`` with a limiter (a NullSpace brings its own).
        """
        N, n = self.N, self.n
        explicit = isinstance(B, np.ndarray)
        if sigma.shape != (N,) or grad.shape != (N, n) or dsdt.shape != (N,) or qdot_cmd.shape != (n,) \
                or (explicit and B.shape != (n, n)):
            self._shape_error(sigma, grad, dsdt, B, qdot_cmd)
        if explicit and not np.all(np.isfinite(B)):
            bad = ~np.isfinite(B)
            raise ValueError(f"B has non-finite entries at {np.argwhere(bad).tolist()}: {B[bad]}")
        batch = self.batch
        if B is None:
            Jb = None if J is None else J[None]
            qdot = batch.step(sigma[None], grad[None], dsdt[None], Jb, qdot_cmd[None], identity=True)
        elif explicit:
            Jb = None if J is None else J[None]
            qdot = batch.step(sigma[None], grad[None], dsdt[None], Jb, qdot_cmd[None], B=B[None])
        else:
            qdot = batch.step(sigma[None], grad[None], dsdt[None], B.J[None], qdot_cmd[None], resolver=B.resolver)
        return qdot[0]

    def _shape_error(self, sigma, grad, dsdt, B, qdot_cmd):
        N, n = self.N, self.n
        want = {"sigma": (N,), "grad": (N, n), "dsdt": (N,), "B": (n, n), "qdot_cmd": (n,)}
        got = {"sigma": sigma, "grad": grad, "dsdt": dsdt, "B": B, "qdot_cmd": qdot_cmd}
        for name, shape in want.items():
            if name == "B" and not isinstance(got[name], np.ndarray):
                continue
            s = np.shape(got[name])
            if s != shape:
                raise ValueError(f"{name} must have shape {shape}, got {s}")
