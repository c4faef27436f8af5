"""Directions of the switching action u_SM for the active constraints (Sec. 3.2.2), given L = L_g phi (h, n).

Each law returns the un-normalised direction d. The supervisor applies u_SM = u_plus d / ||d|| (amplitude
||u_SM||_2 = u_plus, condition (v) of Sec. 6.2.3), so the sliding condition becomes
u_plus > ||d|| sum(max(L_f phi, 0)) / mu: eq. (37) with mu = eig_min(L L^T) for the transpose law and
eq. (34) with mu = 1 for the other two.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def transpose(L: np.ndarray) -> np.ndarray:
    """eq. (36): d = -L^T 1_h. No inverse; its bound (37) divides by eig_min(L L^T)."""
    return -L[0] if L.shape[0] == 1 else -L.sum(axis=0)



def pinv(L: np.ndarray, rcond: float = 1e-9) -> np.ndarray:
    """eq. (35): d = -L^+ 1_h (least squares of L d = -1_h)."""
    U, s, Vt = np.linalg.svd(L, full_matrices=False)
    keep = s > rcond * s[0] if s[0] > 0 else np.zeros_like(s, dtype=bool)
    return -(Vt[keep].T / s[keep]) @ U[:, keep].sum(axis=0)



class MinNormQP:
    """eq. (25): d = argmin ||d||^2 subject to L d <= -1_h, solved by daqp; falls back to eq. (35).

    daqp is imported here, when the qp law is first made, not with the module: the other laws need numpy only.

    Attributes:
        fell_back: whether the last call fell back to eq. (35) (the QP was infeasible or failed).
    """

    def __init__(self) -> None:
        try:
            import daqp
        except ImportError:  # pragma: no cover - daqp is a declared dependency
            raise ImportError("the qp law (eq. 25) needs daqp (pip install daqp)") from None
        self._solve = daqp.solve
        self.fell_back = False

    def __call__(self, L: np.ndarray) -> np.ndarray:
        n = L.shape[1]
        h = L.shape[0]
        A = np.ascontiguousarray(L)
        upper = np.full(h, -1.0)
        lower = np.full(h, -1e30)
        sense = np.zeros(h, dtype=np.intc)
        d, _, flag, _ = self._solve(np.eye(n), np.zeros(n), A, upper, lower, sense)
        self.fell_back = flag < 1  # infeasible (dependent, conflicting rows) or failed: least squares instead
        return pinv(L) if self.fell_back else np.asarray(d)


def make_law(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """The direction function of law ``name`` ("transpose", "pinv" or "qp")."""
    if name == "transpose":
        return transpose
    if name == "pinv":
        return pinv
    if name == "qp":
        return MinNormQP()
    raise ValueError(f"unknown law {name!r}; valid laws are ['transpose', 'pinv', 'qp']")
