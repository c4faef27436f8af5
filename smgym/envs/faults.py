"""Faults that real arms have, injected between B arms and their filter, one control period at a time.

- ``joint_noise`` (rad) and ``velocity_noise`` (rad/s): standard deviations of white Gaussian encoder noise on the
  q and q_dot the filter sees (the arm itself, the cost and the observation keep the true values); the filter sees
  the constraint values at the reading to first order in the noise (sigma + nabla sigma delta_q; its gradients and
  the task Jacobian at the true q: the error is second order, 1e-6 to 5e-5 on Iiwa-Track at 1 mrad,
  tests/test_faults.py; only the joint ranges' kink at mid range, sigma = -1, is first order);
- ``action_delay`` (control periods): the motors receive the filter's output that many periods late (zero velocity
  until the first output arrives);
- ``command_dropout`` (probability in [0, 1)): a period's output is lost and the motors hold the last one they got.

Each robot draws its faults from its own generator (the environment's ``np_random``, or robot b's in a vector
environment), in blocks of ``BLOCK`` periods, so a seeded reset replays the same faults and robot b of a vector
environment sees the faults of a scalar one seeded like it. Each robot may have its own sizes (domain randomisation:
``Faults.resize``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control import kernels
from ..jit import PARALLEL

FAULT_KWARGS = ("action_delay", "joint_noise", "velocity_noise", "command_dropout")
BLOCK = 256  # periods of noise and dropout draws a robot takes from its generator at a time


def check_delay(name: str, d) -> int:
    """A whole number of control periods >= 0, or ValueError naming ``name``."""
    if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 0:
        raise ValueError(f"{name} must be a whole number of control periods >= 0, got {d!r}")
    return int(d)


def check_std(name: str, v) -> float:
    """A finite standard deviation >= 0, or ValueError naming ``name``."""
    if not isinstance(v, (int, float, np.number)) or isinstance(v, bool) or not math.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite standard deviation >= 0, got {v!r}")
    return float(v)


def check_probability(name: str, p) -> float:
    """A probability in [0, 1), or ValueError naming ``name``."""
    if not isinstance(p, (int, float, np.number)) or isinstance(p, bool) or not (0.0 <= p < 1.0):
        raise ValueError(f"{name} must be a probability in [0, 1), got {p!r}")
    return float(p)


@dataclass(frozen=True)
class FaultSpec:
    """The faults' sizes (see the module docstring); all zero is a healthy arm."""

    action_delay: int = 0
    joint_noise: float = 0.0
    velocity_noise: float = 0.0
    command_dropout: float = 0.0

    def __post_init__(self) -> None:
        check_delay("action_delay", self.action_delay)
        check_std("joint_noise", self.joint_noise)
        check_std("velocity_noise", self.velocity_noise)
        check_probability("command_dropout", self.command_dropout)

    @property
    def sensing(self) -> bool:
        return self.joint_noise > 0.0 or self.velocity_noise > 0.0

    @property
    def any(self) -> bool:
        return self.sensing or self.action_delay > 0 or self.command_dropout > 0.0


class Faults:
    """The faults of B n-joint arms, each with its own sizes (``spec``'s, until ``resize``) and generator.

    Args:
        spec: the sizes every robot starts with.
        n: joints; robots: B.
        max_delay: the longest action delay any robot may get (periods; default the spec's).

    Attributes (B,): ``delay``, ``joint_noise``, ``velocity_noise``, ``dropout`` (the sizes), ``dropped`` (periods
    since each robot's reset whose output was lost).
    """

    def __init__(self, spec: FaultSpec, n: int, robots: int = 1, *, max_delay: int | None = None):
        self.spec, self.n, self.B = spec, int(n), int(robots)
        B = self.B
        self.delay = np.full(B, spec.action_delay, dtype=np.int64)
        self.joint_noise, self.velocity_noise = np.full(B, spec.joint_noise), np.full(B, spec.velocity_noise)
        self.dropout = np.full(B, spec.command_dropout)
        self.max_delay = spec.action_delay if max_delay is None else max(int(max_delay), spec.action_delay)
        self.dropped = np.zeros(B, dtype=np.int64)
        self._rngs: list = [None] * B
        self._normal = np.zeros((B, BLOCK, 2 * self.n), dtype=np.float32)  # standard normals: q noise, q_dot noise
        self._uniform = np.zeros((B, BLOCK))
        self._next = np.full(B, BLOCK, dtype=np.int64)  # next unused normals per robot (BLOCK: draw a new block)
        self._next_u = np.full(B, BLOCK, dtype=np.int64)  # the same for the uniforms
        self._held = np.zeros((B, self.n))
        self._queue = np.zeros((B, self.max_delay + 1, self.n))  # a ring of the last max_delay + 1 outputs
        self._sent = np.zeros(B, dtype=np.int64)  # outputs sent since the reset

    @property
    def sensing(self) -> bool:
        return bool((self.joint_noise > 0.0).any() or (self.velocity_noise > 0.0).any())

    def resize(self, mask: np.ndarray, *, delay=None, joint_noise=None, velocity_noise=None, dropout=None) -> None:
        """New sizes (B,) for the robots ``mask`` (B,) bool (each keyword, when given, an array (B,) of which those
        robots' entries are taken): a delay beyond ``max_delay`` is a ValueError."""
        if delay is not None:
            d = np.asarray(delay)[mask]
            if d.size and d.max() > self.max_delay:
                raise ValueError(f"action delay {int(d.max())} exceeds the {self.max_delay} periods allowed")
            self.delay[mask] = d
        for name, value in (("joint_noise", joint_noise), ("velocity_noise", velocity_noise), ("dropout", dropout)):
            if value is not None:
                getattr(self, name)[mask] = np.asarray(value)[mask]

    def reset(self, mask: np.ndarray | None, rngs) -> None:
        """Robots ``mask`` (B,) bool (default all) start again: no outputs queued or held, each drawing from its
        generator ``rngs[b]``."""
        m = np.ones(self.B, dtype=bool) if mask is None else mask
        for b in np.flatnonzero(m):
            self._rngs[b] = rngs[b]
        self._next[m] = self._next_u[m] = BLOCK
        self._held[m] = 0.0
        self._queue[m] = 0.0
        self._sent[m] = 0
        self.dropped[m] = 0

    def _refill(self, running: np.ndarray, normals: bool) -> None:
        """The running robots whose block of draws is used up draw a new one from their generators: BLOCK periods of
        standard normals (q noise, then q_dot noise; ``normals``; single precision: noise needs no more, and they draw
        twice as fast) or of uniforms (dropout)."""
        used = self._next if normals else self._next_u
        for b in np.flatnonzero(running & (used >= BLOCK)):
            if normals:
                self._normal[b] = self._rngs[b].standard_normal((BLOCK, 2 * self.n), dtype=np.float32)
            else:
                self._uniform[b] = self._rngs[b].random(BLOCK)
            used[b] = 0

    def sense(self, q: np.ndarray, qdot: np.ndarray, sigma: np.ndarray, grad: np.ndarray,
              running: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the encoders report for the true q (B, n) rad and q_dot (B, n) rad/s of the robots ``running`` (B,)
        bool, and the constraints sigma (B, N) at that reading to first order from their gradients grad (B, N, n):
        new arrays (compiled, ``smgym.control.kernels.sense``)."""
        self._refill(running, normals=True)
        qs, qds, ss = np.empty_like(q), np.empty_like(qdot), np.empty_like(sigma)
        run = kernels.sense_parallel if self.B >= PARALLEL else kernels.sense
        run(q, qdot, sigma, grad, running, self._normal, self._next, self.joint_noise, self.velocity_noise, qs, qds, ss)
        return qs, qds, ss

    def transmit(self, qdot: np.ndarray, running: np.ndarray) -> np.ndarray:
        """The velocities (B, n) rad/s the motors receive this period when the filter sends ``qdot`` (B, n) (the
        robots not ``running`` keep their queues; compiled, ``smgym.control.kernels.transmit``)."""
        if (self.dropout > 0.0).any():
            self._refill(running, normals=False)
        out = np.empty((self.B, self.n))
        run = kernels.transmit_parallel if self.B >= PARALLEL else kernels.transmit
        run(np.asarray(qdot, dtype=float), running, self._uniform, self._next_u, self.dropout, self._held, self._queue,
            self._sent, self.delay, self.dropped, out)
        return out
