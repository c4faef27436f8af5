"""``ArmVectorEnv``: N arms of one scenario stepped as arrays, a ``gymnasium.vector.VectorEnv``.

``gym.make_vec("smgym/<Id>", num_envs=N)`` (``vectorization_mode="vector_entry_point"``, the default for smgym ids)
makes it on the kinematic backend. Every control period runs once for all N robots, each equation on arrays with a
leading robot axis: forward kinematics and Jacobians (``SerialChain.forward_batch``), the constraints
(``ConstraintSet.evaluate`` on the batch), the filter (``smgym.filters.batch``: the sliding-mode supervisor in one
compiled call, per-robot active sets and blocking), the speed limit, Euler with the hard stops (``euler``) and the
reference's advance (``KinematicController.advance``). With the same seed and actions, robot i follows the scalar
``ArmEnv(backend="kinematic")`` seeded ``seed + i`` (tests/test_vector_env.py).

Spaces, rewards, costs, termination and truncation are the scalar environment's, per robot; ``info`` holds arrays
(B,) (each key with its ``_key`` mask, as Gymnasium's vector envs do). Autoreset follows Gymnasium 1.x:
``autoreset_mode="NextStep"`` (default: the step after an episode ends resets that robot and ignores its action) or
"SameStep" (reset at once; the last observation and info in ``info["final_obs"]``, ``info["final_info"]``).

``actuation="limited"`` puts the arms' velocity interface (``RateLimiter`` for B robots) between the filter and the
joints, as ``ArmEnv`` does, and tells the filters made by name (which then run robot by robot). ``backend="pybullet"``
gives Gymnasium's process-based ``AsyncVectorEnv`` of scalar environments instead (``make_vector``). Faults are not
batched: use ``vectorization_mode="sync"`` for them.
"""

from __future__ import annotations

import copy
import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from ..control.actuation import ACTUATION, RateLimiter
from ..control.loop import violation
from ..control.simulator import euler
from ..filters import ArmState
from ..filters.batch import BatchFilter, make_batch_filter
from .arm_env import ArmEnv, observe


class ArmVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` robots of ``scenario`` on the kinematic backend, stepped together.

    Args:
        scenario: a scenario name or path (``smgym list``).
        num_envs: the number of robots B.
        filter: "none" (default), "sliding-mode" or "cbf-qp"; ``filter_params`` its parameters (mode="joint", ...).
        frame_skip, control_dt: as for ``ArmEnv``.
        autoreset_mode: "NextStep" (default), "SameStep" or "Disabled" (Gymnasium's ``AutoresetMode``).
        report_timing: add the filter's wall time per control period and robot, ``info["filter_us"]``.
        actuation: "ideal" (default, Assumption 1) or "limited" (the joints' acceleration limits; see above).
        **settings: scenario overrides, as for ``ArmEnv``.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, scenario: str = "paper-6r", num_envs: int = 1, *, filter: str | None = None,
                 filter_params: dict | None = None, frame_skip: int | None = None, control_dt: float | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, report_timing: bool = False,
                 actuation: str | None = None, render_mode: str | None = None, **settings: Any):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        actuation = "ideal" if actuation is None else actuation
        if actuation not in ACTUATION:
            raise ValueError(f"unknown actuation {actuation!r}; valid ones are {list(ACTUATION)}")
        if render_mode is not None:
            raise ValueError(f"the vector environment does not render (render_mode={render_mode!r}); render a "
                             "scalar environment (gym.make)")
        faults = {k: settings[k] for k in ("action_delay", "joint_noise", "velocity_noise", "command_dropout")
                  if settings.get(k)}
        if faults:
            raise ValueError(f"faults {faults} are not batched: use gym.make_vec(..., vectorization_mode='sync')")
        # the template: one scalar environment for the spaces, the task's goal draws and the scenario's checks
        self.single = ArmEnv(scenario, backend="kinematic", frame_skip=frame_skip, control_dt=control_dt, **settings)
        one = self.single
        self.scenario, self.robot, self.constraints, self.point = one.scenario, one.robot, one.constraints, one.point
        self.num_envs = B = int(num_envs)
        self.n, self.N, self.m = one.n, one.N, one.m
        self.dt, self.frame_skip, self.max_steps, self.v_max = one.dt, one.frame_skip, one.max_steps, one.v_max
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.report_timing = bool(report_timing)
        self.single_observation_space = one.observation_space
        self.single_action_space = one.action_space
        self.observation_space = gym.vector.utils.batch_space(one.observation_space, B)
        self.action_space = gym.vector.utils.batch_space(one.action_space, B)
        self.observation_layout = one.observation_layout
        self.kind = one.task.kind
        self.actuation = actuation
        told = {"actuation": actuation} if filter in ("sliding-mode", "cbf-qp") else {}
        self.filter: BatchFilter = make_batch_filter(filter, self.scenario, B, **told, **(filter_params or {}))
        lim = self.robot.limits
        # the arms' velocity interface (actuation="limited"): each joint's velocity moves by at most a_max dt a period
        self.limiter = RateLimiter(self.v_max, lim.acceleration, self.dt, robots=B) if actuation == "limited" else None
        self._lo, self._hi = np.asarray(lim.lower, dtype=float), np.asarray(lim.upper, dtype=float)
        n = self.n
        self.q, self.qdot = np.zeros((B, n)), np.zeros((B, n))
        self.steps = np.zeros(B, dtype=np.int64)
        self.lam = np.zeros(B)
        self.f_ar = np.ones(B)
        self.goal = np.zeros((B, self.m))
        self.done = np.zeros(B, dtype=bool)  # the track task is finished
        self._rngs = [seeding.np_random(None)[0] for _ in range(B)]
        moving = one.obstacle_motions  # the moving obstacles' motions: a copy per robot, reseeded per episode
        self._motions = [[copy.deepcopy(mo) for mo in moving] for _ in range(B)] if moving else None
        if moving:
            self._share_motions(moving)
        self._autoreset = np.zeros(B, dtype=bool)
        self.periods = np.zeros(B, dtype=np.int64)  # control periods each robot ran in the last step
        self._rate_limited = np.zeros(B, dtype=np.int64)
        self._action_clipped_total = np.zeros(B, dtype=np.int64)
        self._kin = self._ev = None
        self._obs = np.empty((B, self.single_observation_space.shape[0]))
        self._zero_vel = np.zeros((B, self.m))

    def _share_motions(self, moving: list) -> None:
        """Tell the distance rows each robot's own obstacle motions (by obstacle, in their order)."""
        index = {id(mo): j for j, mo in enumerate(moving)}
        by_name = {o.name: index[id(o.motion)] for o in self.scenario.obstacles if id(o.motion) in index}
        for g in self.constraints.groups:
            if hasattr(g, "robot_motions") and g.moving_obstacles:
                cols = [by_name[name] for name in g.moving_obstacles]
                g.robot_motions = [[own[j] for j in cols] for own in self._motions]

    # ------------------------------------------------------------------ state
    def _evaluate(self) -> None:
        self._kin = self.robot.forward_batch(self.q)
        self._ev = self.constraints.evaluate(self._kin, self.steps * self.dt)

    def _targets(self) -> tuple[np.ndarray, np.ndarray]:
        if self.kind == "reach":
            return self.goal, self._zero_vel
        task = self.single.task
        p, dp = task.path(self.lam)
        return p, dp * task.lambda_dot

    def _observation(self) -> np.ndarray:
        target, target_vel = self._targets()
        moving = None
        if self._motions is not None:
            t = self.steps * self.dt
            moving = (np.array([np.concatenate([mo.origin(tr) for mo in own]) for own, tr in zip(self._motions, t)]),
                      np.array([np.concatenate([mo.origin_velocity(tr) for mo in own])
                                for own, tr in zip(self._motions, t)]))
        one = self.single
        space = self.single_observation_space
        return observe(self._obs, self.observation_layout, one.wrapped_joints, space.low, space.high, self.q, self.qdot,
                       self.point.position(self._kin), target, target_vel, self._ev.sigma, moving)

    def _reset_robots(self, mask: np.ndarray, seeds: list | None = None, options: dict | None = None) -> None:
        """Start a new episode for the robots ``mask`` (B,) bool: the draws of ``ArmEnv.reset`` from each robot's own
        generator, in the same order (q0 noise, the obstacles' paths, the goal)."""
        sc, one = self.scenario, self.single
        for r in np.flatnonzero(mask):
            if seeds is not None and seeds[r] is not None:
                self._rngs[r] = seeding.np_random(int(seeds[r]))[0]
            rng = self._rngs[r]
            q0 = sc.q0.copy()
            if options and "q0" in options:
                q0 = np.asarray(options["q0"], dtype=float)
                q0 = q0[r] if q0.ndim == 2 else q0
                if q0.shape != (self.n,) or not np.all(np.isfinite(q0)):
                    raise ValueError(f"options['q0'] must be {self.n} finite joint positions (or one row per robot), "
                                     f"got {options['q0']!r}")
            elif sc.env.q0_noise > 0.0:
                q0 = q0 + rng.uniform(-sc.env.q0_noise, sc.env.q0_noise, self.n)
            if self._motions is not None:
                for mo in self._motions[r]:
                    if hasattr(mo, "reseed"):
                        mo.reseed(rng)
            if self.kind == "reach":
                one.task.reset(rng)
                self.goal[r] = one.task.goal
            self.q[r] = q0
        self.qdot[mask] = 0.0
        self.steps[mask] = 0
        self.lam[mask] = 0.0
        self.f_ar[mask] = 1.0
        self.done[mask] = False
        self._action_clipped_total[mask] = 0
        self.filter.reset(mask)
        if self.limiter is not None:
            self.limiter.reset(mask=mask)

    def state(self) -> ArmState:
        """The robots' state as the filter sees it (an ``ArmState`` with a leading robot axis; views, valid until the
        next period)."""
        kin, ev = self._kin, self._ev
        return ArmState(self.q, self.qdot, self.steps * self.dt, kin, self.point.jacobian(kin), ev.sigma, ev.grad,
                        ev.dsdt)

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        B = self.num_envs
        if seed is None:
            seeds = [None] * B
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(B)]
        else:
            seeds = list(seed)
            if len(seeds) != B:
                raise ValueError(f"seed must be an int or {B} seeds, got {len(seeds)}")
        mask = np.ones(B, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (B,):
                raise ValueError(f"options['reset_mask'] must be {B} booleans, got shape {mask.shape}")
        self._reset_robots(mask, seeds, options)
        self._evaluate()
        self.filter.check_start(self.state(), mask)
        self._autoreset[mask] = False
        obs = self._observation()
        info = self._info(np.zeros(B), np.maximum(self._ev.sigma, 0.0).max(axis=1), np.zeros(B, dtype=np.int64),
                          np.zeros(B, dtype=np.int64), 0)
        info["cost"] = violation(self._ev.sigma)
        return obs, info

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
            self._reset_robots(restart)
            self._evaluate()
            self.filter.check_start(self.state(), restart)
        clipped = ((a < -1.0) | (a > 1.0)).sum(axis=1)
        clipped[restart] = 0
        self._action_clipped_total += clipped
        qdot_cmd = np.clip(a, -1.0, 1.0) * self.v_max
        qdot_cmd[restart] = 0.0
        cost, worst, speed_clipped, filter_ns, k = self._control(qdot_cmd, ~restart)
        self.periods = k
        obs_pos = self.point.position(self._kin)
        target, _ = self._targets()
        error = np.linalg.norm(target - obs_pos, axis=1)
        success = (error <= self.scenario.env.success_tolerance) if self.kind == "reach" else np.zeros(B, bool)
        terminated = self.done | success
        truncated = (self.steps >= self.max_steps) & ~terminated
        reward = -error
        terminated[restart], truncated[restart], reward[restart] = False, False, 0.0
        info = self._info(cost / np.maximum(k, 1), worst, clipped, speed_clipped, filter_ns / max(int(k.max()), 1),
                          error=error)
        if self.kind == "reach":
            info["is_success"] = success & ~restart
            info["_is_success"] = np.ones(B, dtype=bool)
        ended = terminated | truncated
        obs = self._observation()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            final_obs = np.full(B, None, dtype=object)
            for r in np.flatnonzero(ended):
                final_obs[r] = obs[r].copy()
            info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
            info["final_info"] = {**{k_: v for k_, v in info.items() if not k_.startswith(("final", "_final"))}}
            info["_final_info"] = ended.copy()
            self._reset_robots(ended)
            self._evaluate()
            self.filter.check_start(self.state(), ended)
            obs = self._observation()
        self._autoreset = ended
        return obs, reward, terminated, truncated, info

    def _control(self, qdot_cmd: np.ndarray, running: np.ndarray):
        """Up to frame_skip control periods for every robot in ``running`` (B,) with its command ``qdot_cmd`` (B, n)
        held; a robot whose episode ends stops there (as ``ArmEnv._control``). Returns per robot the summed cost
        terms, the worst violation, the periods whose filtered velocity was limited to v_max and the periods run
        (B,) each, and the filter's wall time (ns) over all periods."""
        B, dt, vmax = self.num_envs, self.dt, self.v_max
        filt, controller = self.filter, self.scenario.controller
        task = self.single.task
        track = self.kind == "track"
        cost, worst = np.zeros(B), np.zeros(B)
        speed_clipped, k = np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.int64)
        peak = np.full((B, self.N), -np.inf)
        filter_ns = 0
        limiter = self.limiter
        limited0 = None if limiter is None else limiter.limited.copy()
        running = running & ~self.done & (self.steps < self.max_steps)
        for _ in range(self.frame_skip):
            if not running.any():
                break
            k += running
            t0 = time.perf_counter_ns()
            qdot, scale = filt(self.state(), qdot_cmd)
            filter_ns += time.perf_counter_ns() - t0
            everyone = running.all()
            if limiter is not None:  # v_max, then the velocity interface: at most a_max dt from the last velocity
                applied = np.clip(qdot, -vmax, vmax)
                speed_clipped += running & (applied != qdot).any(axis=1)
                qdot = limiter.apply(applied)
            q, moved, clipped, _ = euler(self.q, qdot, dt, self._lo, self._hi, vmax, running)  # v_max, hard stops
            speed_clipped += clipped
            if not everyone:
                np.copyto(moved, self.qdot, where=~running[:, None])
                scale = np.where(running, scale, self.f_ar)
            self.q, self.qdot, self.f_ar = q, moved, scale
            if track:
                lam = controller.advance(self.lam, scale, dt)
                if not everyone:
                    lam = np.where(running, lam, self.lam)
                end = lam >= task.lambda_end
                self.lam = np.minimum(lam, task.lambda_end)
                self.done |= end
            self.steps += running
            self._evaluate()
            sigma = self._ev.sigma if everyone else np.where(running[:, None], self._ev.sigma, -np.inf)
            np.maximum(peak, sigma, out=peak)
            top = sigma.max(axis=1)
            hit = top > 0.0
            if hit.any():
                cost[hit] += violation(sigma[hit])
                worst[hit] = np.maximum(worst[hit], top[hit])
            running &= ~self.done & (self.steps < self.max_steps)
        self._peak = peak
        self._rate_limited = np.zeros(B, dtype=np.int64) if limiter is None else limiter.limited - limited0
        return cost, worst, speed_clipped, filter_ns, k

    def _info(self, cost, worst, clipped, speed_clipped, filter_ns, error=None) -> dict:
        B = self.num_envs
        if error is None:
            target, _ = self._targets()
            error = np.linalg.norm(target - self.point.position(self._kin), axis=1)
        progress = self.lam / self.single.task.lambda_end if self.kind == "track" else np.zeros(B)
        info = {"cost": np.asarray(cost, dtype=float), "max_violation": np.asarray(worst, dtype=float),
                "tracking_error": error, "f_ar": self.f_ar.copy(), "action_clipped": clipped,
                "action_clipped_total": self._action_clipped_total.copy(), "speed_clipped": speed_clipped,
                "sigma": self._ev.sigma.copy(), "t": self.steps * self.dt, "progress": progress,
                "interventions": self.filter.interventions.copy(), "stops": self.filter.stops.copy(),
                "rate_limited": self._rate_limited}
        if self.report_timing:
            info["filter_us"] = np.full(B, filter_ns / 1e3 / B)
        for key in list(info):
            info["_" + key] = np.ones(B, dtype=bool)
        return info

    @property
    def constraint_names(self) -> tuple[str, ...]:
        """The names of the N constraint rows, the columns of ``info["sigma"]`` and of the observation's sigma."""
        return self.constraints.names

    def close(self, **kwargs) -> None:
        self.single.close()
        super().close(**kwargs)


def make_vector(scenario: str = "paper-6r", num_envs: int = 1, *, backend: str = "kinematic", **kwargs: Any):
    """The vector entry point of every smgym id: ``ArmVectorEnv`` on the kinematic backend; on PyBullet Gymnasium's
    process-based ``AsyncVectorEnv`` of scalar ``ArmEnv`` (one PyBullet client per process)."""
    kwargs.pop("max_episode_steps", None)  # the scenario's t_max decides (gym.make_vec passes the spec's)
    if backend == "kinematic":
        return ArmVectorEnv(scenario, num_envs, **kwargs)
    if backend != "pybullet":
        raise ValueError(f"unknown backend {backend!r}; valid backends are ['kinematic', 'pybullet']")
    mode = kwargs.pop("autoreset_mode", AutoresetMode.NEXT_STEP)
    params = kwargs.pop("filter_params", None) or {}

    def one():
        env = ArmEnv(scenario, backend="pybullet", **kwargs)
        if params:
            env.set_filter(kwargs.get("filter", "sliding-mode"), **params)
        return env

    return gym.vector.AsyncVectorEnv([one for _ in range(int(num_envs))], autoreset_mode=mode)
