"""The ``[simulation]`` table: the control period Ts (s), the initial configuration q0 (rad, or m for a prismatic
joint), the paper's e_p(0) ``ep0`` (m, checked against q0 within ``ep0_tolerance``) and the run's length t_max (s)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .reader import Reader

#: what each key of [simulation] means: (unit, meaning); the manual's reference shows it
KEYS = {"simulation": {
    "Ts": ("s", "the control period"),
    "q0": ("rad (m prismatic)", "the initial configuration (n,)"),
    "ep0": ("m", "the paper's e_p(0) = p_ref(0) - p(q0), checked against q0"),
    "ep0_tolerance": ("m", "how far p_ref(0) - p(q0) may be from ep0"),
    "t_max": ("s", "the run's length (an environment's time limit)"),
}}


class Simulation(NamedTuple):
    Ts: float
    q0: np.ndarray
    ep0: np.ndarray | None
    ep0_tolerance: float
    t_max: float


def read_simulation(r: Reader, n: int, m: int) -> Simulation:
    """[simulation] of a robot with ``n`` joints and a task of ``m`` coordinates."""
    Ts = r.num("Ts", gt=0)
    q0 = r.vec("q0", n)
    ep0 = r.vec("ep0", m, default=None)
    ep0_tol = r.num("ep0_tolerance", 1e-3, gt=0)
    t_max = r.num("t_max", gt=0)
    if t_max < Ts:
        raise r.err("t_max", f"must be at least one period (simulation.Ts = {Ts:g} s), got {t_max:g}")
    r.done()
    return Simulation(Ts, q0, ep0, ep0_tol, t_max)
