"""The sliding-mode supervisor of Fig. 4 for B robots at once, compiled by numba (``BatchSupervisor``).

One sample per robot, as ``SlidingModeSupervisor.step`` takes it with the transpose law (eq. 36), ideal joints
(Assumption 1), the guard of ``block_violation`` and both blocking detectors (Sec. 4.4); each robot has its own
active set, its own filter state b_SM and its own f_AR. The task's null-space projector B = I - J^+ J (eq. 6) is
made per robot in the samples that need it (b_SM not yet 0, or a constraint active), from the normal equations
(``smgym.resolution.kernels``); a J too ill-conditioned for them is left to the caller, which gives the resolver's.

Stop codes: 0 none, 1 "repeated", 2 "non-transversal", 3 "violation" (``STOPS``).
"""

from __future__ import annotations

import math

from ..jit import njit, prange
from ..resolution.kernels import projector

STOPS = (None, "repeated", "non-transversal", "violation")


@njit(cache=True, inline="always")
def _projector_of(b, J, Bm, proj, cond, pw) -> bool:
    """Robot b's null-space projector B (eq. 6) in Bm[b], made once per sample when first needed: True when it is
    there; False when J is too ill-conditioned for the normal equations (proj[b] = 2: the caller gives the SVD's)."""
    if proj[b] == 1 or proj[b] == 4:  # given by the caller, or made earlier in this sample
        return True
    if projector(J, b, cond, Bm, pw):
        proj[b] = 4
        return True
    proj[b] = 2
    return False


@njit(cache=True, inline="always")
def _step_one(b, sigma, grad, dsdt, J, Bm, proj, pw, task, qdot_cmd, K, alpha_K, gains, block_tol, guard, state_b,
              peak, f_ar, previous, count, reaching, qdot, scale, active, stop, corrected, gb, vec_s, row_s) -> None:
    if proj[b] == 3:  # not in this pass
        return
    N, n = grad.shape[1], grad.shape[2]
    u_plus, gain, ar_gain, b_floor, tol2 = gains[0], gains[1], gains[2], gains[3], gains[4]
    cond, block_steps = gains[5], gains[6]
    f = f_ar[b]
    for j in range(n):
        qdot[b, j] = f * qdot_cmd[b, j]
    have_Bb = peak[b] != 0.0
    for j in range(n):
        vec_s[b, 0, j] = 0.0
        vec_s[b, 1, j] = 0.0
    if have_Bb:  # eq. (6) with b = b_c + b_SM (38), the task scaled by f_AR (Sec. 4.3)
        if task:
            if not _projector_of(b, J, Bm, proj, cond, pw):
                return  # (nothing of the robot's state changed yet: the caller runs it again with the SVD's B)
            for r in range(n):
                s = 0.0
                for c in range(n):
                    s += Bm[b, r, c] * state_b[b, c]
                vec_s[b, 0, r] = s
        else:
            for j in range(n):
                vec_s[b, 0, j] = state_b[b, j]
        for j in range(n):
            qdot[b, j] += vec_s[b, 0, j]
    phi_max = -math.inf
    finite = True
    for i in range(N):  # eq. (39)
        r = dsdt[b, i]
        for j in range(n):
            r += grad[b, i, j] * qdot[b, j]
        row_s[b, 1, i] = r
        p = K[i] * r + sigma[b, i]
        row_s[b, 0, i] = p
        if p > phi_max:
            phi_max = p
        if not abs(p) < math.inf:  # NaN or inf in any input reaches phi
            finite = False
    code = 0 if finite else -1  # non-finite: the caller raises
    over = False
    if guard.shape[0] > 0 and not reaching[b]:
        for i in range(N):
            if sigma[b, i] > guard[i]:
                over = True
    h = 0
    for i in range(N):
        active[b, i] = False
    have_u = False
    if code == 0 and (phi_max > 0.0 or over):
        if task and not _projector_of(b, J, Bm, proj, cond, pw):
            return
        last = -1
        nt_stop = False
        for i in range(N):
            cand = row_s[b, 0, i] > 0.0 or (over and sigma[b, i] > guard[i])
            if not cand:
                continue
            rn2 = 0.0
            for c in range(n):
                s = 0.0
                if task:
                    for k in range(n):
                        s += grad[b, i, k] * Bm[b, k, c]
                else:
                    s = grad[b, i, c]
                gb[b, i, c] = s
                rn2 += s * s
            if rn2 < tol2:  # eq. (44) fails: unsupervised; Sec. 4.4's non-transversal block
                if sigma[b, i] > block_tol[i] and row_s[b, 1, i] > 0.0:
                    nt_stop = True
                continue
            active[b, i] = True
            h += 1
            last = i
        if nt_stop:
            code = 2
        if over and code == 0:
            for i in range(N):
                if active[b, i] and sigma[b, i] > guard[i] and row_s[b, 1, i] > 0.0:
                    code = 3  # a transversal constraint beyond the guard, still driven out
                    break
        if h == 1:  # eqs. (36), (35), (25) all give d = -L (eq. 22)
            sv = 0.0
            for c in range(n):
                sv += gb[b, last, c] * gb[b, last, c]
            w = -u_plus / math.sqrt(sv)
            for c in range(n):
                vec_s[b, 1, c] = w * gb[b, last, c]
            have_u = True
        elif h > 1:  # eq. (36): d = -L^T 1, L = diag(alpha K) nabla sigma^T B (eq. 42)
            for i in range(N):
                if active[b, i]:
                    for c in range(n):
                        vec_s[b, 1, c] -= alpha_K[i] * gb[b, i, c]
            norm = 0.0
            for c in range(n):
                norm += vec_s[b, 1, c] * vec_s[b, 1, c]
            norm = math.sqrt(norm)
            if norm > 0.0:
                for c in range(n):
                    vec_s[b, 1, c] *= u_plus / norm
                have_u = True
    # Sec. 4.3: u_AR = 0 when some supervised constraint is unfulfilled now and at the previous sample
    repeated = False
    for i in range(N):
        if active[b, i] and previous[b, i]:
            repeated = True
        previous[b, i] = active[b, i]
    if ar_gain > 0.0:
        f_ar[b] = f + ar_gain * ((0.0 if repeated else 1.0) - f)
    if reaching[b] and h == 0:
        reaching[b] = False
    count[b] = count[b] + 1 if (repeated and not reaching[b]) else 0
    if count[b] >= block_steps and code == 0:
        code = 1
    if code == 2:  # Sec. 4.4: nothing in the null space helps; stop the arm
        for j in range(n):
            qdot[b, j] = 0.0
        have_u = False
    elif code > 0:  # Sec. 4.4: stop the task, keep the correction
        for j in range(n):
            qdot[b, j] = vec_s[b, 0, j]
    if have_u:  # eq. (40)
        for j in range(n):
            state_b[b, j] += gain * (vec_s[b, 1, j] - state_b[b, j])
        peak[b] = math.inf
    elif peak[b] != 0.0:  # eq. (40) with u = 0; below the floor b_SM becomes exactly 0
        top = 0.0
        for j in range(n):
            state_b[b, j] *= 1.0 - gain
            top = max(top, abs(state_b[b, j]))
        peak[b] = top if peak[b] == math.inf else peak[b] * (1.0 - gain)
        if 0.0 < peak[b] < b_floor:
            for j in range(n):
                state_b[b, j] = 0.0
            peak[b] = 0.0
    stop[b] = code
    corrected[b] = have_Bb
    scale[b] = 0.0 if code > 0 else f


@njit(cache=True)
def step(sigma, grad, dsdt, J, Bm, proj, pw, task, qdot_cmd, K, alpha_K, gains, block_tol, guard, state_b, peak, f_ar,
         previous, count, reaching, qdot, scale, active, stop, corrected, gb, vec_s, row_s) -> None:
    """One sample for every robot (``_step_one``), one after the other. ``proj`` (B,) int8: 0 make B when needed, 1
    B given in Bm, 3 skip the robot; on return 2 where J needs the SVD (the robot was not stepped), 4 where B was made.
    ``gains`` = [u_plus, Ts alpha, Ts alpha_AR, b_SM floor, transversality_tol^2, cond, block_steps]."""
    for b in range(sigma.shape[0]):
        _step_one(b, sigma, grad, dsdt, J, Bm, proj, pw, task, qdot_cmd, K, alpha_K, gains, block_tol, guard,
                  state_b, peak, f_ar, previous, count, reaching, qdot, scale, active, stop, corrected, gb, vec_s,
                  row_s)


@njit(cache=True, parallel=True)
def step_parallel(sigma, grad, dsdt, J, Bm, proj, pw, task, qdot_cmd, K, alpha_K, gains, block_tol, guard, state_b,
                  peak, f_ar, previous, count, reaching, qdot, scale, active, stop, corrected, gb, vec_s,
                  row_s) -> None:
    """``step`` with the robots shared among the cores."""
    for b in prange(sigma.shape[0]):
        _step_one(b, sigma, grad, dsdt, J, Bm, proj, pw, task, qdot_cmd, K, alpha_K, gains, block_tol, guard,
                  state_b, peak, f_ar, previous, count, reaching, qdot, scale, active, stop, corrected, gb, vec_s,
                  row_s)
