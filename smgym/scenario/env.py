"""The ``[env]`` table: how a Gymnasium environment runs the scenario (agent steps in control periods, the reset
noise in rad, the success tolerance in m)."""

from __future__ import annotations

from dataclasses import dataclass

from .reader import Reader

#: what each key of [env] means: (unit, meaning); the manual's reference shows it
KEYS = {"env": {
    "frame_skip": ("periods", "control periods per agent step"),
    "q0_noise": ("rad", "uniform noise added to q0 at each reset"),
    "success_tolerance": ("m", "reach: the goal counts as reached within this distance"),
}}


@dataclass(frozen=True)
class EnvSpec:
    """The ``[env]`` table: how a Gymnasium environment runs the scenario.

    frame_skip: control steps (of Ts) per agent step. q0_noise: half-width (rad) of a uniform perturbation
    of q0 at reset (0: start at q0). success_tolerance: goal distance (m) that counts as reached.
    """

    frame_skip: int = 1
    q0_noise: float = 0.0
    success_tolerance: float = 0.02


def read_env(r: Reader) -> EnvSpec:
    fs = r.num("frame_skip", 1, ge=1, integer=True)
    noise = r.num("q0_noise", 0.0, ge=0)
    tol = r.num("success_tolerance", 0.02, gt=0)
    r.done()
    return EnvSpec(int(fs), noise, tol)
