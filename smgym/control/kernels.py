"""Small per-joint and per-row loops, compiled by numba (``smgym.jit``): those of a filter that knows the joints'
limits.

(The distance rows' own loops are in ``smgym.constraints.distance_kernels``.)

One control period of such a filter needs a dozen small vector operations (the rate-limited velocity, each row's
rate and stopping distance, the braking-aware phi); as numpy calls each costs 0.3-1 us of overhead whatever its
size (benchmarks/filter_speed.py), as one compiled loop they cost about 1 us together. Each formula is written here
once; ``RateLimiter`` and the filters call these functions. Without numba they run as plain Python with the same
source: the same results, slower (the core needs numpy alone).

Arrays are float64; ``n`` joints, ``N`` constraint rows, ``m`` task coordinates.
"""

from __future__ import annotations

import math

from ..jit import njit

INSIDE = 1.0 - 1e-12  # a scaled change stays this far inside the box, so rounding never takes it past


@njit(cache=True)
def _fmax(a: float, b: float) -> float:
    """max(a, b), NaN if either is (as np.maximum)."""
    return a if (a >= b or a != a) else b


@njit(cache=True)
def toward(qdot, last, inv_step, vmax) -> float:
    """Move ``qdot`` (n,) rad/s in place as far towards itself as the acceleration limits allow, along the straight
    line from ``last`` (n,): last + s (qdot - last), s = min(1, min_j 1 / (|qdot_j - last_j| inv_step_j)) (just inside,
    ``INSIDE``), then clip it to +-vmax (n,). ``inv_step`` is 1 / (a_max dt) (n,) s/rad. Returns s. A NaN in ``qdot``
    stays (the caller's phi catches it)."""
    n = qdot.shape[0]
    big = 0.0
    for j in range(n):
        c = abs(qdot[j] - last[j]) * inv_step[j]
        if c > big:
            big = c
    s = 1.0
    if big > 1.0:
        s = INSIDE / big
        for j in range(n):
            qdot[j] = last[j] + s * (qdot[j] - last[j])
    for j in range(n):
        if qdot[j] > vmax[j]:
            qdot[j] = vmax[j]
        elif qdot[j] < -vmax[j]:
            qdot[j] = -vmax[j]
    return s


@njit(cache=True)
def _run_on(grad, i: int, v, coef) -> float:
    """How far row i runs on while every joint brakes from ``v`` (n,) to rest: sum_j grad_ij coef_j v_j |v_j|, with
    coef_j = 1 / (2 share a_max_j) (joint j covers v_j |v_j| coef_j rad; to first order in sigma)."""
    d = 0.0
    for j in range(v.shape[0]):
        d += grad[i, j] * (coef[j] * v[j] * abs(v[j]))
    return d


@njit(cache=True)
def stopping_distance(grad, v1, v2, coef, out):
    """Each row's stopping distance (N,) from the faster of two velocities: max(run-on from v1, from v2) (n,) rad/s,
    written into ``out`` (N,) and returned."""
    for i in range(grad.shape[0]):
        out[i] = _fmax(_run_on(grad, i, v1, coef), _run_on(grad, i, v2, coef))
    return out


@njit(cache=True)
def braking_phi(sigma, grad, dsdt, K, qdot, actual, coef, sdot, phi, ahead) -> float:
    """phi of eq. (39) with room to brake, for the velocity ``qdot`` (n,) about to be sent and ``actual`` (n,), the
    measured one (it may lag): sdot_i = grad_i . qdot + dsdt_i, D_i = the stopping distance from the faster of the
    two (``stopping_distance``), phi_i = sigma_i + max(K_i sdot_i, D_i) and ahead_i = sigma_i + max(D_i, 0), where a
    stop would end; written into ``sdot``, ``phi``, ``ahead`` (N,). Where sdot_i > 0, phi_i is sigma_i + K_eff sdot_i
    with K_eff = max(K_i, D_i / sdot_i) (``braking_K``); it is never below the paper's phi. Returns max_i phi_i (NaN
    if some phi_i is)."""
    top = -math.inf
    for i in range(grad.shape[0]):
        r = dsdt[i]
        for j in range(qdot.shape[0]):
            r += grad[i, j] * qdot[j]
        d = _fmax(_run_on(grad, i, qdot, coef), _run_on(grad, i, actual, coef))
        sdot[i] = r
        p = sigma[i] + _fmax(K[i] * r, d)
        phi[i] = p
        ahead[i] = sigma[i] + _fmax(d, 0.0)
        top = _fmax(p, top)
    return top


@njit(cache=True)
def task_progress(J, qdot, qdot_cmd, default: float) -> float:
    """(J qdot . J qdot_cmd) / |J qdot_cmd|^2 clipped to [0, 1], ``default`` when J qdot_cmd = 0 (J (m, n); the
    velocities (n,) rad/s): how far ``qdot`` moves the task along the command's task velocity."""
    num = 0.0
    vv = 0.0
    for r in range(J.shape[0]):
        a = 0.0
        c = 0.0
        for j in range(J.shape[1]):
            a += J[r, j] * qdot[j]
            c += J[r, j] * qdot_cmd[j]
        num += a * c
        vv += c * c
    if vv == 0.0:
        return default
    rho = num / vv
    return 0.0 if rho < 0.0 else (1.0 if rho > 1.0 else rho)


@njit(cache=True)
def joint_step(q, qdot, vmax, dt, lower, upper, running, q_out, moved, clipped, hits) -> None:
    """One period of Assumption 1 for B robots (``smgym.control.simulator.euler``): each running robot's velocity
    ``qdot`` (B, n) rad/s limited to +-``vmax`` (n,) (``clipped`` (B,) says whether that cut it), then Euler, q + dt
    q_dot, with the position limits ``lower``, ``upper`` (n,) rad as hard stops: a joint that would pass one stops on
    it and moved at (q_limit - q) / dt (``hits`` (B,) counts them). Writes q_out (B, n) and ``moved`` (B, n), the
    velocity each joint really moved with; a robot not ``running`` keeps its q and its ``moved`` row."""
    B, n = q.shape
    for b in range(B):
        if not running[b]:
            for j in range(n):
                q_out[b, j] = q[b, j]
            clipped[b] = False
            hits[b] = 0
            continue
        cut = False
        hit = 0
        for j in range(n):
            v = qdot[b, j]
            if v > vmax[j]:
                v, cut = vmax[j], True
            elif v < -vmax[j]:
                v, cut = -vmax[j], True
            x = v * dt + q[b, j]  # Euler
            if x > upper[j]:
                x, v = upper[j], (upper[j] - q[b, j]) / dt
                hit += 1
            elif x < lower[j]:
                x, v = lower[j], (lower[j] - q[b, j]) / dt
                hit += 1
            q_out[b, j] = x
            moved[b, j] = v
        clipped[b] = cut
        hits[b] = hit
