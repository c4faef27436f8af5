"""The QP law of eq. (25) for the active constraints (Sec. 3.2.2), given L = L_g phi (h, n).

The transpose (eq. 36) and pinv (eq. 35) laws are compiled with the supervisor's sample (``smgym.supervisor.kernels``);
eq. (25) is a small QP, solved by daqp once per robot that needs it, between the kernel's two parts. Each law gives
the un-normalised direction d; the supervisor applies u_SM = u_plus d / ||d|| (amplitude ||u_SM||_2 = u_plus,
condition (v) of Sec. 6.2.3), so the sliding condition becomes u_plus > ||d|| sum(max(L_f phi, 0)) / mu: eq. (37)
with mu = eig_min(L L^T) for the transpose law and eq. (34) with mu = 1 for the other two.
"""

from __future__ import annotations

import numpy as np


class MinNormQP:
    """eq. (25): d = argmin ||d||^2 subject to L d <= -1_h, solved by daqp; None when infeasible (the supervisor then
    takes eq. (35)).

    daqp is imported here, when the qp law is first made, not with the module: the other laws need numpy only.
    """

    def __init__(self) -> None:
        try:
            import daqp
        except ImportError:  # pragma: no cover - daqp is a declared dependency
            raise ImportError("the qp law (eq. 25) needs daqp (pip install daqp)") from None
        self._solve = daqp.solve

    def __call__(self, L: np.ndarray) -> np.ndarray | None:
        """The direction d (n,) for L (h, n), or None when the QP is infeasible (dependent, conflicting rows) or
        failed."""
        n = L.shape[1]
        h = L.shape[0]
        A = np.ascontiguousarray(L)
        upper = np.full(h, -1.0)
        lower = np.full(h, -1e30)
        sense = np.zeros(h, dtype=np.intc)
        d, _, flag, _ = self._solve(np.eye(n), np.zeros(n), A, upper, lower, sense)
        return None if flag < 1 else np.asarray(d)
