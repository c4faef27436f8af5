"""``GoalConditioned``: a reach environment's observation as goal-conditioned agents (SB3's ``HerReplayBuffer``,
panda-gym) expect it, and its reward recomputable from the goals.

``gym.make("smgym/Panda-Reach-v0", goal_conditioned=True, reward_type="sparse", success_tolerance=0.05)``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

REWARD_TYPES = ("dense", "sparse")
#: parts of the flat observation that describe the goal, not the arm (they move to ``desired_goal``)
GOAL_PARTS = ("target", "target_vel")


class GoalConditioned(gym.Wrapper):
    """A Dict observation ``{"observation", "achieved_goal", "desired_goal"}`` and ``compute_reward``.

    Args:
        env: an smgym reach environment (its task draws goals; ValueError for a tracking task).
        reward_type: "dense", -||achieved - desired|| (m), the environment's own reward; or "sparse", -1 until the
            goal is within the scenario's ``success_tolerance`` (m), then 0.

    ``observation`` is the flat observation without the goal's parts (``target``, ``target_vel``): what the arm and
    its constraints are (q, q_dot, position, sigma, moving obstacles), so that relabelling the goal (HER) leaves it
    valid. ``achieved_goal`` is the task point's position (m,), ``desired_goal`` the goal (m,), both float32 as
    observed. Termination (the goal reached), truncation and ``info`` are the environment's.
    """

    def __init__(self, env: gym.Env, reward_type: str = "dense"):
        super().__init__(env)
        base = env.unwrapped
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"unknown reward_type {reward_type!r}; valid ones are {list(REWARD_TYPES)}")
        if base.task.kind != "reach":
            raise ValueError(f"goal_conditioned needs a reach task (goals drawn at reset); {base.scenario.name} is "
                             f"a {base.task.kind} task")
        self.reward_type = reward_type
        self.tolerance = float(base.scenario.env.success_tolerance)
        layout, flat = base.observation_layout, base.observation_space
        goal = np.zeros(flat.shape[0], dtype=bool)
        for part in GOAL_PARTS:
            goal[layout[part]] = True
        self._keep = np.flatnonzero(~goal)
        self._achieved, self._desired = layout["position"], layout["target"]
        box = lambda sl: gym.spaces.Box(flat.low[sl], flat.high[sl], dtype=np.float32)  # noqa: E731
        self.observation_space = gym.spaces.Dict({
            "observation": box(self._keep),
            "achieved_goal": box(self._achieved),
            "desired_goal": box(self._desired),
        })

    def observation(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """The Dict form of one flat observation."""
        return {"observation": obs[self._keep], "achieved_goal": obs[self._achieved].copy(),
                "desired_goal": obs[self._desired].copy()}

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return self.observation(obs), info

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        o = self.observation(obs)
        reward = float(self.compute_reward(o["achieved_goal"], o["desired_goal"], info))
        return o, reward, terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """The reward of goals (..., m) -> (...), float32: what ``step`` returns, for any relabelled goal."""
        d = np.linalg.norm(np.asarray(achieved_goal, dtype=np.float64) - np.asarray(desired_goal, dtype=np.float64),
                           axis=-1)
        r = -d if self.reward_type == "dense" else -(d > self.tolerance).astype(np.float64)
        return r.astype(np.float32)
