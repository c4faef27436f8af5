"""``ArmVectorEnv``: N arms of one scenario stepped as arrays, a ``gymnasium.vector.VectorEnv``.

``gym.make_vec("smgym/<Id>", num_envs=N)`` (``vectorization_mode="vector_entry_point"``, the default for smgym ids)
makes it. It is ``Arms`` of N robots (``smgym.envs.arms``), the same loop as ``ArmEnv``'s (B = 1) on B = N: every
control period runs once for all N robots, each equation on arrays with a leading robot axis: forward kinematics
and Jacobians, the constraints, the filter (``BatchSlidingMode``: the sliding-mode supervisor in one compiled call,
every setting; the CBF-QP one QP per robot), the speed limit, the faults and the velocity interface, the backend
(the kinematic one, or N arms on PyBullet in one process: ``PyBulletBatch``, 16 arms per client) and the task's
advance. With the same seed and actions, robot i follows the scalar ``ArmEnv`` seeded ``seed + i``.

Spaces, rewards, costs, termination and truncation are the scalar environment's, per robot; ``info`` has the same
keys and meanings (``smgym.envs.arms``), as arrays (N, ...) with Gymnasium's ``_key`` masks. Autoreset follows
Gymnasium 1.x: ``autoreset_mode="NextStep"`` (default: the step after an episode ends resets that robot and ignores
its action) or "SameStep" (reset at once; the last observation and info in ``info["final_obs"]``,
``info["final_info"]``).

Faults and the acceleration limits take a number or a (low, high) range drawn per robot and per episode from the
robot's own generator (domain randomisation, ``smgym.envs.randomization``): ``action_delay=(0, 3)``,
``joint_noise``, ``velocity_noise``, ``command_dropout``, ``acceleration_scale=(0.5, 1.0)`` (with
``actuation="limited"``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from ..filters import ArmState, BatchFilter, make_batch_filter
from .arm_env import check_actuation, load_scenario
from .arms import Arms
from .randomization import Sizes


class ArmVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` robots of ``scenario``, stepped together.

    Args:
        scenario: a scenario name or path (``smgym list``).
        num_envs: the number of robots B.
        filter: "none" (default), "sliding-mode" or "cbf-qp"; ``filter_params`` its parameters (mode="joint", ...).
        frame_skip, control_dt: as for ``ArmEnv``.
        backend: "kinematic" (default) or "pybullet".
        autoreset_mode: "NextStep" (default), "SameStep" or "Disabled" (Gymnasium's ``AutoresetMode``).
        report_timing: add the filter's wall time per control period and robot, ``info["filter_us"]``.
        actuation: "ideal" (the default on the kinematic backend, Assumption 1) or "limited" (the joints' acceleration
            limits; the default on PyBullet), as for ``ArmEnv``; filters made by name are told it.
        action_delay, joint_noise, velocity_noise, command_dropout, acceleration_scale: as for ``ArmEnv``: a number,
            or a (low, high) range drawn per robot and per episode.
        **settings: scenario overrides, as for ``ArmEnv``.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, scenario: str = "paper-6r", num_envs: int = 1, *, filter: str | None = None,
                 filter_params: dict | None = None, frame_skip: int | None = None, control_dt: float | None = None,
                 backend: str = "kinematic", autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 report_timing: bool = False, actuation: str | None = None, render_mode: str | None = None,
                 action_delay=0, joint_noise=0.0, velocity_noise=0.0, command_dropout=0.0, acceleration_scale=1.0,
                 **settings: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"the vector environment does not render (render_mode={render_mode!r}); render a "
                             "scalar environment (gym.make)")
        sizes = Sizes({"action_delay": action_delay, "joint_noise": joint_noise, "velocity_noise": velocity_noise,
                       "command_dropout": command_dropout, "acceleration_scale": acceleration_scale})
        sc = load_scenario(scenario, frame_skip, control_dt, settings)
        actuation = check_actuation(backend, actuation)
        self.num_envs = B = int(num_envs)
        told = {"actuation": actuation} if filter in ("sliding-mode", "cbf-qp") else {}
        filt: BatchFilter = make_batch_filter(filter, sc, B, **told, **(filter_params or {}))
        self.arms = Arms(sc, B, backend, filt, actuation=actuation, sizes=sizes, report_timing=report_timing)
        a = self.arms
        self.scenario, self.robot, self.constraints, self.point = sc, a.robot, a.constraints, a.point
        self.n, self.N, self.m = a.n, a.N, a.m
        self.dt, self.frame_skip, self.max_steps, self.v_max = a.dt, a.frame_skip, a.max_steps, a.v_max
        self.actuation, self.kind, self.task = actuation, a.kind, a.task
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.report_timing = bool(report_timing)
        self.single_observation_space = a.observation_space
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (self.n,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, B)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, B)
        self.observation_layout = a.observation_layout
        a.rngs = [seeding.np_random(None)[0] for _ in range(B)]
        self._autoreset = np.zeros(B, dtype=bool)

    @property
    def filter(self) -> BatchFilter:
        return self.arms.filter

    @property
    def q(self) -> np.ndarray:
        """Every robot's joint positions (B, n) rad."""
        return self.arms.loop.q

    @property
    def steps(self) -> np.ndarray:
        """Control periods since each robot's reset (B,)."""
        return self.arms.loop.steps

    @property
    def goal(self) -> np.ndarray:
        """Each robot's goal (B, m) m (reach tasks)."""
        return self.task.goal

    @property
    def periods(self) -> np.ndarray:
        """Control periods each robot ran in the last step (B,)."""
        return self._periods

    def state(self) -> ArmState:
        """The robots' state as the filter sees it (an ``ArmState`` with a leading robot axis; views, valid until the
        next period)."""
        return self.arms.loop.state()

    @property
    def constraint_names(self) -> tuple[str, ...]:
        """The names of the N constraint rows, the columns of ``info["sigma"]`` and of the observation's sigma."""
        return self.constraints.names

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        B = self.num_envs
        seeds = robot_seeds(seed, B)
        mask = np.ones(B, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (B,):
                raise ValueError(f"options['reset_mask'] must be {B} booleans, got shape {mask.shape}")
        for r in np.flatnonzero(mask):
            if seeds[r] is not None:
                self.arms.rngs[r] = seeding.np_random(int(seeds[r]))[0]
        obs, info = self.arms.reset(mask, options)
        self._autoreset[mask] = False
        self._periods = np.zeros(B, dtype=np.int64)
        return obs, self._masked(info)

    def step(self, actions):
        B, n = self.num_envs, self.n
        a = np.asarray(actions, dtype=float)
        if a.shape != (B, n):
            raise ValueError(f"actions must have shape ({B}, {n}), got {np.shape(actions)}")
        bad = ~np.isfinite(a)
        if bad.any():
            r = int(np.flatnonzero(bad.any(axis=1))[0])
            raise ValueError(f"actions of robot {r} have non-finite entries at {np.flatnonzero(bad[r]).tolist()}: "
                             f"{a[r]}")
        restart = self._autoreset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(B, bool)
        if restart.any():  # NextStep: these robots start again, their actions are ignored
            self.arms.reset(restart)
            a = np.where(restart[:, None], 0.0, a)
        obs, reward, terminated, truncated, info = self.arms.step(a, ~restart if restart.any() else None)
        self._periods = self.arms.periods
        terminated[restart], truncated[restart], reward[restart] = False, False, 0.0
        if "is_success" in info:
            info["is_success"] = info["is_success"] & ~restart
        ended = terminated | truncated
        info = self._masked(info)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            final_obs = np.full(B, None, dtype=object)
            for r in np.flatnonzero(ended):
                final_obs[r] = obs[r].copy()
            info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
            info["final_info"] = {k: v for k, v in info.items() if not k.startswith(("final", "_final"))}
            info["_final_info"] = ended.copy()
            obs, _ = self.arms.reset(ended)
        self._autoreset = ended
        return obs, reward, terminated, truncated, info

    def _masked(self, info: dict) -> dict:
        """Gymnasium's vector info: every key with its ``_key`` mask (B,) (all robots report every key)."""
        B = self.num_envs
        for key in list(info):
            info["_" + key] = np.ones(B, dtype=bool)
        return info

    def close(self, **kwargs) -> None:
        self.arms.close()
        super().close(**kwargs)


def robot_seeds(seed: int | list | None, B: int) -> list:
    """Each robot's reset seed (B,): None (keep the generators), s + i for an int s, or the list given (B entries;
    ValueError otherwise)."""
    if seed is None:
        return [None] * B
    if isinstance(seed, (int, np.integer)):
        return [int(seed) + i for i in range(B)]
    seeds = list(seed)
    if len(seeds) != B:
        raise ValueError(f"seed must be an int or {B} seeds, got {len(seeds)}")
    return seeds
