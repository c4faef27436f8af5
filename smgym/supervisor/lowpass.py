"""The first-order filter of eq. (40), discretised by Euler: x <- x + Ts alpha (u - x)."""

from __future__ import annotations

import numpy as np

from .._checks import positive
from .params import check_filter


class LowPass:
    """x_dot = -alpha x + alpha u (eq. 40) for a vector state of ``size`` entries (0 = scalar).

    Args:
        alpha: cutoff (rad/s); Ts * alpha must be < 1 (Sec. 5.1.4).
        Ts: sampling period (s).
        initial: initial state.
    """

    def __init__(self, alpha: float, Ts: float, size: int = 0, initial: float = 0.0):
        self.alpha = positive("alpha", alpha)
        self.Ts = positive("Ts", Ts)
        check_filter("alpha", self.alpha, self.Ts)
        self.gain = self.Ts * self.alpha
        self.initial = float(initial)
        self.size = size
        self.reset()

    def reset(self) -> None:
        self.x = np.full(self.size, self.initial) if self.size else self.initial
        self.peak = abs(self.initial)  # an upper bound on max |x|

    def update(self, u) -> None:
        """One sample with input ``u`` (in place for vectors)."""
        self.x += self.gain * (u - self.x)
        self.peak = np.inf

    def decay(self, floor: float = 0.0) -> None:
        """One sample with input 0. Once max |x| is surely below ``floor``, x is set to exactly 0."""
        if self.peak == 0.0:
            return
        self.x *= 1.0 - self.gain
        if self.peak == np.inf:
            self.peak = float(np.abs(self.x).max()) if self.size else abs(self.x)
        else:
            self.peak *= 1.0 - self.gain
        if 0.0 < self.peak < floor:
            self.x *= 0.0
            self.peak = 0.0
