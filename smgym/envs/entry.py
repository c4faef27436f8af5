"""The vector entry point of every smgym id (``gym.make_vec``): one process, or a process per core."""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym

from .vector_env import ArmVectorEnv
from .workers import WorkerVectorEnv


def make_vector(scenario: str = "paper-6r", num_envs: int = 1, *, workers: int | None = None,
                **kwargs: Any) -> gym.vector.VectorEnv:
    """The vector entry point of every smgym id: ``ArmVectorEnv``, in one process, or split over ``workers`` processes
    (``smgym.envs.workers.WorkerVectorEnv``). By default the kinematic backend runs in one process (its kernels share
    the robots among the cores from 64 of them) and PyBullet in one per core (its step holds the interpreter's lock:
    one process steps one core)."""
    kwargs.pop("max_episode_steps", None)  # the scenario's t_max decides (gym.make_vec passes the spec's)
    if workers is None:
        workers = min(os.cpu_count() or 1, int(num_envs)) if kwargs.get("backend") == "pybullet" else 1
    if workers == 1:
        return ArmVectorEnv(scenario, num_envs, **kwargs)
    return WorkerVectorEnv(scenario, num_envs, workers, **kwargs)
