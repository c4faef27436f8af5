"""The sliding-mode supervisor's sample (Fig. 4, Sections 3-4) for B robots at once, compiled by numba.

This is the one place the sample is written; ``BatchSupervisor`` calls it for B robots and ``SlidingModeSupervisor``
is its batch of one. Per robot b, each sample is two parts:

``_prepare`` (nothing of the robot's state changes):
    q_dot = f_AR q_dot_cmd + B b_SM (+ b_Y)           eqs. (6), (38), the task scaled by f_AR (Sec. 4.3)
    with rate-limited joints: moved towards itself as far as the limits allow (``toward``)
    phi   = sigma + K (nabla sigma^T q_dot + d sigma/dt)   eq. (39), Sec. 4.6
    (braking-aware with rate-limited joints: sigma + max(K sigma_dot, D), D the row's stopping distance)
    the candidates (phi_i > 0, or beyond the guard), eq. (44) row by row (and for the set, yielding), the
    non-transversal block (Sec. 4.4), the direction d of u_SM for several active rows by the law: eq. (36) or (35);
    eq. (25) is a QP solved between the two parts (the caller, ``PENDING``).
``_finish``:
    u_SM = u_plus d / ||d||, the bound (37) / (34), the variant's amplitude, f_AR (Sec. 4.3, Fig. 5), blocking
    (Sec. 4.4), the stop, b_SM <- b_SM + Ts alpha (u - b_SM) (eq. 40, Euler), b_Y likewise.

Everything a robot keeps between samples, and what a sample reports, lives in a few arrays with a leading robot axis,
indexed by the constants below (``fs`` floats, ``cs`` integers, ``vs`` joint vectors, ``rs`` rows, ``ms`` row masks);
the settings in ``rowp`` (per row), ``gains``, ``flags`` and ``limp`` (the joints' limits, ``smgym.control.kernels``).
``BatchSupervisor`` documents them as attributes. Stop codes: 0 none, 1 "repeated", 2 "non-transversal",
3 "violation", -1 a non-finite phi (the caller raises).
"""

from __future__ import annotations

import math

import numpy as np

from ..control.kernels import COEF, STEP, VMAX, fmax, reach, task_progress, toward
from ..jit import njit, prange
from ..resolution.kernels import projector

STOPS = (None, "repeated", "non-transversal", "violation")

# fs (B, NF): per-robot floats
F_AR, PEAK, PEAK_Y, SCALE, PROGRESS, SV_MIN, U_LOWER, LIM_S, F_USED = range(9)
NF = 9
# cs (B, NC): per-robot integers
COUNT, REACHING, FIRST, STOP, CORRECTED, FALLBACK, PROJ, PENDING, H, HY, OVER, ENGAGED, WAS_ACTIVE, QP_FAILED, \
    LAW_FALLBACKS, YIELD_FALLBACKS, HAVE_BB, HAVE_YB, READY, STOPS_SINCE, INTERVENTIONS = range(21)
NC = 21
# vs (B, NV, n): joint vectors (rad/s)
B_SM, B_Y, BB, U, U_Y, D, D_Y, RUN_Q, RUN_A = range(9)
NV = 9
# rs (B, NR, N): rows
PHI, SDOT, AHEAD, REACH_GUARD, DSDT_PREV, PHI_PREV = range(6)
NR = 6
# ms (B, NM, N): row masks (0 / 1)
ACTIVE, PREVIOUS, SUP, UNSUP, YIELDS, OVERM = range(6)
NM = 6
# rowp (NRP, N): per-row settings
K_, AK, K_TS, BLOCK_TOL, GUARD = range(5)
NRP = 5
# gains (NG,)
U_PLUS, GAIN, AR_GAIN, FLOOR, TOL2, COND, BLOCK_STEPS, INITIAL_TOL, SET_TOL2, AR_LIMIT, RCOND, MARGIN = range(12)
NG = 12
# flags (NFL,)
TASK, LAW, YIELD, VARIANT, REPORT, BRAKE, HAS_GUARD, EQUAL_K, LIMITED, AR_ON = range(10)
NFL = 10
# flags[LAW]
TRANSPOSE, PINV, QP = 0, 1, 2
# cs[PENDING] bits: the QP of eq. (25) for the rows in B, for the yielding rows
MAIN_QP, YIELD_QP = 1, 2



@njit(cache=True)
def _projector_of(b, J, Bm, cs, gains, pw) -> bool:
    """Robot b's null-space projector B (eq. 6) in Bm[b], made once per sample when first needed: True when it is
    there; False when J is too ill-conditioned for the normal equations (PROJ = 2: the caller gives the SVD's).
    cs[b, PROJ]: 0 make B when needed, 1 given in Bm, 4 made in this sample."""
    p = cs[b, PROJ]
    if p == 1 or p == 4:  # given by the caller, or made earlier in this sample
        return True
    if projector(J, b, gains[COND], Bm, pw):
        cs[b, PROJ] = 4
        return True
    cs[b, PROJ] = 2
    return False


@njit(cache=True)
def _orthogonalise(A, h, Q) -> None:
    """One-sided Jacobi (Hestenes) on the rows of A[:h] (h, n), in place: plane rotations make the rows mutually
    orthogonal, Q[:h, :h] accumulating them (Q A_before = A_after). Then A_before = Q^T diag(s) V^T with s_k the row
    norms of A_after and v_k its unit rows: the SVD of eq. (5) for the small matrices of a sample, without LAPACK."""
    n = A.shape[1]
    for r in range(h):
        for c in range(h):
            Q[r, c] = 1.0 if r == c else 0.0
    for _ in range(60):
        rotated = False
        for p in range(h - 1):
            for q in range(p + 1, h):
                alpha = beta = gamma = 0.0
                for j in range(n):
                    alpha += A[p, j] * A[p, j]
                    beta += A[q, j] * A[q, j]
                    gamma += A[p, j] * A[q, j]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                sn = c * t
                for j in range(n):
                    x, y = A[p, j], A[q, j]
                    A[p, j], A[q, j] = c * x - sn * y, sn * x + c * y
                for j in range(h):
                    x, y = Q[p, j], Q[q, j]
                    Q[p, j], Q[q, j] = c * x - sn * y, sn * x + c * y
        if not rotated:
            return


@njit(cache=True)
def _sv_min(A, h) -> float:
    """The smallest singular value of A[:h] (h, n) (0 when h > n); A is overwritten."""
    if h > A.shape[1]:
        return 0.0
    Q = np.empty((h, h))
    _orthogonalise(A, h, Q)
    low = math.inf
    for k in range(h):
        s = 0.0
        for j in range(A.shape[1]):
            s += A[k, j] * A[k, j]
        low = min(low, math.sqrt(s))
    return low


@njit(cache=True)
def _pinv_direction(L, h, rcond, out) -> None:
    """eq. (35): d = -L^+ 1_h (least squares of L d = -1_h) of L[:h] (h, n), into ``out`` (n,); singular values below
    rcond times the largest count as zero (footnote 1). L is overwritten."""
    n = L.shape[1]
    Q = np.empty((h, h))
    _orthogonalise(L, h, Q)  # L = Q^T diag(s) V^T, rows of the rotated L = s_k v_k
    s2 = np.empty(h)
    top = 0.0
    for k in range(h):
        t = 0.0
        for j in range(n):
            t += L[k, j] * L[k, j]
        s2[k] = t
        top = max(top, t)
    for j in range(n):
        out[j] = 0.0
    if top <= 0.0:
        return
    cut = rcond * rcond * top
    for k in range(h):
        if s2[k] > cut:  # L^+ 1 = sum_k v_k (Q 1)_k / s_k = sum_k (s_k v_k) (Q 1)_k / s_k^2
            w = 0.0
            for c in range(h):
                w += Q[k, c]
            w /= s2[k]
            for j in range(n):
                out[j] -= L[k, j] * w


@njit(cache=True)
def gather(b, rows, ms, which, src, rowp, out) -> int:
    """L_g phi (eq. 42) of robot b's rows in mask ``which``: alpha K_i src[b, i] (n,) for each, in row order, into
    out[:h]; returns h. ``src`` is nabla sigma^T B (the rows in B) or nabla sigma (the yielding rows, B = I)."""
    h = 0
    for i in range(rows):
        if ms[b, which, i]:
            a = rowp[AK, i]
            for j in range(src.shape[2]):
                out[h, j] = a * src[b, i, j]
            h += 1
    return h


@njit(cache=True)
def _direction(b, which, k, src, ms, vs, rowp, gains, flags, law, fallback) -> None:
    """vs[b, k] = the law's direction d for the rows in mask ``which`` (two or more): eq. (36) d = -L^T 1, or (35)
    d = -L^+ 1 (also eq. (25)'s fallback, ``fallback``). L = alpha K src (eq. 42)."""
    N, n = src.shape[1], src.shape[2]
    for j in range(n):
        vs[b, k, j] = 0.0
    if law == TRANSPOSE and not fallback:  # eq. (36)
        for i in range(N):
            if ms[b, which, i]:
                a = rowp[AK, i]
                for j in range(n):
                    vs[b, k, j] -= a * src[b, i, j]
        return
    L = np.empty((N, n))
    h = gather(b, N, ms, which, src, rowp, L)
    out = np.empty(n)
    _pinv_direction(L, h, gains[RCOND], out)  # eq. (35)
    for j in range(n):
        vs[b, k, j] = out[j]


@njit(cache=True)
def _decay(vs, k, fs, pk, b, gain, floor) -> None:
    """eq. (40) with u = 0 for the filter state vs[b, k] whose peak (an upper bound on its max |x|, 0 when it is exactly
    0, inf when unknown) is fs[b, pk]; once the peak is below ``floor`` the state is set to exactly 0."""
    p = fs[b, pk]
    if p == 0.0:
        return
    top = 0.0
    for j in range(vs.shape[2]):
        vs[b, k, j] *= 1.0 - gain
        top = max(top, abs(vs[b, k, j]))
    p = top if p == math.inf else p * (1.0 - gain)
    if 0.0 < p < floor:
        for j in range(vs.shape[2]):
            vs[b, k, j] = 0.0
        p = 0.0
    fs[b, pk] = p


@njit(cache=True)
def _update(vs, k, u, fs, pk, b, gain) -> None:
    """eq. (40), Euler: x <- x + Ts alpha (u - x) for the filter state vs[b, k] with input vs[b, u]."""
    for j in range(vs.shape[2]):
        vs[b, k, j] += gain * (vs[b, u, j] - vs[b, k, j])
    fs[b, pk] = math.inf


@njit(cache=True)
def _prepare(b, sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, rowp, gains, flags, limp, last,
             actual) -> None:
    """The first part of robot b's sample (module docstring); it changes none of the robot's kept state."""
    N, n = grad.shape[1], grad.shape[2]
    cs[b, STOP], cs[b, H], cs[b, HY], cs[b, PENDING], cs[b, QP_FAILED], cs[b, READY] = 0, 0, 0, 0, 0, 0
    task = flags[TASK] != 0
    f = fs[b, F_AR]
    fs[b, F_USED] = f
    for j in range(n):
        qdot[b, j] = f * qdot_cmd[b, j]
        vs[b, BB, j] = 0.0
    have_Bb = fs[b, PEAK] != 0.0  # b_SM is exactly 0 otherwise: B b_SM = 0 without B
    if have_Bb:  # eq. (6) with b = b_c + b_SM (38)
        if task:
            if not _projector_of(b, J, Bm, cs, gains, pw):
                return  # the caller runs the robot again with the resolver's B
            for r in range(n):
                s = 0.0
                for c in range(n):
                    s += Bm[b, r, c] * vs[b, B_SM, c]
                vs[b, BB, r] = s
        else:
            for j in range(n):
                vs[b, BB, j] = vs[b, B_SM, j]
        for j in range(n):
            qdot[b, j] += vs[b, BB, j]
    have_Yb = flags[YIELD] != 0 and fs[b, PEAK_Y] != 0.0
    if have_Yb:  # + b_Y (non_transversal = "yield")
        for j in range(n):
            qdot[b, j] += vs[b, B_Y, j]
    cs[b, HAVE_BB], cs[b, HAVE_YB], cs[b, CORRECTED] = have_Bb, have_Yb, have_Bb or have_Yb
    s = 1.0
    if flags[LIMITED]:  # the velocity the joints will really reach this period (its direction kept)
        s = toward(qdot, last, b, limp)
    fs[b, LIM_S] = s
    brake = flags[BRAKE] != 0
    if brake:  # each joint's run-on while braking to rest, from the velocity sent and from the one measured:
        for j in range(n):  # coef_j v_j |v_j| rad (``smgym.control.kernels.run_on``)
            vs[b, RUN_Q, j] = limp[COEF, j] * qdot[b, j] * abs(qdot[b, j])
            vs[b, RUN_A, j] = limp[COEF, j] * actual[b, j] * abs(actual[b, j])
    phi_max = -math.inf
    finite = True
    for i in range(N):  # eq. (39), Sec. 4.6
        r = dsdt[b, i]
        for j in range(n):
            r += grad[b, i, j] * qdot[b, j]
        rs[b, SDOT, i] = r
        if brake:  # with room to brake at the joints' limits from the velocity sent or measured (it may lag); the
            # guards judge where a stop would end
            d1 = d2 = 0.0
            for j in range(n):
                d1 += grad[b, i, j] * vs[b, RUN_Q, j]
                d2 += grad[b, i, j] * vs[b, RUN_A, j]
            dist = fmax(d1, d2)
            p = sigma[b, i] + fmax(rowp[K_, i] * r, dist)
            rs[b, AHEAD, i] = sigma[b, i] + fmax(dist, 0.0)
        else:
            p = rowp[K_, i] * r + sigma[b, i]
            rs[b, AHEAD, i] = sigma[b, i]
        rs[b, PHI, i] = p
        phi_max = fmax(p, phi_max)
        if not abs(p) < math.inf:  # NaN or inf anywhere in the inputs reaches phi
            finite = False
    for i in range(N):
        ms[b, SUP, i] = ms[b, UNSUP, i] = ms[b, YIELDS, i] = ms[b, OVERM, i] = False
    if not finite:
        cs[b, STOP] = -1
        return
    # the guard (beyond the paper, block_violation): rows beyond it count as active (while reaching, footnote 4:
    # beyond the guard above where each row started)
    over = False
    if flags[HAS_GUARD]:
        g = REACH_GUARD if cs[b, REACHING] else -1
        for i in range(N):
            limit = rs[b, REACH_GUARD, i] if g >= 0 else rowp[GUARD, i]
            if rs[b, AHEAD, i] > limit:
                ms[b, OVERM, i] = True
                over = True
    cs[b, OVER] = over
    if not (phi_max > 0.0 or over):
        cs[b, READY] = 1
        return
    if task and not _projector_of(b, J, Bm, cs, gains, pw):
        return
    tol2 = gains[TOL2]
    stop = 0
    h = hy = 0
    for i in range(N):
        if not (rs[b, PHI, i] > 0.0 or ms[b, OVERM, i]):
            continue
        rn2 = 0.0
        for c in range(n):  # nabla sigma_i^T B
            if task:
                t = 0.0
                for k in range(n):
                    t += grad[b, i, k] * Bm[b, k, c]
            else:
                t = grad[b, i, c]
            gb[b, i, c] = t
            rn2 += t * t
        if rn2 >= tol2:
            ms[b, SUP, i] = True
            h += 1
            continue
        # eq. (44) fails: with yielding, supervised with B = I where that moves the row; else unsupervised, and Sec.
        # 4.4 stops the arm when it is driven out beyond tolerance (sigma, or where a stop would end)
        if flags[YIELD]:
            g2 = 0.0
            for c in range(n):
                g2 += grad[b, i, c] * grad[b, i, c]
            if g2 >= tol2:
                ms[b, YIELDS, i] = True
                hy += 1
                continue
        ms[b, UNSUP, i] = True
        if rs[b, AHEAD, i] > rowp[BLOCK_TOL, i] and rs[b, SDOT, i] > 0.0:
            stop = 2
    if flags[YIELD] and h > 1 and gains[SET_TOL2] > 0.0 and _set_fails(b, N, ms, gb, gains[SET_TOL2]):
        for i in range(N):  # eq. (44) for the rows together fails: they all yield
            if ms[b, SUP, i]:
                ms[b, SUP, i] = False
                ms[b, YIELDS, i] = True
        hy += h
        h = 0
    if over and stop == 0:  # a supervised row beyond the guard, still driven out: the sliding mode is lost
        for i in range(N):
            if (ms[b, SUP, i] or ms[b, YIELDS, i]) and ms[b, OVERM, i] and rs[b, SDOT, i] > 0.0:
                stop = 3
                break
    cs[b, STOP], cs[b, H], cs[b, HY], cs[b, READY] = stop, h, hy, 1
    law = flags[LAW]
    if h > 1:
        if law == QP:
            cs[b, PENDING] |= MAIN_QP
        else:
            _direction(b, SUP, D, gb, ms, vs, rowp, gains, flags, law, False)
    if hy == 1:  # eq. (22): d = -L
        for i in range(N):
            if ms[b, YIELDS, i]:
                for j in range(n):
                    vs[b, D_Y, j] = -rowp[AK, i] * grad[b, i, j]
    elif hy > 1:
        if law == QP:
            cs[b, PENDING] |= YIELD_QP
        else:
            _direction(b, YIELDS, D_Y, grad, ms, vs, rowp, gains, flags, law, False)


@njit(cache=True)
def _set_fails(b, N, ms, gb, set_tol2) -> bool:
    """eq. (44) for the rows in B together (Sec. 4.2), scale-free: whether the smallest squared singular value of
    their nabla sigma^T B with each row scaled to unit norm is below yield_tol^2."""
    n = gb.shape[2]
    A = np.empty((N, n))
    h = 0
    for i in range(N):
        if ms[b, SUP, i]:
            norm = 0.0
            for j in range(n):
                norm += gb[b, i, j] * gb[b, i, j]
            norm = math.sqrt(norm)
            for j in range(n):
                A[h, j] = gb[b, i, j] / norm
            h += 1
    if h == 2:  # the unit rows' Gram [[1, c], [c, 1]] has eigenvalues 1 +- c
        c = 0.0
        for j in range(n):
            c += A[0, j] * A[1, j]
        return 1.0 - abs(c) < set_tol2
    low = _sv_min(A, h)
    return low * low < set_tol2


@njit(cache=True)
def _lf(b, i, sigma_dot, grad, qdot, fs, cs, vs, rs, rowp, grad_prev) -> float:
    """L_f phi_i (eq. 43 with the moving-constraint terms of Sec. 4.6): sigma_dot_i - alpha K_i nabla sigma_i^T B b_SM,
    plus K_i (q_dot^T H_i q_dot + 2 d nabla sigma_i^T/dt q_dot + d^2 sigma_i/dt^2) from backward differences of
    nabla sigma_i and d sigma_i/dt over one sample (no Hessian is formed)."""
    lf = sigma_dot
    if cs[b, HAVE_BB]:
        t = 0.0
        for j in range(grad.shape[2]):
            t += grad[b, i, j] * vs[b, BB, j]
        lf -= rowp[AK, i] * t
    if not cs[b, FIRST]:
        t = 0.0
        for j in range(grad.shape[2]):
            t += grad_prev[b, i, j] * qdot[b, j]
        lf += rowp[K_TS, i] * (sigma_dot - t - rs[b, DSDT_PREV, i])
    return lf


@njit(cache=True)
def _bound(b, h, norm, grad, qdot, fs, cs, vs, rs, ms, gb, rowp, flags, grad_prev) -> float:
    """u^phi of (37) / (34) for the normalised amplitude ||u_SM|| = u_plus: ||d|| sum_i max(L_f phi_i, 0) / mu over
    the h (>= 2) rows in B, mu = eig_min(L L^T), L = diag(alpha K) nabla sigma^T B (eq. 37, the transpose law), 1
    (eq. 34). Also the active set's smallest singular value of nabla sigma^T B (Sec. 4.2), into fs[SV_MIN]."""
    N, n = grad.shape[1], grad.shape[2]
    A = np.empty((h, n))
    L = np.empty((h, n))
    k = 0
    excess = 0.0
    for i in range(N):
        if ms[b, SUP, i]:
            for j in range(n):
                A[k, j] = gb[b, i, j]
                L[k, j] = rowp[AK, i] * gb[b, i, j]
            k += 1
            excess += max(_lf(b, i, rs[b, SDOT, i], grad, qdot, fs, cs, vs, rs, rowp, grad_prev), 0.0)
    sv = _sv_min(A, h)
    fs[b, SV_MIN] = sv
    if flags[LAW] != TRANSPOSE:
        mu = 1.0
    elif flags[EQUAL_K]:
        mu = (rowp[AK, 0] * sv) ** 2
    else:
        mu = _sv_min(L, h) ** 2
    if mu <= 0.0:
        return math.inf
    return norm * excess / mu


@njit(cache=True)
def _amplitude(vs, b, d, u, u_plus) -> float:
    """u_SM = u_plus d / ||d|| (amplitude ||u_SM||_2 = u_plus, condition (v) of Sec. 6.2.3) into vs[b, u] from the
    direction vs[b, d]; returns ||d|| (0: no action)."""
    norm = 0.0
    for j in range(vs.shape[2]):
        norm += vs[b, d, j] * vs[b, d, j]
    norm = math.sqrt(norm)
    if norm > 0.0:
        w = u_plus / norm
        for j in range(vs.shape[2]):
            vs[b, u, j] = w * vs[b, d, j]
    return norm


@njit(cache=True)
def _finish(b, sigma, grad, dsdt, J, qdot_cmd, qdot, fs, cs, vs, rs, ms, gb, rowp, gains, flags, limp, last,
            grad_prev) -> None:
    """The second part of robot b's sample (module docstring): everything the robot keeps changes here."""
    if not cs[b, READY] or cs[b, STOP] < 0:  # not prepared in this pass (skipped, or waiting for the SVD's B)
        return
    cs[b, READY] = 0
    N, n = grad.shape[1], grad.shape[2]
    u_plus = gains[U_PLUS]
    f = fs[b, F_USED]
    stop, h, hy = cs[b, STOP], cs[b, H], cs[b, HY]
    report = flags[REPORT] != 0
    have_u = False
    sv_min, u_lower = math.inf, 0.0
    cs[b, FALLBACK] = 0
    if h == 1:  # one active constraint: eqs. (36), (35), (25) all give d = -L (eq. 22)
        for i in range(N):
            if ms[b, SUP, i]:
                sv = 0.0
                for j in range(n):
                    sv += gb[b, i, j] * gb[b, i, j]
                sv_min = math.sqrt(sv)
                w = -u_plus / sv_min
                for j in range(n):
                    vs[b, U, j] = w * gb[b, i, j]
                have_u = True
                if report:  # eq. (23) normalised: max(L_f phi_i, 0) / ||L_g phi_i||
                    lf = _lf(b, i, rs[b, SDOT, i], grad, qdot, fs, cs, vs, rs, rowp, grad_prev)
                    u_lower = max(lf, 0.0) / (rowp[AK, i] * sv_min)
                else:
                    u_lower = math.nan
                break
    elif h > 1:
        if cs[b, QP_FAILED] & MAIN_QP:  # eq. (25) infeasible: eq. (35) instead
            _direction(b, SUP, D, gb, ms, vs, rowp, gains, flags, PINV, True)
            cs[b, FALLBACK] = 1
            cs[b, LAW_FALLBACKS] += 1
        norm = _amplitude(vs, b, D, U, u_plus)
        have_u = norm > 0.0
        if report:
            u_lower = _bound(b, h, norm, grad, qdot, fs, cs, vs, rs, ms, gb, rowp, flags, grad_prev)
            sv_min = fs[b, SV_MIN]
        else:  # diagnostics only: an eigenvalue problem per sample is not worth it unasked
            sv_min = u_lower = math.nan
    have_uy = False
    if hy > 0:  # the yielding rows: u_Y from the law with L_Y = alpha K nabla sigma^T (B = I)
        if cs[b, QP_FAILED] & YIELD_QP:
            _direction(b, YIELDS, D_Y, grad, ms, vs, rowp, gains, flags, PINV, True)
            cs[b, YIELD_FALLBACKS] += 1
        have_uy = _amplitude(vs, b, D_Y, U_Y, u_plus) > 0.0
    supervised = h + hy > 0
    for i in range(N):
        ms[b, ACTIVE, i] = ms[b, SUP, i] | ms[b, YIELDS, i]
    fs[b, SV_MIN], fs[b, U_LOWER] = sv_min, u_lower
    # variant "in-band" (``smgym.supervisor.variants``): whether it is engaged, and then ||u_SM||
    in_band = flags[VARIANT] != 0
    engaged = False
    if in_band and (supervised or cs[b, WAS_ACTIVE]):
        drive = -math.inf  # 1/s: how fast the full-rate task pushes phi_i / K_i, over the rows active at k or k - 1
        for i in range(N):
            if ms[b, ACTIVE, i] or (cs[b, WAS_ACTIVE] and ms[b, PREVIOUS, i]):
                t = 0.0
                for j in range(n):
                    t += grad[b, i, j] * qdot_cmd[b, j]
                drive = max(drive, t)
        engaged = flags[AR_ON] != 0 and drive * (1.0 - f) > gains[AR_LIMIT]
        if engaged and have_u:  # item 3: margin x u^phi within [u_plus, margin u_plus]
            a = gains[MARGIN] * u_lower
            if not a > u_plus:  # (also a NaN bound)
                a = u_plus
            a = min(a, gains[MARGIN] * u_plus)
            for j in range(n):
                vs[b, U, j] *= a / u_plus
    cs[b, ENGAGED] = engaged
    # Sec. 4.3: u_AR = 0 when some supervised row is unfulfilled now and at the previous sample
    repeated = False
    losing = False
    for i in range(N):
        if ms[b, ACTIVE, i] and ms[b, PREVIOUS, i]:
            repeated = True
            if rs[b, PHI, i] >= rs[b, PHI_PREV, i]:  # in-band item 1: and not decreasing
                losing = True
        ms[b, PREVIOUS, i] = ms[b, ACTIVE, i]
    if in_band:
        for i in range(N):
            rs[b, PHI_PREV, i] = rs[b, PHI, i]
        cs[b, WAS_ACTIVE] = supervised
    if flags[AR_ON]:
        g = gains[AR_GAIN]
        if not engaged:  # Fig. 5's filter
            fs[b, F_AR] = f + g * ((0.0 if repeated else 1.0) - f)
        elif losing:  # in-band item 1: the paper's filter with u_AR = 0
            fs[b, F_AR] = f + g * (0.0 - f)
        else:  # in-band item 2: the step towards u_AR = 1 scaled by f_AR (not below the gain)
            fs[b, F_AR] = f + g * max(f, g) * (1.0 - f)
    if cs[b, REACHING]:  # inside Phi (or nothing left to drive in): the guards arm again
        top = -math.inf
        for i in range(N):
            top = max(top, sigma[b, i])
        if not supervised or top <= gains[INITIAL_TOL]:
            cs[b, REACHING] = 0
    # Sec. 4.4: repeated unfulfilment for block_steps samples (not while reaching)
    cs[b, COUNT] = cs[b, COUNT] + 1 if (repeated and not cs[b, REACHING]) else 0
    if cs[b, COUNT] >= gains[BLOCK_STEPS] and stop == 0:
        stop = 1
    if stop == 2:  # Sec. 4.4: nothing in the null space helps; stop the arm
        for j in range(n):
            qdot[b, j] = 0.0
        have_u = False
    elif stop > 0:  # Sec. 4.4: stop the task, keep the correction (q_dot_d's task part = 0)
        for j in range(n):
            qdot[b, j] = vs[b, BB, j] + (vs[b, B_Y, j] if cs[b, HAVE_YB] else 0.0)
    if flags[LIMITED]:  # as fast as the joints can follow: a stop brakes each joint at its limit
        if stop > 0:
            for j in range(n):
                lo, hi = reach(last[b, j], limp[STEP, j], limp[VMAX, j])
                qdot[b, j] = min(max(qdot[b, j], lo), hi)
        for j in range(n):
            last[b, j] = qdot[b, j]
    gain = gains[GAIN]
    if have_u:
        _update(vs, B_SM, U, fs, PEAK, b, gain)  # eq. (40)
    else:
        for j in range(n):
            vs[b, U, j] = 0.0
        _decay(vs, B_SM, fs, PEAK, b, gain, gains[FLOOR])  # eq. (40) with u = 0; below the floor b_SM becomes 0
    if flags[YIELD]:
        if have_uy and stop != 2:
            _update(vs, B_Y, U_Y, fs, PEAK_Y, b, gain)  # eq. (40) for b_Y
        else:
            _decay(vs, B_Y, fs, PEAK_Y, b, gain, gains[FLOOR])
    if report:  # kept for the backward differences of the bound
        for i in range(N):
            rs[b, DSDT_PREV, i] = dsdt[b, i]
            for j in range(n):
                grad_prev[b, i, j] = grad[b, i, j]
    cs[b, FIRST] = 0
    cs[b, STOP] = stop
    scale = 0.0 if stop > 0 else f
    fs[b, SCALE] = scale
    if flags[LIMITED] and J.shape[0] > 0 and (fs[b, LIM_S] < 1.0 or stop > 0 or hy > 0):
        scale = task_progress(J, b, qdot, qdot_cmd, scale)  # the joints' limits slowed the output: the reference waits
    fs[b, PROGRESS] = scale
    # the filter's counts since the reset: samples that stopped the command, and that changed the applied velocity or
    # the time scale (without B b_SM and with f_AR = 1 and no block the output is 1 * q_dot_cmd, the command itself)
    if stop > 0:
        cs[b, STOPS_SINCE] += 1
    changed = scale != 1.0
    if not changed and (cs[b, HAVE_BB] or cs[b, HAVE_YB]):
        for j in range(n):
            if qdot[b, j] != qdot_cmd[b, j]:
                changed = True
                break
    if changed:
        cs[b, INTERVENTIONS] += 1


# what ``step`` returns: bits set when some robot ...
NEEDS_SVD = 1  # ... was not stepped, its J too ill-conditioned for the normal equations (cs[:, PROJ] = 2)
QP_PENDING = 2  # ... waits for the QP of eq. (25) (cs[:, PENDING] != 0)
NON_FINITE = 4  # ... has a non-finite phi (cs[:, STOP] = -1)


@njit(cache=True)
def _status(cs, b) -> int:
    return (NEEDS_SVD if cs[b, PROJ] == 2 else 0) | (QP_PENDING if cs[b, PENDING] != 0 else 0) | \
        (NON_FINITE if cs[b, STOP] < 0 else 0)


@njit(cache=True)
def _sample(b, sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains, flags,
            limp, last, actual) -> None:
    _prepare(b, sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, rowp, gains, flags, limp, last,
             actual)
    if cs[b, PENDING] == 0:
        _finish(b, sigma, grad, dsdt, J, qdot_cmd, qdot, fs, cs, vs, rs, ms, gb, rowp, gains, flags, limp, last,
                grad_prev)


@njit(cache=True)
def step(sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains, flags, limp,
         last, actual, given) -> int:
    """One sample for every robot (``_prepare``, then ``_finish`` unless a QP is pending), one after the other.
    ``given``: 1 when Bm holds each robot's B, 0 to make it from J when a sample needs it. Returns the status bits
    (``NEEDS_SVD``: run ``redo`` once the caller has put the resolver's B in Bm for the robots with cs[:, PROJ] = 2;
    ``QP_PENDING``: solve their QPs, then run ``finish``; ``NON_FINITE``: the caller raises)."""
    status = 0
    for b in range(sigma.shape[0]):
        cs[b, PROJ] = given
        _sample(b, sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains, flags,
                limp, last, actual)
        status |= _status(cs, b)
    return status


@njit(cache=True, parallel=True)
def step_parallel(sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains, flags,
                  limp, last, actual, given) -> int:
    """``step`` with the robots shared among the cores."""
    for b in prange(sigma.shape[0]):
        cs[b, PROJ] = given
        _sample(b, sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains, flags,
                limp, last, actual)
    status = 0
    for b in range(sigma.shape[0]):
        status |= _status(cs, b)
    return status


@njit(cache=True)
def redo(sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains, flags, limp,
         last, actual) -> int:
    """The sample of the robots that ``step`` left for the SVD (cs[:, PROJ] = 2), their B now in Bm. Returns the
    status bits of every robot."""
    status = 0
    for b in range(sigma.shape[0]):
        if cs[b, PROJ] == 2:
            cs[b, PROJ] = 1
            _sample(b, sigma, grad, dsdt, J, qdot_cmd, qdot, Bm, pw, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains,
                    flags, limp, last, actual)
        status |= _status(cs, b)
    return status


@njit(cache=True)
def finish(sigma, grad, dsdt, J, qdot_cmd, qdot, fs, cs, vs, rs, ms, gb, grad_prev, rowp, gains, flags, limp,
           last) -> None:
    """``_finish`` for the robots whose QP (eq. 25) the caller has solved (cs[:, PENDING] != 0): their directions in
    vs[:, D] / vs[:, D_Y], or cs[:, QP_FAILED] bits where it was infeasible (then eq. 35)."""
    for b in range(sigma.shape[0]):
        if cs[b, PENDING] != 0:
            _finish(b, sigma, grad, dsdt, J, qdot_cmd, qdot, fs, cs, vs, rs, ms, gb, rowp, gains, flags, limp, last,
                    grad_prev)
            cs[b, PENDING] = 0
