"""The task's null-space projector B = I - J^+ J (eq. 6), made only when a sample needs it.

A filter hands the supervisor a ``NullSpace`` instead of a matrix: B is formed only in samples that need it (b_SM
not yet 0, or a constraint active). For a full-row-rank J with m <= 3 rows it comes from the normal equations,
B = I - J^T (J J^T)^-1 J, with the small inverse in closed form (``smgym.resolution.kernels``, the same compiled
code as the batched supervisor's); a rank-deficient or ill-conditioned J, or a weighted resolver, falls back to the
resolver's SVD (eqs. 5-8), so the result is always the resolver's B.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .kernels import COND
from .svd import Resolver


class NullSpace:
    """B for the current task Jacobian, computed on demand. ``update(J)`` each sample, then ``matrix()`` (n, n)
    or ``apply(v)`` (n,) = B v."""

    def __init__(self, resolver: Resolver):
        self.resolver = resolver
        self.n = resolver.n
        self._fast = resolver.Wp is None and resolver.Wq_inv is None
        self._cond = max(COND, resolver.rcond**2)
        self._out = np.empty((1, self.n, self.n))
        self._ok = np.ones(1, dtype=np.bool_)
        self._work = kernels.workspace(1, self.n)
        self._J = None
        self._B = None

    def update(self, J: np.ndarray) -> None:
        """The task Jacobian (m, n) of this sample (kept by reference until the next update)."""
        self._J, self._B = J, None

    @property
    def J(self) -> np.ndarray:
        """The task Jacobian (m, n) of this sample (the supervisor's kernel makes B from it when a sample needs it)."""
        return self._J

    def matrix(self) -> np.ndarray:
        """B (n, n) with J B = 0 (the resolver's projector; a fresh array each sample)."""
        if self._B is None:
            J = self._J
            if self._fast and J.shape[0] <= 3:
                kernels.projectors(J[None], self._cond, self._out, self._ok, self._work)  # the normal equations
                self._B = self._out[0].copy() if self._ok[0] else self.resolver(J).B
            else:
                self._B = self.resolver(J).B
        return self._B

    def apply(self, v: np.ndarray) -> np.ndarray:
        """B v (n,) for a joint vector v (n,)."""
        return np.dot(self.matrix(), v)
