"""The sliding-mode supervisor of Fig. 4 (Sections 3-4): one call per sample.

q_dot = f_AR q_dot_cmd + B b_SM,                 eq. (6)/(38) with b_c inside q_dot_cmd, scaled as Sec. 4.3
phi   = sigma + K (nabla sigma^T q_dot + d sigma/dt)   eq. (39), Sec. 4.6
u     = 0 if no supervised phi_i > 0, else u_plus d/||d|| from the law        eqs. (18), (36) / (35) / (25)
b_SM <- b_SM + Ts alpha (u - b_SM)                eq. (40), Euler

Beyond the paper, optional (``SupervisorParams.block_violation``, the environments' filter arms it): a transversal
constraint whose sigma exceeds block_violation times its chattering bound (51) counts as active whatever its phi,
and while the commanded motion still drives it out the task is stopped (q_dot = B b_SM, reported as
blocked = "violation", which takes precedence over "repeated").

Beyond the paper, optional (``SupervisorParams.non_transversal = "yield"``): a row failing eq. (44) is supervised
with B = I through a second filter state b_Y instead of stopping the arm (``smgym.supervisor.yielding``):
q_dot = f_AR q_dot_cmd + B b_SM + b_Y.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._checks import per_item
from ..control.actuation import RateLimiter
from .autoregulation import AutoRegulation
from .blocking import Blocking
from .laws import MinNormQP, make_law
from .lowpass import LowPass
from .params import SupervisorParams
from .variants import get
from .yielding import Yielding


class InitialStateError(ValueError):
    """The initial state is outside the allowed set and the supervisor was told to refuse it."""


class StepInfo:
    """What one supervisor sample did.

    Attributes:
        phi: phi_i (N,) of eq. (39) with the commanded q_dot.
        sigma_dot: d sigma_i / dt (N,) with the commanded q_dot.
        active: supervised constraints with phi_i > 0 (N,) bool.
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
        corrected: B b_SM was added to the command in this sample (b_SM was not exactly 0).
        fallback: the qp law (eq. 25) was infeasible in this sample and fell back to eq. (35).
        yielding: indices of the constraints supervised with B = I in this sample (``non_transversal="yield"``).
    """

    __slots__ = (
        "phi", "sigma_dot", "active", "unsupervised", "u", "f_ar", "time_scale", "blocked", "reaching",
        "sv_min", "u_lower", "corrected", "fallback", "yielding",
    )

    def __init__(self, phi, sigma_dot, active, unsupervised, u, f_ar, time_scale, blocked, reaching, sv_min,
                 u_lower, corrected=False, fallback=False, yielding=None):
        self.phi = phi
        self.sigma_dot = sigma_dot
        self.active = active
        self.unsupervised = unsupervised
        self.u = u
        self.f_ar = f_ar
        self.time_scale = time_scale
        self.blocked = blocked
        self.reaching = reaching
        self.sv_min = sv_min
        self.u_lower = u_lower
        self.corrected = corrected
        self.fallback = fallback
        self.yielding = _NONE if yielding is None else yielding


_NONE = np.zeros(0, dtype=int)
_max = np.maximum.reduce  # ndarray.max without its Python wrapper (hot path)


def _eig_min(G: np.ndarray) -> float:
    """Smallest eigenvalue of a small symmetric matrix (closed form up to 2 x 2)."""
    h = G.shape[0]
    if h == 1:
        return float(G[0, 0])
    if h == 2:
        a, b, c = float(G[0, 0]), float(G[0, 1]), float(G[1, 1])
        half = 0.5 * (a + c)
        return half - math.sqrt(max(half * half - (a * c - b * b), 0.0))
    return float(np.linalg.eigvalsh(G)[0])


class SlidingModeSupervisor:
    """The supervisor block for N constraints on an n-joint arm.

    Args:
        K: approach parameter per constraint (s), scalar or (N,), eq. (39).
        n: number of joints.
        params: the other settings.
        names: the constraints' names (N,), for messages (default "#0", "#1", ...).
        limiter: the joints' velocity interface (``smgym.control.actuation.RateLimiter``), or None for
            Assumption 1 (the paper). With it, phi (39) is evaluated with the velocity the joints will really reach
            this period and the returned velocity is one they can reach (the limiter is advanced by each sample).
        brake_share: with a limiter, the share of the joints' acceleration limits a stop is counted on to use: phi_i
            = sigma_i + max(K_i sigma_dot_i, D_i) with D_i the row's stopping distance (``RateLimiter.braking_phi``),
            and the guard and the non-transversal block (Sec. 4.4) judge sigma_i + max(D_i, 0), where a stop would
            end; None keeps K and sigma.

    Attributes:
        law_fallbacks: samples since the reset in which the qp law fell back to eq. (35) (rows in B; the yielding
            rows' in ``yield_fallbacks``).
    """

    def __init__(self, K, n: int, params: SupervisorParams, names: Sequence[str] | None = None, *,
                 limiter: RateLimiter | None = None, brake_share: float | None = None):
        K = np.asarray(K, dtype=float)
        self.N = K.size if K.ndim else 1
        self.K = per_item("K", K, self.N)
        for i, k in enumerate(self.K):
            if not (math.isfinite(k) and k > 0.0):
                raise ValueError(f"K of constraint {i} must be a positive finite number, got {k!r}")
        self.n = int(n)
        self.names = tuple(f"#{i}" for i in range(self.N)) if names is None else tuple(names)
        if len(self.names) != self.N:
            raise ValueError(f"names must have {self.N} entries (one per constraint), got {len(self.names)}")
        self.params = params
        self.Ts = params.Ts
        self.u_plus = params.u_plus
        self.alpha = params.alpha
        self._alpha_K = params.alpha * self.K
        self._law = make_law(params.law)
        self._qp = self._law if isinstance(self._law, MinNormQP) else None  # the only law that can fall back
        self._gram_bound = params.law == "transpose"  # its bound (37) divides by eig_min(L L^T)
        self._K_Ts = self.K / params.Ts
        self._variant = get(params.variant)  # None: the paper's supervisor
        self._report = params.report_bound or self._variant is not None  # a variant may use the bound (37)
        self._equal_K = bool(np.all(self.K == self.K[0])) if self.N else True
        self._tol2 = params.transversality_tol**2
        self._b = LowPass(params.alpha, params.Ts, size=self.n)
        self._b_floor = 1e-12 * params.u_plus  # rad/s: a b_SM this small is set to 0 (B is then not needed)
        self._ar = (AutoRegulation(params.alpha_ar, params.Ts, self.N) if self._variant is None
                    else self._variant.make(params, self.N))
        bound = params.chattering_bound(self.K)  # eq. (51)
        self.chattering_bound = bound
        tol = bound if params.block_sigma is None else np.full(self.N, params.block_sigma)
        self._blocking = Blocking(params.block_steps, tol)
        self._guard = None if params.block_violation is None else params.block_violation * bound
        self._over = np.zeros(self.N, dtype=bool)
        self._yield = Yielding(params, self._alpha_K, self.n) if params.non_transversal == "yield" else None
        self._grad_prev = np.zeros((self.N, self.n))
        self._dsdt_prev = np.zeros(self.N)
        self.limiter = limiter
        if brake_share is not None and not (limiter is not None and 0.0 < brake_share <= 1.0):
            raise ValueError(f"brake_share must be in (0, 1] and needs a limiter, got {brake_share!r}")
        self.brake_share = brake_share
        self.reset()

    def reset(self) -> None:
        """Back to the initial state: b_SM = 0, f_AR = 1."""
        self._b.reset()
        self._ar.reset()
        self._blocking.reset()
        if self.limiter is not None:
            self.limiter.reset()
        if self._yield is not None:
            self._yield.reset()
        self._first = True
        self._checked = False
        self._reaching = False
        self._reach_guard = None
        self.law_fallbacks = 0
        self.time_scale = 1.0
        self.info: StepInfo | None = None

    @property
    def b_sm(self) -> np.ndarray:
        """The filter state b_SM (n,), rad/s."""
        return self._b.x

    @property
    def b_y(self) -> np.ndarray | None:
        """The yield state b_Y (n,), rad/s, with ``non_transversal="yield"``; None otherwise."""
        return None if self._yield is None else self._yield.b

    @property
    def yield_fallbacks(self) -> int:
        """Samples since the reset in which the qp law fell back to eq. (35) for the yielding rows."""
        return 0 if self._yield is None else self._yield.fallbacks

    @property
    def f_ar(self) -> float:
        return self._ar.f

    @property
    def autoregulation(self) -> AutoRegulation:
        """The auto-regulation of Sec. 4.3: the paper's, or the variant's (``params.variant``)."""
        return self._ar

    @property
    def idle(self) -> bool:
        """b_SM (and b_Y) is exactly 0: with f_AR = 1 and no block, the next sample returns the command unchanged
        (with a limiter: as far as the joints can follow it)."""
        return self._b.peak == 0.0 and (self._yield is None or self._yield.idle)

    # ------------------------------------------------------------------ the sample
    def step(self, sigma: np.ndarray, grad: np.ndarray, dsdt: np.ndarray, B: np.ndarray,
             qdot_cmd: np.ndarray) -> np.ndarray:
        """One sample. Returns the joint velocity to apply (n,) rad/s; see ``info`` and ``time_scale``.

        Args:
            sigma: constraint values (N,).
            grad: constraint gradients (N, n).
            dsdt: explicit time derivatives of the constraints (N,) 1/s.
            B: null-space map (n, n) of the task (the identity for joint-space supervision), or an object with
                ``matrix()`` (B) and ``apply(v)`` (B v), such as ``smgym.resolution.NullSpace``: it is asked only
                for what the sample needs (B b_SM while b_SM != 0, B when a constraint is active).
            qdot_cmd: commanded joint velocity J^+ p_dot_d + B b_c at full task rate (n,) rad/s.
        """
        N, n = self.N, self.n
        lazy = not isinstance(B, np.ndarray)
        if sigma.shape != (N,) or grad.shape != (N, n) or dsdt.shape != (N,) or qdot_cmd.shape != (n,) \
                or (not lazy and B.shape != (n, n)):
            self._shape_error(sigma, grad, dsdt, B, qdot_cmd)
        f = self._ar.f
        b = self._b.x
        qdot = f * qdot_cmd
        if self._b.peak == 0.0:  # b_SM is exactly 0: B b_SM = 0 without B
            Bb = None
        else:
            Bb = B.apply(b) if lazy else B @ b
            qdot += Bb  # eq. (6) with b = b_c + b_SM (38), task scaled by f_AR (Sec. 4.3)
        Yb = None if self._yield is None else self._yield.add_to(qdot)  # + b_Y (non_transversal="yield")
        lim = self.limiter
        if lim is not None:  # the velocity the joints will really reach this period (its direction kept)
            lim.toward(qdot)
        if self.brake_share is None:
            sdot = grad @ qdot
            sdot += dsdt
            phi = self.K * sdot
            phi += sigma  # eq. (39)
            ahead = sigma
            phi_max = float(_max(phi))
        else:  # eq. (39) with room to brake at the joints' acceleration limits, from the velocity sent or measured (it
            # may lag); the guards look at where a stop would end (ahead)
            sdot, phi, ahead, phi_max = lim.braking_phi(sigma, grad, dsdt, self.K, qdot, self.brake_share)
        if not math.isfinite(phi_max):  # NaN or inf anywhere in the inputs reaches phi
            self._finite_error(sigma, grad, dsdt, B, qdot_cmd)
        if self._first and not self._checked:  # (an environment checks at reset, with the true state)
            self.check_initial(sigma)

        active = np.zeros(N, dtype=bool)
        idx = unsupervised = yielding = _NONE
        u = None
        sv_min, u_lower = math.inf, 0.0
        stop = None
        fallback = False
        # the guard (beyond the paper, SupervisorParams.block_violation): constraints beyond it count as active
        # (while reaching, footnote 4: beyond the guard above where each row started, ``_reach_guard``)
        guard = self._reach_guard if self._reaching else self._guard
        over = guard is not None and np.greater(ahead, guard, out=self._over).any()
        if phi_max > 0.0 or over:
            if not isinstance(B, np.ndarray):
                B = self._resolve(B)
            cand = phi > 0.0
            if over:
                cand |= self._over
            idx = cand.nonzero()[0]
            GB = grad[idx] @ B  # nabla sigma^T B of the candidates
            G = GB @ GB.T
            rn2 = G.diagonal()
            if rn2.min() < self._tol2:  # eq. (44), one constraint at a time
                ok = rn2 >= self._tol2
                unsupervised = idx[~ok]
                if self._yield is not None:  # supervised with B = I instead where that moves them
                    yielding, unsupervised = self._yield.split(unsupervised, grad)
                if self._blocking.non_transversal(unsupervised, ahead, sdot):  # sigma, or where a stop would end
                    stop = "non-transversal"
                idx, GB, G = idx[ok], GB[ok], G[ok][:, ok]
            if self._yield is not None and idx.size > 1:  # eq. (44) for the rows together (Sec. 4.2)
                idx, GB, G, yielding = self._yield.together(idx, GB, G, yielding)
            if over and (self._over[idx] & (sdot[idx] > 0.0)).any():  # a transversal constraint beyond the guard,
                stop = stop or "violation"  # still driven out: the sliding mode is lost; stop the task
            if idx.size == 1:  # one active constraint: eqs. (36), (35), (25) all give d = -L (eq. 22)
                active[idx] = True
                i = int(idx[0])
                sv_min = math.sqrt(float(G[0, 0]))
                u = (-self.u_plus / sv_min) * GB[0]
                u_lower = self._bound_one(i, GB[0], sv_min, qdot, sdot) if self._report else math.nan
            elif idx.size:
                active[idx] = True
                aK = self._alpha_K[idx]
                L = aK[:, None] * GB  # L_g phi, eq. (42)
                d = self._law(L)
                if self._qp is not None and self._qp.fell_back:
                    fallback = True
                    self.law_fallbacks += 1
                norm = math.sqrt(float(d @ d))
                if norm > 0.0:
                    u = (self.u_plus / norm) * d
                if self._report:
                    sv2 = max(_eig_min(G), 0.0)
                    sv_min = math.sqrt(sv2)  # Sec. 4.2, the active set together
                    u_lower = self._lower_bound(idx, aK, G, sv2, grad, qdot, Bb, sdot, norm)
                else:  # diagnostics only: an eigenvalue problem per sample is not worth it unasked
                    sv_min = u_lower = math.nan
            if yielding.size:  # active too, for Secs. 4.3-4.4 and the guard
                idx, stop = self._yield.supervise(yielding, idx, grad, sdot, active, self._over if over else None,
                                                  stop)
        if self._variant is not None:  # variants.py: whether it acts in this sample, and its ||u_SM||
            u = self._ar.shape(u, u_lower, active, idx, grad, qdot_cmd)
        repeated = self._ar.update(active, idx, phi)  # Sec. 4.3
        if self._reaching and (not idx.size or sigma.max() <= self.params.initial_tol):
            self._reaching = False  # inside Phi (or nothing left to drive in): the guards arm again
        if self._blocking.repeated(repeated, armed=not self._reaching) and stop is None:
            stop = "repeated"
        if stop == "non-transversal":  # Sec. 4.4: nothing in the null space helps; stop the arm
            qdot = np.zeros(n)
            u = None
        elif stop is not None:  # Sec. 4.4: stop the task, keep the correction (q_dot_d's task part = 0)
            qdot = np.zeros(n) if Bb is None else Bb
            if Yb is not None:
                qdot = qdot + Yb
        if lim is not None:  # as fast as the joints can follow: a stop brakes each joint at its limit (the running
            if stop is not None:  # command was moved within reach above, its direction kept)
                qdot = lim.reachable(qdot, out=qdot)
            lim.commit(qdot)
        if u is None:
            u = np.zeros(n)
            self._b.decay(self._b_floor)  # eq. (40) with u = 0; below the floor b_SM becomes exactly 0
        else:
            self._b.update(u)  # eq. (40)
        if self._yield is not None:
            self._yield.advance(stop == "non-transversal")  # eq. (40) for b_Y
        if self._report:  # kept for the backward differences of the bound
            self._grad_prev[:] = grad
            self._dsdt_prev[:] = dsdt
        self._first = False
        self.time_scale = 0.0 if stop is not None else f
        self.info = StepInfo(phi, sdot, active, unsupervised, u, f, self.time_scale, stop, self._reaching,
                             sv_min, u_lower, Bb is not None or Yb is not None, fallback, yielding)
        return qdot

    # ------------------------------------------------------------------ pieces
    def _resolve(self, lazy_B) -> np.ndarray:
        B = lazy_B.matrix()
        if B.shape != (self.n, self.n):
            raise ValueError(f"B must have shape {(self.n, self.n)}, got {B.shape}")
        return B

    def _lower_bound(self, idx, aK, G, sv2, grad, qdot, Bb, sdot, norm) -> float:
        """u^phi of (37) / (34) for the normalised amplitude ||u_SM|| = u_plus.

        L_f phi is eq. (43) with the moving-constraint terms of Sec. 4.6:
        (1 - alpha K) nabla sigma^T q_dot + alpha K nabla sigma^T (J^+ p_dot_d + B b_c) + d sigma/dt
        = sigma_dot - alpha K nabla sigma^T B b_SM, plus K (q_dot^T H q_dot + 2 d nabla sigma^T/dt q_dot
        + d^2 sigma/dt^2), which is taken from backward differences of nabla sigma and d sigma/dt over one
        sample (no Hessian is formed). Computed on all rows (cheaper than gathering), summed over ``idx``.
        """
        lf = sdot.copy() if Bb is None else sdot - self._alpha_K * (grad @ Bb)
        if not self._first:
            lf += self._K_Ts * (sdot - self._grad_prev @ qdot - self._dsdt_prev)
        excess = float(np.maximum(lf[idx], 0.0).sum())
        # eq. (37): eig_min(L L^T) with L = diag(alpha K) nabla sigma^T B; eq. (34): 1
        if not self._gram_bound:
            mu = 1.0
        elif self._equal_K:
            mu = float(aK[0]) ** 2 * sv2
        else:
            mu = _eig_min(aK[:, None] * G * aK)
        if mu <= 0.0:
            return math.inf
        return norm * excess / mu

    def _bound_one(self, i: int, g: np.ndarray, g_norm: float, qdot: np.ndarray, sdot: np.ndarray) -> float:
        """The same bound for a single active constraint i, g = nabla sigma_i^T B: eq. (23) normalised,
        max(L_f phi_i, 0) / ||L_g phi_i||, with L_f phi_i as in ``_lower_bound``."""
        sd = float(sdot[i])
        aK = float(self._alpha_K[i])
        lf = sd - aK * float(g @ self._b.x)
        if not self._first:
            lf += float(self._K_Ts[i]) * (sd - float(self._grad_prev[i] @ qdot) - float(self._dsdt_prev[i]))
        return max(lf, 0.0) / (aK * g_norm)

    def check_initial(self, sigma: np.ndarray) -> None:
        """The initial state's constraint values (N,): raise InitialStateError naming the constraints outside
        (sigma > initial_tol) when ``params.initial`` is "raise"; with "reach", drive the state in (footnote 4).
        Called by the first sample after a reset; an environment calls it at reset, before any step."""
        self._checked = True
        outside = np.flatnonzero(sigma > self.params.initial_tol)
        if outside.size == 0:
            return
        if self.params.initial == "raise":
            listed = ", ".join(f"{self.names[i]}: sigma = {sigma[i]:.4g}" for i in outside)
            raise InitialStateError(
                f"initial state outside the allowed set ({listed}); start inside, or let the supervisor drive it "
                f"in (footnote 4) with initial='reach' (gym.make(..., initial='reach'), smgym run --set "
                f"initial=reach, or initial = \"reach\" in [supervisor])"
            )
        self._reaching = True
        if self._guard is not None:  # a row may not be driven further out than it started, beyond the guard
            self._reach_guard = self._guard + np.maximum(sigma, 0.0)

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

    @staticmethod
    def _finite_error(sigma, grad, dsdt, B, qdot_cmd):
        for name, a in (("sigma", sigma), ("grad", grad), ("dsdt", dsdt), ("B", B), ("qdot_cmd", qdot_cmd)):
            bad = ~np.isfinite(a)
            if bad.any():
                raise ValueError(f"{name} has non-finite entries at {np.argwhere(bad).tolist()}: {a[bad]}")
        raise ValueError("the supervisor's phi or q_dot overflowed to a non-finite value")
