"""``SB3VecEnv``: the vector environment as stable-baselines3's ``VecEnv``, so PPO and SAC train on N arms stepped as
arrays without one process or one Python env per arm.

SB3's contract differs from Gymnasium 1.x's vector API in three ways, handled here: ``reset()`` returns the
observations only (seeds and options come from ``seed()`` / ``set_options()``); an episode that ends is reset in the
same step, its last observation in ``infos[i]["terminal_observation"]`` (Gymnasium's "SameStep" autoreset); and
``infos`` is a list of one dict per robot, with ``"TimeLimit.truncated"`` for time-outs. Wrap it in SB3's
``VecMonitor`` for episode statistics.

    env = VecMonitor(SB3VecEnv("smgym/Panda-Reach-v0", 32, filter="sliding-mode"))
    PPO("MlpPolicy", env).learn(100_000)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .arms import INFO_KEYS as ARM_INFO_KEYS
from .vector_env import ArmVectorEnv

#: the per-robot info keys handed to SB3: the environments' (``smgym.envs.arms.INFO_KEYS``) but the filter's
#: diagnostics
INFO_KEYS = tuple(k for k in ARM_INFO_KEYS if k != "filter") + ("is_success",)


class SB3VecEnv(VecEnv):
    """An smgym id (or an ``ArmVectorEnv``) as an SB3 ``VecEnv`` of ``num_envs`` robots.

    Args:
        env: an smgym id ("smgym/Panda-Reach-v0"), or an ``ArmVectorEnv`` made with ``autoreset_mode="SameStep"``.
        num_envs: robots, when ``env`` is an id.
        **kwargs: the id's keywords (filter, filter_params, frame_skip, scenario overrides), when ``env`` is an id.
    """

    def __init__(self, env: str | ArmVectorEnv, num_envs: int = 1, **kwargs: Any):
        if isinstance(env, str):
            env = gym.make_vec(env, num_envs=num_envs, vectorization_mode="vector_entry_point",
                               autoreset_mode="SameStep", **kwargs).unwrapped
        if not isinstance(env, ArmVectorEnv):
            raise TypeError(f"SB3VecEnv wraps an smgym id or an ArmVectorEnv, got {type(env).__name__}")
        if env.autoreset_mode != gym.vector.AutoresetMode.SAME_STEP:
            raise ValueError("SB3 resets an ended episode in the same step: make the ArmVectorEnv with "
                             f"autoreset_mode='SameStep', not {env.autoreset_mode.value!r}")
        self.venv = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        options = self._options[0] or None  # one set of options for all robots (SB3 keeps one per env)
        obs, info = self.venv.reset(seed=list(self._seeds), options=options)
        self.reset_infos = self._split(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, reward, term, trunc, info = self.venv.step(self._actions)
        infos = self._split(info)
        for i in np.flatnonzero(term | trunc):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        return obs, reward.astype(np.float32), term | trunc, infos

    def _split(self, info: dict) -> list[dict]:
        """One dict per robot with plain Python values (SB3's infos)."""
        cols = {k: info[k].tolist() for k in INFO_KEYS if k in info}
        return [{k: v[i] for k, v in cols.items()} for i in range(self.num_envs)]

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        out = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [out] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs
