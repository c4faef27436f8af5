"""Known trajectories of moving constraints (Sec. 4.6): a displacement d(t) and its velocity, per row.

d(t) = v t + A (sin(w t + phi) - sin(phi)), so d(0) = 0 and the geometry starts where the scenario puts it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .base import rows


class Motion:
    """Displacements of k constraint anchors (a sphere's centre, a point of a plane).

    Args:
        velocity: constant velocity v (m/s), (3,) or (k, 3).
        amplitude: oscillation amplitude A (m), (3,) or (k, 3).
        omega: angular frequency w (rad/s), scalar or (k,).
        phase: phase phi (rad), scalar or (k,).
    """

    def __init__(self, velocity=(0.0, 0.0, 0.0), amplitude=(0.0, 0.0, 0.0), omega=0.0, phase=0.0, count: int = 1):
        self.velocity = rows("motion velocity", velocity, count, 3)
        self.amplitude = rows("motion amplitude", amplitude, count, 3)
        self.omega = rows("motion omega", omega, count)
        self.phase = rows("motion phase", phase, count)
        self.moving = bool(np.any(self.velocity) or np.any(self.amplitude * self.omega[:, None]))

    def at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Displacement (k, 3) m and velocity (k, 3) m/s at time ``t`` (s); for B times ``t`` (B,), (B, k, 3) each."""
        t = np.asarray(t, dtype=float)[..., None]
        arg = self.omega * t + self.phase
        d = self.velocity * t[..., None] + self.amplitude * (np.sin(arg) - np.sin(self.phase))[..., None]
        v = self.velocity + self.amplitude * (self.omega * np.cos(arg))[..., None]
        return d, v

    @staticmethod
    def static(count: int) -> Motion:
        return Motion(count=count)

    @staticmethod
    def concat(items: Sequence[Motion]) -> Motion:
        m = Motion(count=0)
        m.velocity = np.concatenate([i.velocity for i in items])
        m.amplitude = np.concatenate([i.amplitude for i in items])
        m.omega = np.concatenate([i.omega for i in items])
        m.phase = np.concatenate([i.phase for i in items])
        m.moving = any(i.moving for i in items)
        return m
