"""Gymnasium environments: the scenarios of ``envs/`` registered as ``smgym/...`` ids.

``import smgym`` registers them, so ``gym.make("smgym/Iiwa-Track-v0")`` works after it, and
``gym.make("smgym:smgym/Iiwa-Track-v0")`` works without it. Every id takes ``backend=`` and scenario
overrides as keyword arguments (see ``ArmEnv``). ``gym.make_vec(id, num_envs=N)`` steps N arms as arrays on the
kinematic backend (``ArmVectorEnv``; on PyBullet, Gymnasium's ``AsyncVectorEnv``).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import gymnasium as gym

#: id -> scenario name (a file in envs/scenarios/)
ENV_IDS = {
    "smgym/Planar6R-Track-v0": "paper-6r",
    "smgym/Puma560-Track-v0": "paper-puma560",
    "smgym/Iiwa-Track-v0": "iiwa-track-capsules",  # the points version: scenario="iiwa-track"
    "smgym/Planar6R-Reach-v0": "planar6r-reach",
    "smgym/Panda-Reach-v0": "panda-reach",
    "smgym/Iiwa-Shelf-v0": "iiwa-shelf",
    "smgym/Panda-MovingObstacle-v0": "panda-moving-obstacle",
}


def register() -> None:
    """Register every id with Gymnasium (idempotent)."""
    for env_id, scenario in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point="smgym.envs:make_arm_env",
                         vector_entry_point="smgym.envs.entry:make_vector", kwargs={"scenario": scenario})


#: what ``goal_conditioned=True`` changes besides the observation, unless given: the agent acts at 25 Hz (40 control
#: periods of 1 ms) for 2 s (50 agent steps), where the reach scenarios' defaults (50 Hz, 5 s: 250 steps) suit the
#: hand-written sources and the benchmarks. Learning agents fail on those (baselines/README.md, "Why the reach tasks
#: did not learn"): the goal lies 1-2 discount horizons of gamma = 0.95 away, and random exploration hardly moves.
GOAL_CONDITIONED_DEFAULTS = {"frame_skip": 40, "t_max": 2.0}


def make_arm_env(*args: Any, goal_conditioned: bool = False, reward_type: str = "dense", **kwargs: Any) -> gym.Env:
    """The entry point of every id: an ``ArmEnv``, or with ``goal_conditioned=True`` (reach tasks) the same wrapped
    in ``smgym.wrappers.GoalConditioned(reward_type=...)``: a Dict observation and ``compute_reward`` for HER, with
    the agent's rate and episode length of ``GOAL_CONDITIONED_DEFAULTS`` unless ``frame_skip`` / ``t_max`` are
    given."""
    from .arm_env import ArmEnv

    if goal_conditioned:
        from ..wrappers.goal import GoalConditioned

        for key, value in GOAL_CONDITIONED_DEFAULTS.items():
            kwargs.setdefault(key, value)
        return GoalConditioned(ArmEnv(*args, **kwargs), reward_type)
    env = ArmEnv(*args, **kwargs)
    if reward_type != "dense":
        env.close()
        raise ValueError(f"reward_type={reward_type!r} needs goal_conditioned=True (the flat observation's reward is "
                         "dense)")
    return env


make_arm_env.metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}  # ArmEnv's, for gym.make


@lru_cache(maxsize=64)
def task_kind(env_id: str, scenario: str | None = None) -> str:
    """``"reach"`` or ``"track"``: the task of an id (its registered scenario, or ``scenario`` when given as a
    ``gym.make`` keyword), without building the env. ValueError naming an unknown id."""
    from ..control.tasks import task_kind as kind_of
    from ..scenario import load

    if scenario is None:
        if env_id not in ENV_IDS:
            raise ValueError(_unknown(env_id))
        scenario = ENV_IDS[env_id]
    return kind_of(load(scenario))


def _unknown(env_id: str) -> str:
    return f"unknown smgym environment {env_id!r}; valid ids are {list(ENV_IDS)}"


def make(env_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make`` for smgym ids, with an error that lists the valid ids."""
    if env_id not in ENV_IDS:
        raise gym.error.NameNotFound(_unknown(env_id))
    return gym.make(env_id, **kwargs)


register()

__all__ = ["ENV_IDS", "GOAL_CONDITIONED_DEFAULTS", "make", "make_arm_env", "register", "task_kind"]
