"""The distance rows' loops, compiled by numba (``smgym.constraints.distance``): the broad phase, the saturation
s(d), the witness points' rates, and one loop over the rows that computes sigma, its gradient and its time
derivative for every pair of round shapes (spheres, capsules) and boxes (``smgym.geometry.closest``), leaving the
other pairs (convex meshes, cylinders) to python-fcl.

Shapes: link shape s is on chain link ``link_of[s]``; its bounding sphere has centre ``centre_local[s]`` (4,)
(homogeneous, chain frame of its link) and radius ``bound_r[s]``; a round link shape is the segment ``seg[s, 0]``
.. ``seg[s, 1]`` ((2, 4), homogeneous) swept by a ball of ``seg_r[s]``. Obstacle j is at ``pose[j]`` (4, 4) with
its axis-aligned box ``pose[j, :3, 3] + box_lo[j] .. + box_hi[j]`` (translation-only motions); its ``kind[j]`` is
ROUND (the segment ``oseg[j]`` (2, 4) homogeneous in its frame, radius ``orad[j]``), BOX (half sizes ``ohalf[j]``)
or OTHER; its velocity is ``vel[j] + omega[j] x (p - origin)``. Row i pairs link shape ``a[i]`` with link shape ``b[i]``
(``obstacle[i] < 0``) or with obstacle ``obstacle[i]``.
"""

from __future__ import annotations

import math

from ..geometry.closest import round_box, round_round_into
from ..jit import njit, prange

ROUND, BOX, OTHER = 0, 1, -1


@njit(cache=True, inline="always")
def _transformed(F, f, c, k) -> tuple[float, float, float]:
    """The first three coordinates of F[f] @ c[k]: a (4, 4) transform of a homogeneous point (4,). (Indices, not
    views: in these loops a view costs more than the arithmetic.)"""
    return (F[f, 0, 0] * c[k, 0] + F[f, 0, 1] * c[k, 1] + F[f, 0, 2] * c[k, 2] + F[f, 0, 3] * c[k, 3],
            F[f, 1, 0] * c[k, 0] + F[f, 1, 1] * c[k, 1] + F[f, 1, 2] * c[k, 2] + F[f, 1, 3] * c[k, 3],
            F[f, 2, 0] * c[k, 0] + F[f, 2, 1] * c[k, 1] + F[f, 2, 2] * c[k, 2] + F[f, 2, 3] * c[k, 3])


@njit(cache=True, inline="always")
def _gap(x: float, lo: float, hi: float) -> float:
    """How far x lies outside [lo, hi] (0 inside)."""
    return lo - x if x < lo else (x - hi if x > hi else 0.0)


@njit(cache=True, inline="always")
def _bound(i: int, frames, link_of, centre_local, bound_r, pose, box_lo, box_hi, a, b, obstacle) -> float:
    """A lower bound (m) on row i's distance: link shape a[i]'s bounding sphere against b[i]'s, or against the
    obstacle's axis-aligned box (the distance from the centre to the box, less the radius)."""
    s = a[i]
    x0, x1, x2 = _transformed(frames, link_of[s], centre_local, s)
    j = obstacle[i]
    if j >= 0:
        g0 = _gap(x0, pose[j, 0, 3] + box_lo[j, 0], pose[j, 0, 3] + box_hi[j, 0])
        g1 = _gap(x1, pose[j, 1, 3] + box_lo[j, 1], pose[j, 1, 3] + box_hi[j, 1])
        g2 = _gap(x2, pose[j, 2, 3] + box_lo[j, 2], pose[j, 2, 3] + box_hi[j, 2])
        return math.sqrt(g0 * g0 + g1 * g1 + g2 * g2) - bound_r[s]
    t = b[i]
    y0, y1, y2 = _transformed(frames, link_of[t], centre_local, t)
    return math.sqrt((x0 - y0) ** 2 + (x1 - y1) ** 2 + (x2 - y2) ** 2) - bound_r[s] - bound_r[t]


@njit(cache=True)
def distance_bounds(frames, link_of, centre_local, bound_r, pose, box_lo, box_hi, a, b, obstacle, out) -> None:
    """Every row's lower bound (``_bound``), written into ``out`` (k,) m: the broad phase."""
    for i in range(a.shape[0]):
        out[i] = _bound(i, frames, link_of, centre_local, bound_r, pose, box_lo, box_hi, a, b, obstacle)


@njit(cache=True, inline="always")
def saturate(d: float, m: float, w: float, influence: float) -> tuple[float, float, bool]:
    """(s(d), s'(d), active) of ``smgym.constraints.distance``'s saturation: s = d up to m = (d_safe + d_i) / 2, then
    d - (d - m)^2 / (2 w) with w = d_i - m, and inactive (constant, zero slope) from the influence distance d_i on."""
    if d <= m:
        return d, 1.0, True
    if d < influence:
        return d - (d - m) ** 2 / (2.0 * w), 1.0 - (d - m) / w, True
    return 0.0, 0.0, False


@njit(cache=True, inline="always")
def witness_rate(frames, link: int, p, n, sign: float, out, i: int) -> None:
    """Add sign * n . (J(p) column k) to row i of ``out`` (k, n_joints) for the point ``p`` (3,) rigidly attached to
    chain link ``link``: column k (k < link) of its Jacobian is z_k x (p - o_k) (eq. 2) with z_k, o_k joint k's axis
    and origin (``frames`` (n + 1, 4, 4), ``KinState.frames``), so the entry is n . (z_k x (p - o_k)). A distance
    row's gradient is d d / d q = n^T (J_b(p_b) - J_a(p_a)) (``smgym.constraints.distance``)."""
    n0, n1, n2 = sign * n[0], sign * n[1], sign * n[2]
    p0, p1, p2 = p[0], p[1], p[2]
    for k in range(link):
        f = k + 1
        rx, ry, rz = p0 - frames[f, 0, 3], p1 - frames[f, 1, 3], p2 - frames[f, 2, 3]
        zx, zy, zz = frames[f, 0, 2], frames[f, 1, 2], frames[f, 2, 2]
        out[i, k] += n0 * (zy * rz - zz * ry) + n1 * (zz * rx - zx * rz) + n2 * (zx * ry - zy * rx)


@njit(cache=True, inline="always")
def _segment(F, f, seg, p, d) -> None:
    """A segment's start ``p`` (3,) and direction ``d`` (3,) in the world, written: F[f] @ seg[0], F[f] @ seg[1] -
    F[f] @ seg[0] (``seg`` (2, 4) homogeneous in the frame F[f] (4, 4) places: a link's chain frame, or an obstacle's
    pose)."""
    x0, x1, x2 = _transformed(F, f, seg, 0)
    y0, y1, y2 = _transformed(F, f, seg, 1)
    p[0], p[1], p[2] = x0, x1, x2
    d[0], d[1], d[2] = y0 - x0, y1 - x1, y2 - x2


@njit(cache=True, inline="always")
def distance_rows(frames, link_of, centre_local, bound_r, seg, seg_r, round_link, pose, box_lo, box_hi, kind,
                  oseg, orad, ohalf, vel, omega, moving, a, b, obstacle, rowp, sigma, grad,
                  dsdt, todo, work) -> int:
    """sigma (k,), grad (k, n) and dsdt (k,) of every distance row (``smgym.constraints.distance``'s formulas), in
    place; ``rowp`` (6, k) holds the rows' d_safe, m, w, influence, scale and far. A row beyond the broad phase's
    bound or its influence distance is inactive: sigma = far, zero gradient.
    A row whose shapes are not both round or box (``smgym.geometry.closest``) is left at that and its index
    written to ``todo``, for python-fcl; returns how many. ``work`` (7, 3) scratch: a row's segments, witnesses and
    direction."""
    count = 0
    d_safe, m, w, influence, scale, far = rowp[0], rowp[1], rowp[2], rowp[3], rowp[4], rowp[5]
    p, dirn, p2, d2, pa, pb, n = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    for i in range(a.shape[0]):
        sigma[i] = far[i]
        dsdt[i] = 0.0
        for k in range(grad.shape[1]):
            grad[i, k] = 0.0
        if _bound(i, frames, link_of, centre_local, bound_r, pose, box_lo, box_hi, a, b, obstacle) >= influence[i]:
            continue
        s, j, t = a[i], obstacle[i], b[i]
        if not round_link[s] or (j >= 0 and kind[j] == OTHER) or (j < 0 and not round_link[t]):
            todo[count] = i
            count += 1
            continue
        _segment(frames, link_of[s], seg[s], p, dirn)
        if j < 0:
            _segment(frames, link_of[t], seg[t], p2, d2)
            d = round_round_into(p, dirn, seg_r[s], p2, d2, seg_r[t], pa, pb, n)
        elif kind[j] == BOX:
            d, qa, qb, qn = round_box(p, dirn, seg_r[s], pose[j], ohalf[j])
            pa[:], pb[:], n[:] = qa, qb, qn
        else:
            _segment(pose, j, oseg[j], p2, d2)
            d = round_round_into(p, dirn, seg_r[s], p2, d2, orad[j], pa, pb, n)
        sd, ds, active = saturate(d, m[i], w[i], influence[i])
        if not active:
            continue
        sigma[i] = (d_safe[i] - sd) / scale[i]
        witness_rate(frames, link_of[s], pa, n, ds / scale[i], grad, i)
        if j < 0:
            witness_rate(frames, link_of[t], pb, n, -ds / scale[i], grad, i)
        elif moving[j]:  # the obstacle's motion moves its witness p_b (Sec. 4.6): v + omega x (p_b - origin)
            rx, ry, rz = pb[0] - pose[j, 0, 3], pb[1] - pose[j, 1, 3], pb[2] - pose[j, 2, 3]
            v0 = vel[j, 0] + omega[j, 1] * rz - omega[j, 2] * ry
            v1 = vel[j, 1] + omega[j, 2] * rx - omega[j, 0] * rz
            v2 = vel[j, 2] + omega[j, 0] * ry - omega[j, 1] * rx
            dsdt[i] = -ds * (n[0] * v0 + n[1] * v1 + n[2] * v2) / scale[i]
    return count


@njit(cache=True, inline="always")
def _robot(r, frames, link_of, centre_local, bound_r, seg, seg_r, round_link, pose, box_lo, box_hi, kind, oseg, orad,
           ohalf, vel, omega, moving, a, b, obstacle, rowp, sigma, grad, dsdt, todo, count, work) -> None:
    count[r] = distance_rows(frames[r], link_of, centre_local, bound_r, seg, seg_r, round_link, pose[r], box_lo, box_hi,
                             kind, oseg, orad, ohalf, vel[r], omega[r], moving, a, b, obstacle, rowp, sigma[r],
                             grad[r], dsdt[r], todo[r], work[r])


@njit(cache=True)
def distance_rows_batch(frames, link_of, centre_local, bound_r, seg, seg_r, round_link, pose, box_lo, box_hi, kind,
                        oseg, orad, ohalf, vel, omega, moving, a, b, obstacle, rowp, sigma, grad, dsdt, todo, count,
                        work) -> None:
    """``distance_rows`` for B robots: frames (B, n + 1, 4, 4); the obstacles' pose, vel and omega with a leading
    axis of B (each robot's own, or one broadcast to all); sigma (B, k), grad (B, k, n), dsdt (B, k), todo (B, k)
    and count (B,) the rows left to python-fcl per robot; work (B, 7, 3) scratch."""
    for r in range(frames.shape[0]):
        _robot(r, frames, link_of, centre_local, bound_r, seg, seg_r, round_link, pose, box_lo, box_hi, kind, oseg,
               orad, ohalf, vel, omega, moving, a, b, obstacle, rowp, sigma, grad, dsdt, todo, count, work)


@njit(cache=True, parallel=True)
def distance_rows_batch_parallel(frames, link_of, centre_local, bound_r, seg, seg_r, round_link, pose, box_lo, box_hi,
                                 kind, oseg, orad, ohalf, vel, omega, moving, a, b, obstacle, rowp, sigma, grad, dsdt,
                                 todo, count, work) -> None:
    """``distance_rows_batch`` with the robots shared among the cores."""
    for r in prange(frames.shape[0]):
        _robot(r, frames, link_of, centre_local, bound_r, seg, seg_r, round_link, pose, box_lo, box_hi, kind, oseg,
               orad, ohalf, vel, omega, moving, a, b, obstacle, rowp, sigma, grad, dsdt, todo, count, work)
