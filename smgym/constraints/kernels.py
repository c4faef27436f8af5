"""The point and joint constraint kinds for B robots at once, compiled by numba: one loop over the robots and their
rows, each row's sigma, gradient and d sigma/dt written as the paper writes them (``halfspace``, ``sphere``,
``joint``). A single arm is the batch of one.

Shapes: B robots, P characteristic points, n joints, k rows of the kind. ``points`` (B, P, 3) m, ``jac`` (B, P, 3, n)
m/rad, ``q`` (B, n) rad; outputs ``sigma`` (B, k), ``grad`` (B, k, n), ``dsdt`` (B, k) 1/s. A moving anchor's
displacement ``disp`` and velocity ``vel`` are (B, k, 3) (read only when ``moving``).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import PARALLEL, njit, prange

TINY = 1e-12  # m: at a sphere's centre the gradient is undefined (and far from the boundary): |d| >= TINY
STILL = np.zeros((1, 0, 3))  # the disp and vel of anchors that do not move (never read)


@njit(cache=True, inline="always")
def _half_space(b, points, jac, idx, normal, offset, disp, vel, moving, sigma, grad, dsdt) -> None:
    """eqs. (60)-(62) for robot b: sigma = n^T (p - d(t)) - offset, grad = n^T J_p, d sigma/dt = -n^T v(t)."""
    k, n = grad.shape[1], grad.shape[2]
    for r in range(k):
        i = idx[r]
        s = -offset[r]
        for c in range(3):
            s += normal[r, c] * points[b, i, c]
        ds = 0.0
        if moving:
            for c in range(3):
                s -= normal[r, c] * disp[b, r, c]
                ds -= normal[r, c] * vel[b, r, c]
        sigma[b, r] = s
        dsdt[b, r] = ds
        for j in range(n):
            grad[b, r, j] = normal[r, 0] * jac[b, i, 0, j] + normal[r, 1] * jac[b, i, 1, j] + \
                normal[r, 2] * jac[b, i, 2, j]


@njit(cache=True, inline="always")
def _sphere(b, points, jac, idx, center, proj, inv, sign, disp, vel, moving, sigma, grad, dsdt) -> None:
    """eqs. (55), (56) for robot b: d = P (p - c - d(t)) (P = I - a a^T onto a circle's plane, I for a sphere),
    sigma = s (|d| / R - 1), grad = s / (R |d|) d^T J_p (d^T P = d^T), d sigma/dt = -s / (R |d|) d^T v(t); ``inv`` =
    s / R (k,)."""
    k, n = grad.shape[1], grad.shape[2]
    for r in range(k):
        i = idx[r]
        e0 = points[b, i, 0] - center[r, 0]
        e1 = points[b, i, 1] - center[r, 1]
        e2 = points[b, i, 2] - center[r, 2]
        if moving:
            e0 -= disp[b, r, 0]
            e1 -= disp[b, r, 1]
            e2 -= disp[b, r, 2]
        P = proj[r]
        d0 = P[0, 0] * e0 + P[0, 1] * e1 + P[0, 2] * e2
        d1 = P[1, 0] * e0 + P[1, 1] * e1 + P[1, 2] * e2
        d2 = P[2, 0] * e0 + P[2, 1] * e1 + P[2, 2] * e2
        norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        sigma[b, r] = inv[r] * norm - sign[r]
        w = inv[r] / max(norm, TINY)
        d0, d1, d2 = w * d0, w * d1, w * d2
        for j in range(n):
            grad[b, r, j] = d0 * jac[b, i, 0, j] + d1 * jac[b, i, 1, j] + d2 * jac[b, i, 2, j]
        dsdt[b, r] = -(d0 * vel[b, r, 0] + d1 * vel[b, r, 1] + d2 * vel[b, r, 2]) if moving else 0.0


@njit(cache=True, inline="always")
def _joint(b, q, cols, mid, inv, sigma, grad, dsdt) -> None:
    """eqs. (57), (58), (63) for robot b: sigma = |q_j - mid| / h - 1, grad = sign(q_j - mid) / h at column j;
    ``inv`` = 1 / h."""
    k, n = grad.shape[1], grad.shape[2]
    for r in range(k):
        e = q[b, cols[r]] - mid[r]
        sigma[b, r] = abs(e) * inv[r] - 1.0
        dsdt[b, r] = 0.0
        for j in range(n):
            grad[b, r, j] = 0.0
        grad[b, r, cols[r]] = (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)) * inv[r]


@njit(cache=True)
def half_space(points, jac, idx, normal, offset, disp, vel, moving, sigma, grad, dsdt) -> None:
    """``_half_space`` for every robot, one after the other."""
    for b in range(grad.shape[0]):
        _half_space(b, points, jac, idx, normal, offset, disp, vel, moving, sigma, grad, dsdt)


@njit(cache=True, parallel=True)
def half_space_parallel(points, jac, idx, normal, offset, disp, vel, moving, sigma, grad, dsdt) -> None:
    """``half_space`` with the robots shared among the cores."""
    for b in prange(grad.shape[0]):
        _half_space(b, points, jac, idx, normal, offset, disp, vel, moving, sigma, grad, dsdt)


@njit(cache=True)
def sphere(points, jac, idx, center, proj, inv, sign, disp, vel, moving, sigma, grad, dsdt) -> None:
    """``_sphere`` for every robot, one after the other."""
    for b in range(grad.shape[0]):
        _sphere(b, points, jac, idx, center, proj, inv, sign, disp, vel, moving, sigma, grad, dsdt)


@njit(cache=True, parallel=True)
def sphere_parallel(points, jac, idx, center, proj, inv, sign, disp, vel, moving, sigma, grad, dsdt) -> None:
    """``sphere`` with the robots shared among the cores."""
    for b in prange(grad.shape[0]):
        _sphere(b, points, jac, idx, center, proj, inv, sign, disp, vel, moving, sigma, grad, dsdt)


@njit(cache=True)
def joint(q, cols, mid, inv, sigma, grad, dsdt) -> None:
    """``_joint`` for every robot, one after the other."""
    for b in range(grad.shape[0]):
        _joint(b, q, cols, mid, inv, sigma, grad, dsdt)


@njit(cache=True, parallel=True)
def joint_parallel(q, cols, mid, inv, sigma, grad, dsdt) -> None:
    """``joint`` with the robots shared among the cores."""
    for b in prange(grad.shape[0]):
        _joint(b, q, cols, mid, inv, sigma, grad, dsdt)


def pick(serial, parallel, B: int):
    """The serial kernel for a few robots, the parallel one from ``PARALLEL`` of them (thread start-up ~10 us)."""
    return parallel if B >= PARALLEL else serial
