"""Forward kinematics of a serial chain for B configurations at once, compiled by numba (``SerialChain.forward``).

One loop over the robots (``prange``: the cores share them), and inside it the chain's recursion written as the
paper writes it: frame_k = frame_{k-1} F_k Rz(q_k), p_i = frame_l(i) offset_i, and the point Jacobians of eq. (2),
column k = z_k x (p_i - o_k) for the joints k that move point i. A single configuration is the batch of one.
"""

from __future__ import annotations

import math

from ..jit import njit, prange


@njit(cache=True, inline="always")
def _one(b, q, base, fixed, point_link, point_offset, frames, points, jac) -> None:
    """Robot b of ``forward`` (plain indexing throughout: an array view costs more than the arithmetic here)."""
    n = q.shape[1]
    P = point_link.shape[0]
    for r in range(4):
        for c in range(4):
            frames[b, 0, r, c] = base[r, c]
    for k in range(n):
        c, s = math.cos(q[b, k]), math.sin(q[b, k])
        for r in range(3):
            t0, t1, t2, t3 = frames[b, k, r, 0], frames[b, k, r, 1], frames[b, k, r, 2], frames[b, k, r, 3]
            m0 = t0 * fixed[k, 0, 0] + t1 * fixed[k, 1, 0] + t2 * fixed[k, 2, 0]
            m1 = t0 * fixed[k, 0, 1] + t1 * fixed[k, 1, 1] + t2 * fixed[k, 2, 1]
            m2 = t0 * fixed[k, 0, 2] + t1 * fixed[k, 1, 2] + t2 * fixed[k, 2, 2]
            m3 = t0 * fixed[k, 0, 3] + t1 * fixed[k, 1, 3] + t2 * fixed[k, 2, 3] + t3
            frames[b, k + 1, r, 0] = c * m0 + s * m1  # frame_{k-1} F_k Rz(q_k)
            frames[b, k + 1, r, 1] = c * m1 - s * m0
            frames[b, k + 1, r, 2] = m2
            frames[b, k + 1, r, 3] = m3
        frames[b, k + 1, 3, 0] = 0.0
        frames[b, k + 1, 3, 1] = 0.0
        frames[b, k + 1, 3, 2] = 0.0
        frames[b, k + 1, 3, 3] = 1.0
    for i in range(P):
        link = point_link[i]
        for r in range(3):
            points[b, i, r] = frames[b, link, r, 0] * point_offset[i, 0] + frames[b, link, r, 1] * point_offset[i, 1] \
                + frames[b, link, r, 2] * point_offset[i, 2] + frames[b, link, r, 3] * point_offset[i, 3]
        px, py, pz = points[b, i, 0], points[b, i, 1], points[b, i, 2]
        for k in range(n):
            if k < link:  # eq. (2): z_k x (p - o_k), joint k + 1 on frame k + 1
                zx, zy, zz = frames[b, k + 1, 0, 2], frames[b, k + 1, 1, 2], frames[b, k + 1, 2, 2]
                dx, dy, dz = px - frames[b, k + 1, 0, 3], py - frames[b, k + 1, 1, 3], pz - frames[b, k + 1, 2, 3]
                jac[b, i, 0, k] = zy * dz - zz * dy
                jac[b, i, 1, k] = zz * dx - zx * dz
                jac[b, i, 2, k] = zx * dy - zy * dx
            else:
                jac[b, i, 0, k] = 0.0
                jac[b, i, 1, k] = 0.0
                jac[b, i, 2, k] = 0.0


@njit(cache=True)
def forward(q, base, fixed, point_link, point_offset, frames, points, jac) -> None:
    """q (B, n) rad; base (4, 4); fixed (n, 4, 4) the joints' fixed transforms F_k with every axis along z;
    point_link (P,) and point_offset (P, 4) homogeneous in that link's frame. Writes frames (B, n + 1, 4, 4),
    points (B, P, 3) m and jac (B, P, 3, n) m/rad. One robot after the other."""
    for b in range(q.shape[0]):
        _one(b, q, base, fixed, point_link, point_offset, frames, points, jac)


@njit(cache=True, parallel=True)
def forward_parallel(q, base, fixed, point_link, point_offset, frames, points, jac) -> None:
    """``forward`` with the robots shared among the cores (worth its start-up cost from a few dozen robots)."""
    for b in prange(q.shape[0]):
        _one(b, q, base, fixed, point_link, point_offset, frames, points, jac)
