"""One episode of a benchmark cell, as a pure function of its config: what every executor runs.

``run_episode(config)`` builds the environment (its own PyBullet client), the source and the filter from the
config alone, resets with the config's seed, runs to the end and returns the result line: the config, the
``metrics`` (``smgym.metrics.EPISODE_METRICS``, the same on every machine and executor), ``timing``
(``TIMING_METRICS``) and, when the episode raised, ``error`` instead of metrics.
"""

from __future__ import annotations

import time
from functools import lru_cache
from typing import Any

from .. import policies
from ..metrics import play
from .spec import make_kwargs, source_spec


@lru_cache(maxsize=32)
def _weights(path: str, weights: str):
    """A trained policy loaded once per worker process (keyed by its weights' fingerprint too)."""
    import gymnasium as gym

    import smgym  # noqa: F401

    env = gym.make(policies.run_config(path)["config"]["env"], **policies.observation_kwargs(path),
                   backend="kinematic")
    try:
        return policies.load(path, env)
    finally:
        env.close()


def make(config: dict) -> tuple[Any, Any]:
    """The environment (wrapped by ``SafetyFilter`` unless the filter is "none") and the policy of a config."""
    import gymnasium as gym

    import smgym  # noqa: F401  (registers the ids)

    from ..wrappers import SafetyFilter

    src, f = config["source"], config["filter"]
    env = gym.make(config["env"]["id"], **make_kwargs(config))
    if src["source"] == "run":
        policy = _weights(src["path"], src["weights"])
        policies.check_spaces(policy, env, src["path"])
    else:
        policy = policies.load(source_spec(src), env, **src["params"])
    if f["filter"] != "none":
        env = SafetyFilter(env, f["filter"], mode=f["mode"], **f["params"])
    return env, policy


def run_episode(config: dict) -> dict:
    """The result line of one episode config (``Cell.episodes``); never raises for the episode's own errors."""
    start = time.perf_counter()
    line = {"key": config["key"], "config": config}
    env = None
    try:
        env, policy = make(config)
        seed = config["reset_seed"]
        if callable(getattr(policy, "seed", None)):
            policy.seed(seed)  # a stochastic source (UniformRandom) draws its own stream per episode
        metrics = play(env, policy, seed)
        line["metrics"] = metrics.result()
        line["timing"] = {**metrics.timing(), "wall_s": time.perf_counter() - start}
    except Exception as e:  # one failed episode is a result line, not a failed run
        line["error"] = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"
        line["timing"] = {"wall_s": time.perf_counter() - start}
    finally:
        if env is not None:
            env.close()
    return line
