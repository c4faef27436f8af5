"""Redundancy resolution from the SVD of the task Jacobian (eqs. 5-8).

q_dot = J^+ p_dot_d + B b (eq. 6). ``B`` here is the null-space *projector* B = I - V_r V_r^T (n, n), not
the paper's [V~ O] basis. Both span the same null space and give nabla sigma^T B the same singular values, so
the transversality test (eq. 44) and the chattering bound (eq. 50) are unchanged. The projector does not
depend on the basis LAPACK returns: a sign flip (or any rotation) of the null-space singular vectors from one
step to the next leaves it unchanged, so the supervisor's filter state b_SM (joint coordinates) cannot jump.
"""

from __future__ import annotations

import numpy as np

from .._checks import finite_array, nonnegative, positive
from . import kernels


class Resolution:
    """Result of one resolution.

    Attributes:
        pinv: J^+ (n, m), or its weighted / damped variant (eqs. 7, 8).
        B: null-space map (n, n) with J B = 0.
        rank: numerical rank r of J (or of the weighted J).
        singular_values: singular values of J (or of the weighted J), shape (min(m, n),), decreasing.
    """

    __slots__ = ("pinv", "B", "rank", "singular_values")

    def __init__(self, pinv: np.ndarray, B: np.ndarray, rank: int, singular_values: np.ndarray):
        self.pinv = pinv
        self.B = B
        self.rank = rank
        self.singular_values = singular_values


class Resolver:
    """SVD-based resolution for an (m, n) task Jacobian.

    Args:
        n: number of joints.
        rcond: singular values below ``rcond * s_max`` count as zero (footnote 1).
        damping: rho of the damped least-squares inverse (eq. 8); 0 for the plain pseudo-inverse. The damped
            system [J; rho I] has no null space, so B stays the null-space map of the undamped J: the
            supervisor keeps its freedom and B b still leaves the task untouched.
        Wp: task weighting (m, m) of eq. (7), or None.
        Wq: joint weighting (n, n) of eq. (7) (e.g. the inertia matrix), or None.
    """

    def __init__(self, n: int, rcond: float = 1e-6, damping: float = 0.0, Wp=None, Wq=None):
        self.n = int(n)
        self.rcond = positive("rcond", rcond)
        self.damping = nonnegative("damping", damping)
        self.Wp = None if Wp is None else finite_array("Wp", Wp, (None, None))
        if self.Wp is not None and self.Wp.shape[0] != self.Wp.shape[1]:
            raise ValueError(f"Wp must be square, got shape {self.Wp.shape}")
        if Wq is None:
            self.Wq_inv = None
        else:
            Wq = finite_array("Wq", Wq, (self.n, self.n))
            try:
                self.Wq_inv = np.linalg.inv(Wq)
            except np.linalg.LinAlgError:
                raise ValueError("Wq must be invertible") from None
        self._eye = np.eye(self.n)
        self._plain = self.Wp is None and self.Wq_inv is None and self.damping == 0.0
        self._cond = max(kernels.COND, self.rcond**2)
        self._pinv, self._ok, self._work = np.empty((1, self.n, 3)), np.ones(1, dtype=np.bool_), kernels.workspace(1, n)

    def pinv(self, J: np.ndarray) -> np.ndarray:
        """J^+ (n, m) of ``J`` (m, n), the ``pinv`` of ``self(J)``: for a plain resolver (no weights, no damping) and a
        well-conditioned J of m <= 3 rows from the normal equations, J^T (J J^T)^-1 (compiled,
        ``smgym.resolution.kernels``; the same matrix to round-off), else from the SVD."""
        if self._plain and J.ndim == 2 and J.shape[0] <= 3 and J.shape[1] == self.n:
            m = J.shape[0]
            out = self._pinv[:, :, :m]
            kernels.pseudo_inverses(np.ascontiguousarray(J, dtype=float)[None], self._cond, out, self._ok, self._work)
            if self._ok[0]:
                return out[0].copy()
        return self(J).pinv

    def __call__(self, J: np.ndarray) -> Resolution:
        """Resolve the task Jacobian ``J`` (m, n)."""
        if J.ndim != 2 or J.shape[1] != self.n:
            raise ValueError(f"J must have shape (m, {self.n}), got {J.shape}")
        Jw = J
        if self.Wp is not None:
            Jw = self.Wp @ Jw
        if self.Wq_inv is not None:
            Jw = Jw @ self.Wq_inv  # eq. (7): J_bar = Wp J Wq^-1
        U, s, Vt = np.linalg.svd(Jw, full_matrices=False)  # eq. (5)
        sv = s.tolist()
        cut = self.rcond * sv[0] if sv and sv[0] > 0.0 else np.inf
        r = sum(1 for x in sv if x > cut)  # footnote 1: the numerical rank
        Vr = Vt[:r] if r < len(sv) else Vt
        if self.damping > 0.0:
            pinv = (Vt.T * (s / (s * s + self.damping**2))) @ U.T  # eq. (8) through the SVD
        else:
            pinv = (Vr.T / s[:r]) @ U[:, :r].T  # eq. (6)
        B = self._eye - Vr.T @ Vr
        if self.Wp is not None:
            pinv = pinv @ self.Wp
        if self.Wq_inv is not None:
            pinv = self.Wq_inv @ pinv
            B = self.Wq_inv @ B
        return Resolution(pinv, B, r, s)
