"""``BatchSupervisor``: the sliding-mode supervisor for B robots at once, one compiled call per sample
(``smgym.supervisor.kernels``).

It takes the sample of ``SlidingModeSupervisor`` that the environments run by default: the transpose law (eq. 36),
ideal joints, the guard ``block_violation`` and blocking (Sec. 4.4), f_AR (Sec. 4.3). Each robot keeps its own
b_SM, f_AR, active set and blocking count, and is reset on its own. ``supports`` says whether a parameter set is
one of these; ``smgym.filters.batch`` runs the others robot by robot through ``SlidingModeSupervisor``.
"""

from __future__ import annotations

import numpy as np

from ..resolution import kernels as resolution_kernels
from ..resolution.projector import COND
from ..robots.chain import PARALLEL
from . import kernels
from .params import SupervisorParams
from .supervisor import InitialStateError


def supports(params: SupervisorParams) -> str | None:
    """None when ``BatchSupervisor`` runs ``params``, else the setting it does not."""
    if params.law != "transpose":
        return f"law={params.law!r}"
    if params.non_transversal != "block":
        return f"non_transversal={params.non_transversal!r}"
    if params.variant is not None:
        return f"variant={params.variant!r}"
    return None


class BatchSupervisor:
    """The supervisor for B robots, N constraints with approach parameters ``K`` (N,) s, n joints.

    Args:
        K: approach parameters (N,) s.
        n: joints; B: robots.
        params: the settings (``supports(params)`` must be None).
        resolver: the task's ``smgym.resolution.Resolver`` (B b_SM in the task's null space: ``step`` takes the task
            Jacobians; the resolver's SVD decides for an ill-conditioned J), or None for B = I (joint mode).
        names: the constraints' names (N,), for messages.

    Attributes (per robot, after ``step``): ``active`` (B, N) bool, ``stop`` (B,) codes (``kernels.STOPS``),
    ``corrected`` (B,) (B b_SM was added), ``time_scale`` (B,), ``b_sm`` (B, n) rad/s, ``f_ar`` (B,), ``phi`` and
    ``sigma_dot`` (B, N) of eq. (39) with the commanded q_dot, ``u`` (B, n) the switching action u_SM (rad/s).
    """

    def __init__(self, K: np.ndarray, n: int, B: int, params: SupervisorParams, *, resolver=None, names=None):
        why = supports(params)
        if why is not None:
            raise ValueError(f"BatchSupervisor runs the transpose law with blocking only, not {why}")
        self.K = np.ascontiguousarray(K, dtype=float)
        N = self.K.shape[0]
        self.N, self.n, self.B = N, int(n), int(B)
        self.params = params
        self.task = resolver is not None
        self.resolver = resolver
        self.names = tuple(names) if names is not None else tuple(f"#{i}" for i in range(N))
        self._alpha_K = params.alpha * self.K
        self._gain = params.Ts * params.alpha  # eq. (40), Euler
        self._ar_gain = 0.0 if params.alpha_ar is None else params.Ts * params.alpha_ar
        self._floor = 1e-12 * params.u_plus
        self._tol2 = params.transversality_tol**2
        self._gains = np.array([params.u_plus, self._gain, self._ar_gain, self._floor, self._tol2, 0.0,
                                params.block_steps], dtype=float)
        self.chattering_bound = params.chattering_bound(self.K)  # eq. (51)
        self._block_tol = self.chattering_bound if params.block_sigma is None else np.full(N, params.block_sigma)
        self._guard = np.zeros(0) if params.block_violation is None else params.block_violation * self.chattering_bound
        self._gains[5] = max(COND, resolver.rcond**2) if self.task else 0.0
        B, n = self.B, self.n
        self.b_sm = np.zeros((B, n))
        self._peak = np.zeros(B)
        self.f_ar = np.ones(B)
        self._previous = np.zeros((B, N), dtype=np.bool_)
        self._count = np.zeros(B, dtype=np.int64)
        self.reaching = np.zeros(B, dtype=np.bool_)
        self.active = np.zeros((B, N), dtype=np.bool_)
        self.stop = np.zeros(B, dtype=np.int64)
        self.corrected = np.zeros(B, dtype=np.bool_)
        self.time_scale = np.ones(B)
        self._Bm, self._gb = np.zeros((B if self.task else 0, n, n)), np.zeros((B, N, n))
        self._vec, self._row = np.zeros((B, 2, n)), np.zeros((B, 2, N))  # [B b_SM, u_SM], [phi, sigma_dot]
        self.u, self.phi, self.sigma_dot = self._vec[:, 1], self._row[:, 0], self._row[:, 1]
        self._proj = np.zeros(B, dtype=np.int8)
        self._work = resolution_kernels.workspace(B if self.task else 0, n)
        self._none_J = np.zeros((0, 0, n))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Robots ``mask`` (B,) bool (default all) back to b_SM = 0, f_AR = 1, no history."""
        m = slice(None) if mask is None else mask
        self.b_sm[m] = 0.0
        self._peak[m] = 0.0
        self.f_ar[m] = 1.0
        self._previous[m] = False
        self._count[m] = 0
        self.reaching[m] = False
        self.stop[m] = 0
        self.time_scale[m] = 1.0

    def check_initial(self, sigma: np.ndarray, mask: np.ndarray | None = None) -> None:
        """The robots' initial constraint values (B, N): InitialStateError naming the first robot and constraints
        outside (sigma > initial_tol) with ``initial="raise"``; with "reach" those robots are driven in (footnote 4)."""
        m = np.ones(self.B, dtype=bool) if mask is None else mask
        outside = (sigma > self.params.initial_tol) & m[:, None]
        if not outside.any():
            return
        if self.params.initial == "raise":
            r = int(np.flatnonzero(outside.any(axis=1))[0])
            listed = ", ".join(f"{self.names[i]}: sigma = {sigma[r, i]:.4g}" for i in np.flatnonzero(outside[r]))
            raise InitialStateError(f"robot {r}: initial state outside the allowed set ({listed}); start inside, or "
                                    "let the supervisor drive it in (footnote 4) with initial='reach'")
        self.reaching |= outside.any(axis=1)

    def step(self, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray, J: np.ndarray | None,
             qdot_cmd: np.ndarray) -> np.ndarray:
        """One sample for every robot: sigma (B, N), grad (B, N, n), dsdt (B, N) 1/s, the task Jacobians J (B, m, n)
        (None in joint mode), the commands qdot_cmd (B, n) rad/s at full task rate. Returns q_dot (B, n) rad/s (a
        fresh array); ``time_scale`` (B,) and the other attributes hold the rest."""
        B, N, n = self.B, self.N, self.n
        if sigma.shape != (B, N) or grad.shape != (B, N, n) or dsdt.shape != (B, N) or qdot_cmd.shape != (B, n):
            raise ValueError(f"sigma, grad, dsdt, qdot_cmd must have shapes {(B, N)}, {(B, N, n)}, {(B, N)}, {(B, n)}, "
                             f"got {sigma.shape}, {grad.shape}, {dsdt.shape}, {qdot_cmd.shape}")
        if self.task and (J is None or J.ndim != 3 or J.shape[0] != B or J.shape[2] != n):
            raise ValueError(f"task mode needs the task Jacobians J (B, m, n) = ({B}, m, {n}), got "
                             f"{None if J is None else J.shape}")
        qdot = np.empty((B, n))
        wide = B >= PARALLEL
        run = kernels.step_parallel if wide else kernels.step
        proj = self._proj
        proj[:] = 0
        Jb = self._none_J if J is None else J
        args = (sigma, grad, dsdt, Jb, self._Bm, proj, self._work, self.task, qdot_cmd, self.K, self._alpha_K,
                self._gains, self._block_tol, self._guard, self.b_sm, self._peak, self.f_ar, self._previous,
                self._count, self.reaching, qdot, self.time_scale, self.active, self.stop, self.corrected, self._gb,
                self._vec, self._row)
        run(*args)
        redo = proj == 2
        if redo.any():  # J too ill-conditioned for the normal equations: B from the resolver's SVD (eqs. 5-8)
            proj[:] = 3
            proj[redo] = 1
            for r in np.flatnonzero(redo):
                self._Bm[r] = self.resolver(J[r]).B
            run(*args)
        bad = self.stop < 0
        if bad.any():
            self._finite_error(int(np.flatnonzero(bad)[0]), sigma, grad, dsdt, qdot_cmd)
        return qdot

    def _finite_error(self, r: int, sigma, grad, dsdt, qdot_cmd):
        self.stop[r] = 0
        for name, a in (("sigma", sigma[r]), ("grad", grad[r]), ("dsdt", dsdt[r]), ("qdot_cmd", qdot_cmd[r])):
            bad = ~np.isfinite(a)
            if bad.any():
                raise ValueError(f"robot {r}: {name} has non-finite entries at {np.argwhere(bad).tolist()}: {a[bad]}")
        raise ValueError(f"robot {r}: the supervisor's phi overflowed to a non-finite value")
