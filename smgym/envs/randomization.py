"""Faults and actuation sizes as a number (the same for every episode) or a range drawn per robot and per episode:
domain randomisation for training a policy that transfers (``gym.make(..., action_delay=(0, 3))``,
``gym.make_vec(..., acceleration_scale=(0.5, 1.0))``).

Each size is drawn at every reset of a robot from that robot's own generator, after the episode's own draws (q0, the
obstacles' paths, the goal), uniformly in its range (an integer range for ``action_delay``, inclusive):

- ``acceleration_scale`` (> 0): the joints' acceleration limits of the velocity interface are the scenario's times
  this (``actuation="limited"`` only); the filters keep the nominal limits, as a filter on a real arm would;
- ``action_delay`` (control periods), ``joint_noise`` (rad), ``velocity_noise`` (rad/s), ``command_dropout``
  (probability): the faults of ``smgym.envs.faults``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .faults import FaultSpec, check_delay, check_probability, check_std

SIZES = ("acceleration_scale", "action_delay", "joint_noise", "velocity_noise", "command_dropout")


def _scale(name: str, v) -> float:
    if not isinstance(v, (int, float, np.number)) or isinstance(v, bool) or not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return float(v)


_CHECKS = {"acceleration_scale": _scale, "action_delay": check_delay, "joint_noise": check_std,
           "velocity_noise": check_std, "command_dropout": check_probability}


class Sizes:
    """The sizes of ``SIZES`` given as numbers or (low, high) ranges; bad values and ranges are a ValueError naming
    the keyword.

    Attributes:
        fixed: the sizes as numbers (a range's low end in its place), a ``FaultSpec`` and ``acceleration_scale``.
        ranges: name -> (low, high) of the randomised ones.
    """

    def __init__(self, values: Mapping[str, object]):
        self.ranges: dict[str, tuple] = {}
        fixed = {}
        for name in SIZES:
            v = values.get(name, 1.0 if name == "acceleration_scale" else 0)
            if isinstance(v, (tuple, list, np.ndarray)):
                if len(v) != 2:
                    raise ValueError(f"{name} must be a number or a (low, high) range, got {v!r}")
                lo, hi = (_CHECKS[name](f"{name} range's low", v[0]), _CHECKS[name](f"{name} range's high", v[1]))
                if lo > hi:
                    raise ValueError(f"{name} range ({v[0]!r}, {v[1]!r}): low must not exceed high")
                self.ranges[name] = (lo, hi)
                fixed[name] = lo
            else:
                fixed[name] = _CHECKS[name](name, v)
        self.acceleration_scale = fixed.pop("acceleration_scale")
        self.spec = FaultSpec(**fixed)

    @property
    def faulty(self) -> bool:
        """Some fault may be non-zero in some episode."""
        return self.spec.any or any(name != "acceleration_scale" for name in self.ranges)

    @property
    def max_delay(self) -> int:
        return int(self.ranges["action_delay"][1]) if "action_delay" in self.ranges else self.spec.action_delay

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """One episode's randomised sizes from ``rng`` (name -> value), in ``SIZES`` order."""
        out = {}
        for name in SIZES:
            if name in self.ranges:
                lo, hi = self.ranges[name]
                out[name] = int(rng.integers(lo, hi + 1)) if name == "action_delay" else float(rng.uniform(lo, hi))
        return out
