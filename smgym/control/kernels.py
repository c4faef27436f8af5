"""Small per-joint and per-row loops of the joints' velocity interface, compiled by numba (``smgym.jit``), for B
robots at once (one robot is a batch of one, b = 0).

A rate-limited period needs a dozen small vector operations (the velocity the joints can reach, each row's stopping
distance, the task progress of a filtered velocity); as numpy calls each costs 0.3-1 us of overhead whatever its size
(benchmarks/filter_speed.py), as one compiled loop they cost about 1 us together. Each formula is written here once;
``RateLimiter``, the filters and the supervisor's sample (``smgym.supervisor.kernels``) call these functions. Without
numba they run as plain Python with the same source: the same results, slower (the core needs numpy alone).

Arrays are float64; ``B`` robots, ``n`` joints, ``N`` constraint rows, ``m`` task coordinates. The joints' limits come
as one table ``limp`` (NLP, n): the rows ``INV_STEP`` 1 / (a_max dt) s/rad, ``VMAX`` v_max rad/s, ``COEF``
1 / (2 share a_max) s^2/rad and ``STEP`` a_max dt rad/s (``RateLimiter.table``).
"""

from __future__ import annotations

import math

from ..jit import njit, prange

INV_STEP, VMAX, COEF, STEP = range(4)
NLP = 4
INSIDE = 1.0 - 1e-12  # a scaled change stays this far inside the box, so rounding never takes it past


@njit(cache=True)
def fmax(a: float, b: float) -> float:
    """max(a, b), NaN if either is (as np.maximum)."""
    return a if (a >= b or a != a) else b


@njit(cache=True, inline="always")
def reach(last: float, step: float, vmax: float) -> tuple[float, float]:
    """The velocities a joint can reach this period, (max(-v_max, last - a_max dt), min(v_max, last + a_max dt))
    rad/s, from its last velocity ``last`` and ``step`` = a_max dt (rad/s)."""
    return max(last - step, -vmax), min(last + step, vmax)


@njit(cache=True)
def box(last, step, vmax, lo, hi) -> None:
    """``reach`` of every joint of B robots (last, step (B, n)) into lo, hi (B, n) rad/s."""
    for b in range(last.shape[0]):
        for j in range(last.shape[1]):
            lo[b, j], hi[b, j] = reach(last[b, j], step[b, j], vmax[j])


@njit(cache=True)
def rate_limit(qdot, last, step, vmax, run, out, limited) -> None:
    """The velocity interface of B robots for one period (``RateLimiter.apply``): for the robots ``run`` (B,) bool, out
    = qdot (B, n) clipped into ``reach``, last = out and limited += 1 where some joint was cut; the others get their
    last velocity back."""
    for b in range(qdot.shape[0]):
        cut = False
        for j in range(qdot.shape[1]):
            if not run[b]:
                out[b, j] = last[b, j]
                continue
            lo, hi = reach(last[b, j], step[b, j], vmax[j])
            v = qdot[b, j]
            if v < lo:
                v, cut = lo, True
            elif v > hi:
                v, cut = hi, True
            out[b, j] = v
            last[b, j] = v
        limited[b] += cut


@njit(cache=True)
def toward(qdot, last, b, limp) -> float:
    """Move robot b's q_dot[b] (n,) rad/s in place as far towards itself as the acceleration limits allow, along the
    straight line from last[b], the velocity of the last period: last + s (q_dot - last), s = min(1, min_j a_max_j dt
    / |q_dot_j - last_j|) (just inside, ``INSIDE``), then within +-v_max. Unlike a per-joint clip it keeps the change's
    direction, so a correction in the task's null space stays there while it is rate-limited. Returns s. A NaN in
    q_dot stays (the caller's phi catches it)."""
    n = qdot.shape[1]
    big = 0.0
    for j in range(n):
        c = abs(qdot[b, j] - last[b, j]) * limp[INV_STEP, j]
        if c > big:
            big = c
    s = 1.0
    if big > 1.0:
        s = INSIDE / big
        for j in range(n):
            qdot[b, j] = last[b, j] + s * (qdot[b, j] - last[b, j])
    for j in range(n):
        v = limp[VMAX, j]
        if qdot[b, j] > v:
            qdot[b, j] = v
        elif qdot[b, j] < -v:
            qdot[b, j] = -v
    return s


@njit(cache=True)
def run_on(grad, b, i, v, coef) -> float:
    """How far row i of robot b runs on while every joint brakes from v[b] (n,) rad/s to rest: sum_j grad_bij coef_j
    v_bj |v_bj|, coef (n,) = 1 / (2 share a_max) (joint j covers v_j |v_j| coef_j rad; to first order in sigma)."""
    d = 0.0
    for j in range(v.shape[1]):
        d += grad[b, i, j] * (coef[j] * v[b, j] * abs(v[b, j]))
    return d


@njit(cache=True)
def stopping_distance(grad, v1, v2, coef, out):
    """Each row's stopping distance (B, N) from the faster of two velocities v1, v2 (B, n) rad/s: max(run-on from v1,
    from v2), for grad (B, N, n), written into ``out`` (B, N) and returned."""
    for b in range(grad.shape[0]):
        for i in range(grad.shape[1]):
            out[b, i] = fmax(run_on(grad, b, i, v1, coef), run_on(grad, b, i, v2, coef))
    return out


@njit(cache=True)
def task_progress(J, b, qdot, qdot_cmd, default: float) -> float:
    """(J q_dot . J q_dot_cmd) / |J q_dot_cmd|^2 clipped to [0, 1] for robot b (J (B, m, n), velocities (B, n) rad/s),
    ``default`` when J q_dot_cmd = 0: how far q_dot moves the task along the command's task velocity."""
    num = 0.0
    vv = 0.0
    for r in range(J.shape[1]):
        a = 0.0
        c = 0.0
        for j in range(J.shape[2]):
            a += J[b, r, j] * qdot[b, j]
            c += J[b, r, j] * qdot_cmd[b, j]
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


@njit(cache=True)
def runnable(running, done, steps, max_steps, run) -> bool:
    """run (B,) = the robots ``running`` whose task is not ``done`` and whose ``steps`` are below ``max_steps``;
    returns whether any robot runs."""
    left = False
    for b in range(run.shape[0]):
        run[b] = running[b] and not done[b] and steps[b] < max_steps
        left = left or run[b]
    return left


@njit(cache=True)
def period_command(qdot, qdot_cmd, scale, vmax, run, filtered, tol2, slow, applied, prev, periods, steps,
                   speed_clipped, chatter, corrected) -> None:
    """The loop's bookkeeping of one period's filter output, robot by robot for the robots ``run`` (B,) bool:
    ``applied`` (B, n) = the filter's q_dot (B, n) limited to +-vmax (n,) (``speed_clipped`` += 1 where that cut it;
    the command itself, unlimited, when not ``filtered``), the filter's correction c = applied - q_dot_cmd,
    ``chatter`` += |c - prev|^2 (rad/s)^2, ``corrected`` += 1 where |c|^2 > tol2 or the time scale ``scale`` (B,) <
    ``slow``, ``prev`` = c, ``periods`` and ``steps`` += 1 (the period is under way). Robots not running are left as
    they are."""
    B, n = qdot.shape
    for b in range(B):
        if not run[b]:
            continue
        periods[b] += 1
        steps[b] += 1
        cut = False
        c2 = 0.0
        jump = 0.0
        for j in range(n):
            v = qdot[b, j] if filtered else qdot_cmd[b, j]
            if not filtered:  # (the command: the environments clip their actions to v_max already)
                pass
            elif v > vmax[j]:
                v, cut = vmax[j], True
            elif v < -vmax[j]:
                v, cut = -vmax[j], True
            applied[b, j] = v
            c = v - qdot_cmd[b, j] if filtered else 0.0
            d = c - prev[b, j]
            jump += d * d
            c2 += c * c
            prev[b, j] = c
        speed_clipped[b] += cut
        chatter[b] += jump
        corrected[b] += c2 > tol2 or scale[b] < slow


@njit(cache=True)
def period_end(qdot, sigma, run, done, steps, max_steps, last_qdot, peak, violated, cost, worst) -> bool:
    """The loop's bookkeeping at the end of one period, for the robots ``run`` (B,) bool: ``last_qdot`` (B, n) = the
    velocity applied, ``qdot`` (B, n); ``peak`` (B, N) = max(peak, sigma) and, where some sigma_i > 0, ``violated``
    += 1, ``cost`` += sum_i max(sigma_i, 0) and ``worst`` = max(worst, max_i sigma_i); then ``run`` drops the robots
    whose task is ``done`` or whose ``steps`` reached ``max_steps``. Returns whether any robot still runs."""
    B, N = sigma.shape
    any_left = False
    for b in range(B):
        if not run[b]:
            continue
        for j in range(qdot.shape[1]):
            last_qdot[b, j] = qdot[b, j]
        run[b] = not done[b] and steps[b] < max_steps
        any_left = any_left or run[b]
        top = -math.inf
        over = 0.0
        for i in range(N):
            s = sigma[b, i]
            if s > peak[b, i]:
                peak[b, i] = s
            if s > top:
                top = s
            if s > 0.0:
                over += s
        if top > 0.0:
            violated[b] += 1
            cost[b] += over
            if top > worst[b]:
                worst[b] = top
    return any_left


@njit(cache=True)
def advance_track(lam, scale, done, time_scale, run, step, end) -> None:
    """The reference's advance over one period for the robots ``run`` (B,) bool (Sec. 6.1): lambda += step f_AR,
    ``step`` = dt lambda_dot_max (rad), at most ``end``; ``scale`` = f_AR (``time_scale`` (B,)); ``done`` where lambda
    reached ``end``."""
    for b in range(lam.shape[0]):
        if run[b]:
            x = lam[b] + step * time_scale[b]  # lambda_dot = f_AR lambda_dot_max
            if x >= end:
                x, done[b] = end, True
            lam[b], scale[b] = x, time_scale[b]


@njit(cache=True, inline="always")
def _sense_one(b, q, qdot, sigma, grad, run, normal, nxt, joint_noise, velocity_noise, q_out, qdot_out,
               sigma_out) -> None:
    n, N = q.shape[1], sigma.shape[1]
    k = nxt[b]
    for j in range(n):
        q_out[b, j], qdot_out[b, j] = q[b, j], qdot[b, j]
        if run[b]:
            q_out[b, j] += joint_noise[b] * normal[b, k, j]
            qdot_out[b, j] += velocity_noise[b] * normal[b, k, n + j]
    for i in range(N):
        s = sigma[b, i]
        if run[b]:
            for j in range(n):
                s += grad[b, i, j] * (q_out[b, j] - q[b, j])
        sigma_out[b, i] = s
    if run[b]:
        nxt[b] = k + 1


@njit(cache=True)
def sense(q, qdot, sigma, grad, run, normal, nxt, joint_noise, velocity_noise, q_out, qdot_out, sigma_out) -> None:
    """Encoder noise for the robots ``run`` (B,) bool: q_out = q + delta, delta = joint_noise_b z, qdot_out = qdot +
    velocity_noise_b z', z and z' the robot's next standard normals, normal[b, nxt[b]] (2n,) (then nxt[b] += 1), and the
    constraints at the reading to first order, sigma_out = sigma + grad delta (the error is second order in the noise,
    |H| |delta|^2 / 2); the other robots' rows are copied. q, qdot (B, n) rad and rad/s; sigma (B, N), grad (B, N, n);
    the noise sizes (B,)."""
    for b in range(q.shape[0]):
        _sense_one(b, q, qdot, sigma, grad, run, normal, nxt, joint_noise, velocity_noise, q_out, qdot_out, sigma_out)


@njit(cache=True, parallel=True)
def sense_parallel(q, qdot, sigma, grad, run, normal, nxt, joint_noise, velocity_noise, q_out, qdot_out,
                   sigma_out) -> None:
    """``sense`` with the robots shared among the cores."""
    for b in prange(q.shape[0]):
        _sense_one(b, q, qdot, sigma, grad, run, normal, nxt, joint_noise, velocity_noise, q_out, qdot_out, sigma_out)


@njit(cache=True, inline="always")
def _transmit_one(b, qdot, run, uniform, nxt, dropout, held, queue, sent, delay, dropped, out) -> None:
    n, size = qdot.shape[1], queue.shape[1]
    if not run[b]:
        for j in range(n):
            out[b, j] = held[b, j]
        return
    lost = False
    if dropout[b] > 0.0:
        lost = uniform[b, nxt[b]] < dropout[b]
        nxt[b] += 1
    if lost:
        dropped[b] += 1
    else:
        for j in range(n):
            held[b, j] = qdot[b, j]
    w = sent[b] % size
    r = (sent[b] - delay[b]) % size
    for j in range(n):
        queue[b, w, j] = held[b, j]
    for j in range(n):
        out[b, j] = queue[b, r, j]
    sent[b] += 1


@njit(cache=True)
def transmit(qdot, run, uniform, nxt, dropout, held, queue, sent, delay, dropped, out) -> None:
    """What the motors of the robots ``run`` (B,) bool receive this period (into ``out`` (B, n) rad/s): the filter's
    ``qdot`` (B, n), unless lost (the robot's next uniform, uniform[b, nxt[b]], below its ``dropout`` (B,): then
    ``dropped`` += 1 and the ``held`` (B, n) last one stays), through a ring ``queue`` (B, D + 1, n) of the last outputs
    that gives the one ``delay`` (B,) periods old (0 before the first arrives); ``sent`` (B,) counts the outputs. A
    robot not running gets its held command and keeps its queue."""
    for b in range(qdot.shape[0]):
        _transmit_one(b, qdot, run, uniform, nxt, dropout, held, queue, sent, delay, dropped, out)


@njit(cache=True, parallel=True)
def transmit_parallel(qdot, run, uniform, nxt, dropout, held, queue, sent, delay, dropped, out) -> None:
    """``transmit`` with the robots shared among the cores."""
    for b in prange(qdot.shape[0]):
        _transmit_one(b, qdot, run, uniform, nxt, dropout, held, queue, sent, delay, dropped, out)
