"""``BatchSupervisor``: the sliding-mode supervisor of Fig. 4 for B robots at once, one compiled call per sample
(``smgym.supervisor.kernels``, where the sample is written).

Every setting of ``SupervisorParams`` runs here: the transpose, pinv and qp laws (eqs. 36, 35, 25; the QP is one daqp
solve per robot that needs it, between the kernel's two parts), yielding, the variants, the bound (37), the guard,
blocking (Sec. 4.4), f_AR (Sec. 4.3), and rate-limited joints (a ``RateLimiter``: phi with the velocity the joints
will really reach, braking-aware with ``brake_share``). Each robot keeps its own b_SM, b_Y, f_AR, active set and
blocking count, and is reset on its own. ``SlidingModeSupervisor`` is its batch of one.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import per_item
from ..control.actuation import RateLimiter
from ..jit import PARALLEL
from ..resolution import kernels as resolution_kernels
from ..resolution.projector import COND
from . import kernels as k
from .params import SupervisorParams
from .variants import AMPLITUDE_MARGIN, VARIANT_CODES, engage_limit


class InitialStateError(ValueError):
    """The initial state is outside the allowed set and the supervisor was told to refuse it."""


class StepInfo:
    """What one supervisor sample did, for one robot (``BatchSupervisor.info``).

    Attributes:
        phi: phi_i (N,) of eq. (39) with the commanded q_dot.
        sigma_dot: d sigma_i / dt (N,) with the commanded q_dot.
        active: supervised constraints with phi_i > 0 (or beyond the guard) (N,) bool, yielding ones included.
        unsupervised: indices of constraints with phi_i > 0 that failed transversality (eq. 44) and are not
            supervised (with ``non_transversal="yield"``: those that cannot yield either).
        u: the switching action u_SM (n,), rad/s.
        f_ar: auto-regulation factor used in this sample.
        time_scale: factor for the reference's motion rate (f_AR, or 0 while blocked).
        blocked: None, "repeated" or "non-transversal" (Sec. 4.4), or "violation" (the guard of
            ``SupervisorParams.block_violation``).
        reaching: the state is being driven into Phi from outside (footnote 4).
        sv_min: smallest singular value of nabla sigma^T B over the active set (inf if none active; nan when
            several are active and ``report_bound`` is off).
        u_lower: lower bound on u_plus from (37) or (34), 0 if none active, nan if not estimated.
        corrected: B b_SM (or b_Y) was added to the command in this sample (b_SM was not exactly 0).
        fallback: the qp law (eq. 25) was infeasible in this sample and fell back to eq. (35).
        yielding: indices of the constraints supervised with B = I in this sample (``non_transversal="yield"``).
        engaged: the variant's rules ran in this sample (``params.variant``).
    """

    __slots__ = ("_rows", "_masks", "u", "f_ar", "time_scale", "blocked", "reaching", "sv_min", "u_lower",
                 "corrected", "fallback", "engaged")

    def __init__(self, fs: list, cs: list, rs: np.ndarray, ms: np.ndarray, u: np.ndarray):
        """From one robot's rows of the kernel's arrays (``smgym.supervisor.kernels``): its floats and integers as
        lists, its rows (NR, N) and masks (NM, N) (copied here), and u_SM (n,)."""
        self._rows, self._masks = rs.copy(), ms.copy()
        self.u = u
        self.f_ar, self.time_scale = fs[k.F_USED], fs[k.SCALE]
        self.sv_min, self.u_lower = fs[k.SV_MIN], fs[k.U_LOWER]
        self.blocked = k.STOPS[cs[k.STOP]]
        self.reaching, self.corrected = bool(cs[k.REACHING]), bool(cs[k.CORRECTED])
        self.fallback, self.engaged = bool(cs[k.FALLBACK]), bool(cs[k.ENGAGED])

    @property
    def phi(self) -> np.ndarray:
        return self._rows[k.PHI]

    @property
    def sigma_dot(self) -> np.ndarray:
        return self._rows[k.SDOT]

    @property
    def active(self) -> np.ndarray:
        return self._masks[k.ACTIVE]

    @property
    def unsupervised(self) -> np.ndarray:
        return self._masks[k.UNSUP].nonzero()[0]

    @property
    def yielding(self) -> np.ndarray:
        return self._masks[k.YIELDS].nonzero()[0]


_LAW_CODES = {"transpose": k.TRANSPOSE, "pinv": k.PINV, "qp": k.QP}


def _flag(col: int, doc: str) -> property:
    """A per-robot bool view (B,) of the kernel's integer column ``col``."""
    return property(lambda self: self._cs[:, col].astype(bool), doc=doc)


class BatchSupervisor:
    """The supervisor for B robots, N constraints with approach parameters ``K`` (N,) s, n joints.

    Args:
        K: approach parameters (N,) s (or one for all), eq. (39); finite and > 0.
        n: joints; B: robots.
        params: the settings.
        resolver: the task's ``smgym.resolution.Resolver``: B b_SM acts in the task's null space (``step`` takes the
            task Jacobians; the resolver's SVD decides for an ill-conditioned J); None for B = I (joint mode) unless
            ``task`` is set.
        task: task mode without a resolver (``step`` is then given the projectors B, or a resolver per call).
        names: the constraints' names (N,), for messages.
        limiter: the joints' velocity interface (``smgym.control.actuation.RateLimiter``, of B robots, or of one when
            B = 1), or None for Assumption 1 (the paper). With it phi (39) is evaluated with the velocity the joints
            will really reach this period, the returned velocity is one they can reach (the limiter's ``last`` is
            advanced by each sample) and ``progress`` is the task time-scale that matches it.
        brake_share: with a limiter, the share of the joints' acceleration limits a stop is counted on: phi_i =
            sigma_i + max(K_i sigma_dot_i, D_i), D_i the row's stopping distance, and the guard and the
            non-transversal block judge sigma_i + max(D_i, 0), where a stop would end; None keeps K and sigma.

    Attributes (per robot, after ``step``; views, valid until the next step): ``active`` (B, N) bool (the supervised
    rows with phi_i > 0 or beyond the guard, yielding ones included), ``unsupervised`` and ``yielding`` (B, N) bool,
    ``stop`` (B,) codes (``kernels.STOPS``), ``corrected`` (B,) (B b_SM or b_Y was added), ``time_scale`` (B,)
    (f_AR, 0 while stopped), ``progress`` (B,) (with a limiter: the time-scale the output really moves the task at),
    ``b_sm``, ``b_y``, ``u`` (B, n) rad/s, ``f_ar`` (B,), ``f_used`` (B,) (the f_AR this sample used), ``phi`` and
    ``sigma_dot`` (B, N) of eq. (39) with the commanded q_dot, ``sv_min`` and ``u_lower`` (B,) (inf and 0 with no row
    active; NaN when not estimated, ``report_bound`` off), ``fallback`` (B,) (eq. 25 fell back to eq. 35),
    ``law_fallbacks`` and ``yield_fallbacks`` (B,) since the reset, ``stops`` and ``interventions`` (B,) the samples
    since the reset that stopped the command and that changed the applied velocity (``progress``'s time scale with a
    limiter) or the time scale, ``engaged`` (B,) (a variant's rules ran),
    ``reaching`` (B,), ``limiter_scale`` (B,) (how far the joints' limits let the command through, 1 without).
    ``chattering_bound`` (N,): eq. (51).
    """

    def __init__(self, K, n: int, B: int, params: SupervisorParams, *, resolver=None, task: bool | None = None,
                 names=None, limiter: RateLimiter | None = None, brake_share: float | None = None):
        K = np.asarray(K, dtype=float)
        N = K.size if K.ndim else 1
        self.K = per_item("K", K, N)
        for i, x in enumerate(self.K):
            if not (math.isfinite(x) and x > 0.0):
                raise ValueError(f"K of constraint {i} must be a positive finite number, got {x!r}")
        self.N, self.n, self.B = N, int(n), int(B)
        self.names = tuple(f"#{i}" for i in range(N)) if names is None else tuple(names)
        if len(self.names) != N:
            raise ValueError(f"names must have {N} entries (one per constraint), got {len(self.names)}")
        self.params = p = params
        self.resolver = resolver
        self.task = resolver is not None if task is None else bool(task)
        if brake_share is not None and not (limiter is not None and 0.0 < brake_share <= 1.0):
            raise ValueError(f"brake_share must be in (0, 1] and needs a limiter, got {brake_share!r}")
        self.limiter, self.brake_share = limiter, brake_share
        self.chattering_bound = p.chattering_bound(self.K)  # eq. (51)
        self.rowp = np.empty((k.NRP, N))
        self.rowp[k.K_], self.rowp[k.AK], self.rowp[k.K_TS] = self.K, p.alpha * self.K, self.K / p.Ts
        self.rowp[k.BLOCK_TOL] = self.chattering_bound if p.block_sigma is None else p.block_sigma
        self.rowp[k.GUARD] = np.inf if p.block_violation is None else p.block_violation * self.chattering_bound
        ar_on = p.alpha_ar is not None
        self.gains = np.zeros(k.NG)
        g = self.gains
        g[k.U_PLUS], g[k.GAIN], g[k.AR_GAIN] = p.u_plus, p.Ts * p.alpha, p.Ts * p.alpha_ar if ar_on else 0.0
        g[k.FLOOR], g[k.TOL2] = 1e-12 * p.u_plus, p.transversality_tol**2  # a b_SM below the floor is set to 0
        g[k.BLOCK_STEPS], g[k.INITIAL_TOL], g[k.SET_TOL2] = p.block_steps, p.initial_tol, p.yield_tol**2
        g[k.AR_LIMIT] = engage_limit(p.alpha, p.u_plus, p.alpha_ar) if ar_on else np.inf
        g[k.RCOND], g[k.MARGIN] = 1e-9, AMPLITUDE_MARGIN  # pinv's footnote-1 tolerance; the in-band amplitude's
        g[k.COND], self._cond_of = self._cond(resolver), resolver
        self.flags = np.zeros(k.NFL, dtype=np.int64)
        f = self.flags
        f[k.TASK], f[k.LAW], f[k.YIELD] = self.task, _LAW_CODES[p.law], p.non_transversal == "yield"
        f[k.VARIANT] = VARIANT_CODES[p.variant]
        f[k.REPORT] = p.report_bound or p.variant is not None  # a variant may use the bound (37)
        f[k.BRAKE], f[k.HAS_GUARD] = brake_share is not None, p.block_violation is not None
        f[k.EQUAL_K], f[k.LIMITED], f[k.AR_ON] = bool(np.all(self.K == self.K[0])), limiter is not None, ar_on
        self.limp = limiter.table(brake_share or 1.0) if limiter is not None else np.zeros((0, self.n))
        self._qp = None
        if p.law == "qp":
            from .laws import MinNormQP

            self._qp = MinNormQP()
        B, n = self.B, self.n
        self._fs, self._cs = np.zeros((B, k.NF)), np.zeros((B, k.NC), dtype=np.int64)
        self._vs, self._rs = np.zeros((B, k.NV, n)), np.zeros((B, k.NR, N))
        self._ms = np.zeros((B, k.NM, N), dtype=np.bool_)
        self._gb, self._grad_prev = np.zeros((B, N, n)), np.zeros((B, N, n))
        self._Bm = np.zeros((B if self.task else 0, n, n))
        self._work = resolution_kernels.workspace(B if self.task else 0, n)
        self._none_J, self._none_v = np.zeros((0, 0, n)), np.zeros((0, n))
        self._checked = np.zeros(B, dtype=bool)
        self._task_now = self.task
        fs, cs, vs, rs, ms = self._fs, self._cs, self._vs, self._rs, self._ms
        self.f_ar, self.time_scale, self.progress = fs[:, k.F_AR], fs[:, k.SCALE], fs[:, k.PROGRESS]
        self.f_used, self.sv_min, self.u_lower, self.limiter_scale = (fs[:, k.F_USED], fs[:, k.SV_MIN],
                                                                      fs[:, k.U_LOWER], fs[:, k.LIM_S])
        self.stop, self.law_fallbacks, self.yield_fallbacks = cs[:, k.STOP], cs[:, k.LAW_FALLBACKS], \
            cs[:, k.YIELD_FALLBACKS]
        self.stops, self.interventions = cs[:, k.STOPS_SINCE], cs[:, k.INTERVENTIONS]
        self.b_sm, self.b_y, self.u = vs[:, k.B_SM], vs[:, k.B_Y], vs[:, k.U]
        self.phi, self.sigma_dot = rs[:, k.PHI], rs[:, k.SDOT]
        self.active, self.unsupervised, self.yielding = ms[:, k.ACTIVE], ms[:, k.UNSUP], ms[:, k.YIELDS]
        self.reset()

    @staticmethod
    def _cond(resolver) -> float:
        """The conditioning below which the normal equations leave B to the resolver's SVD (always, for a weighted
        resolver: its B is not the plain projector)."""
        if resolver is None:
            return COND
        if getattr(resolver, "Wp", None) is not None or getattr(resolver, "Wq_inv", None) is not None:
            return math.inf
        return max(COND, resolver.rcond**2)

    # ------------------------------------------------------------------ per-robot views of the state
    corrected = _flag(k.CORRECTED, "(B,) bool: B b_SM (or b_Y) was added to the command in the last sample.")
    fallback = _flag(k.FALLBACK, "(B,) bool: the qp law (eq. 25) fell back to eq. (35) in the last sample.")
    engaged = _flag(k.ENGAGED, "(B,) bool: the variant's rules ran in the last sample.")
    reaching = _flag(k.REACHING, "(B,) bool: the robot is being driven into Phi from outside (footnote 4).")

    @property
    def sampled(self) -> np.ndarray:
        """(B,) bool: the robot has had a sample since its reset."""
        return self._cs[:, k.FIRST] == 0

    def idle(self) -> np.ndarray:
        """(B,) b_SM and b_Y exactly 0: with f_AR = 1 and no block the next sample returns the command unchanged
        (with a limiter: as far as the joints can follow it)."""
        return (self._fs[:, k.PEAK] == 0.0) & (self._fs[:, k.PEAK_Y] == 0.0)

    # ------------------------------------------------------------------ reset, start
    def reset(self, mask: np.ndarray | None = None) -> None:
        """Robots ``mask`` (B,) bool (default all) back to b_SM = b_Y = 0, f_AR = 1, no history (a limiter of B robots
        is reset with them; one of one robot by its owner)."""
        m = slice(None) if mask is None else mask
        self._fs[m] = 0.0
        self._fs[m, k.F_AR] = self._fs[m, k.SCALE] = self._fs[m, k.PROGRESS] = self._fs[m, k.F_USED] = 1.0
        self._fs[m, k.SV_MIN], self._fs[m, k.LIM_S] = math.inf, 1.0
        self._cs[m] = 0
        self._cs[m, k.FIRST] = 1
        self._vs[m] = 0.0
        self._rs[m] = 0.0
        self._ms[m] = False
        self._checked[m] = False
        self._unchecked = True
        lim = self.limiter
        if lim is not None and lim.robots is not None:
            lim.reset(mask=mask)

    def check_initial(self, sigma: np.ndarray, mask: np.ndarray | None = None) -> None:
        """The robots' initial constraint values (B, N) (only those in ``mask`` are new): InitialStateError naming the
        first robot and its constraints outside (sigma > initial_tol) with ``initial="raise"``; with "reach" those
        robots are driven in (footnote 4): their guard stops a command that drives a row beyond block_violation bounds
        above where it started. Called by the first sample after a reset unless an environment called it first."""
        m = np.ones(self.B, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self._checked |= m
        self._unchecked = not self._checked.all()
        outside = (sigma > self.params.initial_tol) & m[:, None]
        if not outside.any():
            return
        robots = np.flatnonzero(outside.any(axis=1))
        if self.params.initial == "raise":
            r = int(robots[0])
            listed = ", ".join(f"{self.names[i]}: sigma = {sigma[r, i]:.4g}" for i in np.flatnonzero(outside[r]))
            who = f"robot {r}: " if self.B > 1 else ""
            raise InitialStateError(
                f"{who}initial state outside the allowed set ({listed}); start inside, or let the supervisor drive it "
                f"in (footnote 4) with initial='reach' (gym.make(..., initial='reach'), smgym run --set "
                f"initial=reach, or initial = \"reach\" in [supervisor])")
        self._cs[robots, k.REACHING] = 1
        # a row may not be driven further out than it started, beyond the guard
        self._rs[robots, k.REACH_GUARD] = self.rowp[k.GUARD] + np.maximum(sigma[robots], 0.0)

    # ------------------------------------------------------------------ the sample
    def step(self, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray, J: np.ndarray | None,
             qdot_cmd: np.ndarray, *, B: np.ndarray | None = None, resolver=None, identity: bool = False,
             out: np.ndarray | None = None) -> np.ndarray:
        """One sample for every robot: sigma (B, N), grad (B, N, n), dsdt (B, N) 1/s, the task Jacobians J (B, m, n)
        (task mode, or for ``progress`` with a limiter; else None), the commands qdot_cmd (B, n) rad/s at full task
        rate. In task mode ``B`` (B, n, n) gives the null-space maps instead of J, ``resolver`` replaces the
        supervisor's own for this call, and ``identity`` supervises this call with B = I (joint mode). Returns q_dot
        (B, n) rad/s (``out``, or a fresh array); ``time_scale`` (B,) and the other attributes hold the rest."""
        Bn, N, n = self.B, self.N, self.n
        if sigma.shape != (Bn, N) or grad.shape != (Bn, N, n) or dsdt.shape != (Bn, N) or qdot_cmd.shape != (Bn, n):
            raise ValueError(f"sigma, grad, dsdt, qdot_cmd must have shapes {(Bn, N)}, {(Bn, N, n)}, {(Bn, N)}, "
                             f"{(Bn, n)}, got {sigma.shape}, {grad.shape}, {dsdt.shape}, {qdot_cmd.shape}")
        task = self.task and not identity
        if task != self._task_now:
            self.flags[k.TASK] = self._task_now = task
        given = 0
        if task:
            if B is not None:
                if B.shape != (Bn, n, n):
                    raise ValueError(f"B must have shape {(Bn, n, n)}, got {B.shape}")
                self._Bm[:] = B
                given = 1
            elif J is None or J.ndim != 3 or J.shape[0] != Bn or J.shape[2] != n:
                raise ValueError(f"task mode needs the task Jacobians J (B, m, n) = ({Bn}, m, {n}), got "
                                 f"{None if J is None else J.shape}")
        if resolver is None:
            resolver = self.resolver
        if resolver is not self._cond_of:
            self.gains[k.COND], self._cond_of = self._cond(resolver), resolver
        if self._unchecked:  # the first sample after a reset (an environment checks at reset, with the true state)
            self.check_initial(sigma, ~self._checked)
            self._unchecked = False
        qdot = np.empty((Bn, n)) if out is None else out
        lim = self.limiter
        if lim is None:
            last = actual = self._none_v
        elif lim.robots is None:  # a limiter of one arm, as a batch of one
            last, actual = lim.last.reshape(1, n), np.asarray(lim.actual, dtype=float).reshape(1, n)
        else:
            last, actual = lim.last, np.asarray(lim.actual, dtype=float)
        Jb = self._none_J if J is None else J
        args = (sigma, grad, dsdt, Jb, qdot_cmd, qdot, self._Bm, self._work, self._fs, self._cs, self._vs, self._rs,
                self._ms, self._gb, self._grad_prev, self.rowp, self.gains, self.flags, self.limp, last, actual)
        status = (k.step_parallel if Bn >= PARALLEL else k.step)(*args, given)
        if status & k.NEEDS_SVD:  # J too ill-conditioned for the normal equations: B from the resolver's SVD (5-8)
            if resolver is None:
                raise ValueError("task mode without a resolver needs B for an ill-conditioned J")
            for r in np.flatnonzero(self._cs[:, k.PROJ] == 2):
                self._Bm[r] = resolver(J[r]).B
            status = k.redo(*args)
        if status & k.QP_PENDING:
            self._solve_qps(grad)
            k.finish(sigma, grad, dsdt, Jb, qdot_cmd, qdot, self._fs, self._cs, self._vs, self._rs, self._ms, self._gb,
                     self._grad_prev, self.rowp, self.gains, self.flags, self.limp, last)
        if lim is not None:
            lim.scale = float(self.limiter_scale[0]) if lim.robots is None else self.limiter_scale
        if status & k.NON_FINITE:
            self._finite_error(int(np.flatnonzero(self.stop < 0)[0]), sigma, grad, dsdt, qdot_cmd)
        return qdot

    def info(self, r: int = 0) -> StepInfo:
        """Robot r's last sample as a ``StepInfo`` (copies)."""
        return StepInfo(self._fs[r].tolist(), self._cs[r].tolist(), self._rs[r], self._ms[r], self._vs[r, k.U].copy())

    def _solve_qps(self, grad: np.ndarray) -> None:
        """eq. (25) for the robots whose kernel part left it pending: one QP per robot and row set, the rows in B
        (L = alpha K nabla sigma^T B) and the yielding rows (L_Y = alpha K nabla sigma^T); an infeasible one is
        marked for eq. (35)."""
        cs, ms, vs, aK = self._cs, self._ms, self._vs, self.rowp[k.AK]
        for r in np.flatnonzero(cs[:, k.PENDING]):
            for bit, which, src, slot in ((k.MAIN_QP, k.SUP, self._gb, k.D), (k.YIELD_QP, k.YIELDS, grad, k.D_Y)):
                if cs[r, k.PENDING] & bit:
                    idx = np.flatnonzero(ms[r, which])
                    d = self._qp(aK[idx, None] * src[r, idx])
                    if d is None:
                        cs[r, k.QP_FAILED] |= bit
                    else:
                        vs[r, slot] = d

    def _finite_error(self, r: int, sigma, grad, dsdt, qdot_cmd):
        self.stop[r] = 0
        who = f"robot {r}: " if self.B > 1 else ""
        for name, a in (("sigma", sigma[r]), ("grad", grad[r]), ("dsdt", dsdt[r]), ("qdot_cmd", qdot_cmd[r])):
            bad = ~np.isfinite(a)
            if bad.any():
                raise ValueError(f"{who}{name} has non-finite entries at {np.argwhere(bad).tolist()}: {a[bad]}")
        raise ValueError(f"{who}the supervisor's phi or q_dot overflowed to a non-finite value")
