"""The task's null-space projector B = I - J^+ J (eq. 6) from the normal equations, B = I - J^T (J J^T)^-1 J, with the
1 x 1 to 3 x 3 inverse in closed form, compiled by numba, for B task Jacobians at once (one is a batch of one). A J
too ill-conditioned for the normal equations is reported, so that the resolver's SVD (eqs. 5-8) decides there."""

from __future__ import annotations

import numpy as np

from ..control.kernels import njit, prange


@njit(cache=True, inline="always")
def _normal_inverse(J, cond, G, Ginv) -> bool:
    """(J J^T)^-1 (m <= 3) in closed form into ``Ginv`` (m, m), through ``G`` (3, 3) scratch; False when
    lambda_min / lambda_max may be below ``cond`` (the SVD must decide)."""
    m, n = J.shape
    for r in range(m):
        for c in range(m):
            s = 0.0
            for j in range(n):
                s += J[r, j] * J[c, j]
            G[r, c] = s
    if m == 1:
        if G[0, 0] <= 0.0:
            return False
        Ginv[0, 0] = 1.0 / G[0, 0]
        return True
    if m == 2:
        a, b, d = G[0, 0], G[0, 1], G[1, 1]
        det = a * d - b * b
        tr = a + d
        if det <= cond * tr * tr:
            return False
        Ginv[0, 0], Ginv[0, 1], Ginv[1, 0], Ginv[1, 1] = d / det, -b / det, -b / det, a / det
        return True
    a, b, c, e, f, i = G[0, 0], G[0, 1], G[0, 2], G[1, 1], G[1, 2], G[2, 2]
    A, B_, C = e * i - f * f, c * f - b * i, b * f - c * e
    det = a * A + b * B_ + c * C
    tr = a + e + i
    # lambda_min >= det / lambda_max^2 and lambda_max <= trace: det > cond trace^3 means lambda_min / lambda_max > cond
    if det <= cond * tr * tr * tr:
        return False
    E, F, I_ = a * i - c * c, b * c - a * f, a * e - b * b
    Ginv[0, 0], Ginv[0, 1], Ginv[0, 2] = A / det, B_ / det, C / det
    Ginv[1, 0], Ginv[1, 1], Ginv[1, 2] = B_ / det, E / det, F / det
    Ginv[2, 0], Ginv[2, 1], Ginv[2, 2] = C / det, F / det, I_ / det
    return True


@njit(cache=True, inline="always")
def _projector(J, cond, out, G, Ginv, K) -> bool:
    """B = I - J^T (J J^T)^-1 J (n, n) into ``out`` for the task Jacobian J (m, n), m <= 3, through the scratch G,
    Ginv (3, 3) and K (3, n); False (``out`` untouched) when J is ill-conditioned and the SVD must decide."""
    m, n = J.shape
    if m > 3 or not _normal_inverse(J, cond, G, Ginv):
        return False
    for a in range(m):  # K = (J J^T)^-1 J
        for c in range(n):
            t = 0.0
            for k in range(m):
                t += Ginv[a, k] * J[k, c]
            K[a, c] = t
    for r in range(n):  # B = I - J^T K
        for c in range(n):
            s = 0.0
            for a in range(m):
                s += J[a, r] * K[a, c]
            out[r, c] = (1.0 if r == c else 0.0) - s
    return True


@njit(cache=True)
def projectors(J, cond, out, ok, work) -> None:
    """The null-space projectors (eq. 6) of B task Jacobians J (B, m, n) into ``out`` (B, n, n); ``ok`` (B,) False
    where J is ill-conditioned (the caller takes the resolver's SVD there). ``work`` (B, 9, max(3, n)) scratch."""
    for b in range(J.shape[0]):
        w = work[b]
        ok[b] = _projector(J[b], cond, out[b], w[0:3], w[3:6], w[6:9])


@njit(cache=True, parallel=True)
def projectors_parallel(J, cond, out, ok, work) -> None:
    """``projectors`` with the robots shared among the cores."""
    for b in prange(J.shape[0]):
        w = work[b]
        ok[b] = _projector(J[b], cond, out[b], w[0:3], w[3:6], w[6:9])


def workspace(B: int, n: int) -> np.ndarray:
    """The scratch ``projectors`` needs for B robots of n joints."""
    return np.empty((B, 9, max(3, n)))
