"""The task's null-space projector B = I - J^+ J (eq. 6), made only when a sample needs it.

A filter hands the supervisor a ``NullSpace`` instead of a matrix: in samples where only B b is needed (the
correction b_SM still decaying, no constraint active) it costs one vector projection, and B itself is formed only
when a constraint is active. For a full-row-rank J with m <= 3 rows both use the normal equations,
B = I - J^T (J J^T)^-1 J, with the small inverse in closed form; a rank-deficient or ill-conditioned J, or a
weighted resolver, falls back to the resolver's SVD (eqs. 5-8), so the result is always the resolver's B.
"""

from __future__ import annotations

import numpy as np

from .svd import Resolver


def _inverse(G: list[list[float]], cond: float) -> list[list[float]] | None:
    """Inverse of a symmetric positive definite m x m matrix (m <= 3), or None when lambda_min / lambda_max
    may be below ``cond`` (then the SVD decides)."""
    m = len(G)
    if m == 1:
        return [[1.0 / G[0][0]]] if G[0][0] > 0.0 else None
    if m == 2:
        (a, b), (_, d) = G
        det = a * d - b * b
        tr = a + d
        if det <= cond * tr * tr:
            return None
        return [[d / det, -b / det], [-b / det, a / det]]
    (a, b, c), (_, e, f), (_, _, i) = G
    A, B_, C = e * i - f * f, c * f - b * i, b * f - c * e
    det = a * A + b * B_ + c * C
    tr = a + e + i
    # lambda_min >= det / lambda_max^2 and lambda_max <= trace: det > cond * trace^3 means
    # lambda_min / lambda_max > cond, i.e. s_min / s_max > sqrt(cond) >= the resolver's rcond
    if det <= cond * tr * tr * tr:
        return None
    E, F, I_ = a * i - c * c, b * c - a * f, a * e - b * b
    return [[A / det, B_ / det, C / det], [B_ / det, E / det, F / det], [C / det, F / det, I_ / det]]


_COND = 1e-8  # (s_min / s_max)^2 below which the SVD decides the rank (at least the resolver's rcond^2)


class NullSpace:
    """B for the current task Jacobian, computed on demand. ``update(J)`` each sample, then ``matrix()`` (n, n)
    or ``apply(v)`` (n,) = B v."""

    def __init__(self, resolver: Resolver):
        self.resolver = resolver
        self.n = resolver.n
        self._fast = resolver.Wp is None and resolver.Wq_inv is None
        self._cond = max(_COND, resolver.rcond**2)
        self._eye = np.eye(self.n)
        self._J = None
        self._B = None
        self._Ginv = None

    def update(self, J: np.ndarray) -> None:
        """The task Jacobian (m, n) of this sample (kept by reference until the next update)."""
        self._J, self._B, self._Ginv = J, None, None

    def _normal(self):
        """(J J^T)^-1 as an array, or None when the SVD must decide."""
        if self._Ginv is None:
            J = self._J
            if not self._fast or J.shape[0] > 3:
                self._Ginv = False
            else:
                inv = _inverse(np.dot(J, J.T).tolist(), self._cond)
                self._Ginv = False if inv is None else np.array(inv)
        return None if self._Ginv is False else self._Ginv

    def matrix(self) -> np.ndarray:
        """B (n, n) with J B = 0 (the resolver's projector)."""
        if self._B is None:
            Ginv = self._normal()
            if Ginv is None:
                self._B = self.resolver(self._J).B
            else:
                J = self._J
                self._B = self._eye - np.dot(J.T, np.dot(Ginv, J))
        return self._B

    def apply(self, v: np.ndarray) -> np.ndarray:
        """B v (n,) for a joint vector v (n,)."""
        if self._B is None:
            Ginv = self._normal()
            if Ginv is not None:
                J = self._J
                return v - np.dot(J.T, np.dot(Ginv, np.dot(J, v)))
        return np.dot(self.matrix(), v)
