"""Record the (state, command) sequence a filter sees in an environment, then replay it through other filters.

The recording is ``smgym.filters.Recording(keep_states=True)``. Replaying the same recorded inputs makes filter
timings like for like: every filter gets the same states, constraints and commands, call by call.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from smgym import stress
from smgym.filters import ArmState, Filter


def record(env_id: str, filt: Filter, source: str, periods: int, seed: int = 0,
           backend: str = "kinematic", env_kwargs: dict | None = None) -> list[tuple[ArmState, np.ndarray]]:
    """``periods`` control periods of ``source`` (a name in ``smgym.sources.SOURCES``) on ``env_id`` under
    ``filt``, resetting at episode ends (``smgym.stress.run``; ``env_kwargs`` go to ``gym.make``)."""
    return stress.run(env_id, source, filt, periods=periods, seed=seed, backend=backend, env_kwargs=env_kwargs,
                      keep_states=True).states[:periods]


#: the two workloads of the filter timings: mode -> the source that drives it
WORKLOADS = {"task": "pseudo-inverse", "joint": "random"}


def cells(only: str | None = None):
    """(env id, its scenario, mode, source) for every environment id (or ``only`` that one) and workload."""
    import gymnasium as gym

    from smgym.envs import ENV_IDS

    for env_id in ENV_IDS:
        if only and env_id != only:
            continue
        sc = gym.make(env_id, backend="kinematic").unwrapped.scenario
        for mode, source in WORKLOADS.items():
            yield env_id, sc, mode, source


def time_calls(filt: Filter, seen: list, repeat: int,
               engaged: Callable[[Filter], bool] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-call median ns over ``repeat`` passes of ``seen`` (the filter reset before each), and per call
    whether ``engaged(filt)`` held after it (all False without a predicate)."""
    perf = time.perf_counter_ns
    out = np.empty((repeat, len(seen)))
    flags = np.zeros(len(seen), dtype=bool)
    for r in range(repeat):
        filt.reset()
        for k, (st, cmd) in enumerate(seen):
            t0 = perf()
            filt(st, cmd)
            out[r, k] = perf() - t0
            if engaged is not None:
                flags[k] = engaged(filt)
    return np.median(out, axis=0), flags
