"""The task's null-space projector B = I - J^+ J (eq. 6) from the normal equations, B = I - J^T (J J^T)^-1 J, with the
1 x 1 to 3 x 3 inverse in closed form, compiled by numba, for B task Jacobians at once (one is a batch of one). A J
too ill-conditioned for the normal equations is reported, so that the resolver's SVD (eqs. 5-8) decides there."""

from __future__ import annotations

import numpy as np

from ..jit import njit

COND = 1e-8  # (s_min / s_max)^2 below which the SVD decides the rank (at least the resolver's rcond^2)


@njit(cache=True, inline="always")
def _normal_inverse(J, b, cond, W) -> bool:
    """(J_b J_b^T)^-1 (m <= 3) of robot b's task Jacobian J[b] (m, n) in closed form into W[b, 3:3 + m, :m], through
    W[b, :m, :m] (plain indices: in these loops an array view costs more than the arithmetic); False when
    lambda_min / lambda_max may be below ``cond`` (the SVD must decide)."""
    m, n = J.shape[1], J.shape[2]
    for r in range(m):
        for c in range(m):
            s = 0.0
            for j in range(n):
                s += J[b, r, j] * J[b, c, j]
            W[b, r, c] = s
    if m == 1:
        if W[b, 0, 0] <= 0.0:
            return False
        W[b, 3, 0] = 1.0 / W[b, 0, 0]
        return True
    if m == 2:
        a, e, d = W[b, 0, 0], W[b, 0, 1], W[b, 1, 1]
        det = a * d - e * e
        tr = a + d
        if det <= cond * tr * tr:
            return False
        W[b, 3, 0], W[b, 3, 1], W[b, 4, 0], W[b, 4, 1] = d / det, -e / det, -e / det, a / det
        return True
    a, e, c, g, f, i = W[b, 0, 0], W[b, 0, 1], W[b, 0, 2], W[b, 1, 1], W[b, 1, 2], W[b, 2, 2]
    A, B_, C = g * i - f * f, c * f - e * i, e * f - c * g
    det = a * A + e * B_ + c * C
    tr = a + g + i
    # lambda_min >= det / lambda_max^2 and lambda_max <= trace: det > cond trace^3 means lambda_min / lambda_max > cond
    if det <= cond * tr * tr * tr:
        return False
    E, F, I_ = a * i - c * c, e * c - a * f, a * g - e * e
    W[b, 3, 0], W[b, 3, 1], W[b, 3, 2] = A / det, B_ / det, C / det
    W[b, 4, 0], W[b, 4, 1], W[b, 4, 2] = B_ / det, E / det, F / det
    W[b, 5, 0], W[b, 5, 1], W[b, 5, 2] = C / det, F / det, I_ / det
    return True


@njit(cache=True, inline="always")
def projector(J, b, cond, out, W) -> bool:
    """B = I - J^T (J J^T)^-1 J (n, n) of robot b's task Jacobian J[b] (m, n), m <= 3, into out[b], through the
    scratch W[b] ((J J^T)^-1 and K = (J J^T)^-1 J in its rows 3-8); False (out[b] untouched) when J is
    ill-conditioned and the SVD must decide."""
    m, n = J.shape[1], J.shape[2]
    if m > 3 or not _normal_inverse(J, b, cond, W):
        return False
    for a in range(m):  # K = (J J^T)^-1 J
        for c in range(n):
            t = 0.0
            for k in range(m):
                t += W[b, 3 + a, k] * J[b, k, c]
            W[b, 6 + a, c] = t
    for r in range(n):  # B = I - J^T K
        for c in range(n):
            s = 0.0
            for a in range(m):
                s += J[b, a, r] * W[b, 6 + a, c]
            out[b, r, c] = (1.0 if r == c else 0.0) - s
    return True


@njit(cache=True)
def projectors(J, cond, out, ok, work) -> None:
    """The null-space projectors (eq. 6) of B task Jacobians J (B, m, n) into ``out`` (B, n, n); ``ok`` (B,) False
    where J is ill-conditioned (the caller takes the resolver's SVD there). ``work`` (``workspace``) scratch."""
    for b in range(J.shape[0]):
        ok[b] = projector(J, b, cond, out, work)


def workspace(B: int, n: int) -> np.ndarray:
    """The scratch ``projectors`` needs for B robots of n joints."""
    return np.empty((B, 9, max(3, n)))


@njit(cache=True)
def pseudo_inverses(J, cond, out, ok, W) -> None:
    """J^+ = J^T (J J^T)^-1 (eq. 6 for a full-row-rank J) (n, m) of B task Jacobians J (B, m, n), m <= 3, into ``out``
    (B, n, m); ``ok`` (B,) False where J is ill-conditioned (the caller takes the resolver's SVD there). ``W``
    (``workspace``) scratch."""
    B, m, n = J.shape
    for b in range(B):
        if m > 3 or not _normal_inverse(J, b, cond, W):
            ok[b] = False
            continue
        for r in range(n):
            for c in range(m):
                s = 0.0
                for k in range(m):
                    s += J[b, k, r] * W[b, 3 + k, c]
                out[b, r, c] = s
        ok[b] = True
