"""``ArmEnv``: a redundant arm with workspace constraints, one Gymnasium environment for every scenario.

Two rates. Every control period ``dt`` (the scenario's Ts, at most 1 ms in the shipped scenarios) the loop
evaluates the constraints, passes the commanded joint velocity through the installed filter and steps the
backend; the agent acts every ``frame_skip`` control periods.

Action: Box [-1, 1]^n, float32, a joint velocity command: q_dot_cmd = a * v_max (the joints' speed limits).
Components outside [-1, 1] are clipped and counted in ``info["action_clipped"]``; a wrong shape, NaN or inf
is a ValueError. The filter's output is limited to v_max as well (counted in ``info["speed_clipped"]``).

Observation: Box float32, the concatenation (``observation_layout`` gives each part's slice)
    q (n)           joint positions, rad; joints without limits wrapped to [-pi, pi], bounds limits +- 0.5
    qdot (n)        joint velocities, rad/s, bounds +- 2 v_max
    position (m)    task point position, m, bounds base +- (reach + 0.1)
    target (m)      reference position (track) or goal (reach), m, same bounds
    target_vel (m)  reference velocity at full rate, dv/dlambda * lambda_dot_max, m/s (zeros for reach; the filter
                    slows the whole command, this included, by f_AR), bounds its path maximum
    sigma (N)       constraint values (<= 0 fulfilled), bounds +- 10
    obstacle_position, obstacle_velocity (3 per moving obstacle, m and m/s), only when the scenario has them
Every part is clipped into its bounds; ``info`` carries the raw values.

Reward: -||target - position|| (m) at the end of the agent step; no other shaping.
Cost (Safety-Gymnasium convention): the mean over the agent step's control periods of sum_i max(sigma_i, 0),
taken after each period. It is >= 0, and 0 exactly when no constraint was violated at any of them. Units are
those of the sigmas (m for planes, relative distance for spheres and circles, normalised for joint ranges).
Termination: track, the path is finished (lambda = lambda_end); reach, the goal is within success_tolerance.
Truncation: the scenario's time limit t_max (s).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from .. import scenario as scenario_mod
from ..control.actuation import ACTUATION, RateLimiter
from ..control.loop import Loop, violation
from ..control.tasks import make_task
from ..filters import Filter, make_filter
from .backends import BACKENDS, KinematicBackend, PyBulletBackend
from .faults import FAULT_KWARGS, Faults, FaultSpec

SIGMA_BOUND = 10.0
OBSTACLE_SPEED_BOUND = 10.0  # m/s, the observation bound of a moving obstacle's velocity
_ENV_KWARGS = ("scenario", "backend", "render_mode", "filter", "frame_skip", "control_dt", "width", "height",
               "report_timing", "actuation", *FAULT_KWARGS)


def observe(o: np.ndarray, layout: dict, wrap: np.ndarray, lo: np.ndarray, hi: np.ndarray, q, qdot, position, target,
            target_vel, sigma, moving=None) -> np.ndarray:
    """The observation (obs_dim,) float32 (see the module docstring), or (B, obs_dim) for B robots (every part with
    the same leading axis), written into ``o`` and clipped into [lo, hi]: joints without limits (``wrap``) wrapped to
    [-pi, pi]; ``moving`` the moving obstacles' (positions, velocities), 3 per obstacle, or None."""
    o[..., layout["q"]] = np.where(wrap, np.remainder(q + math.pi, 2 * math.pi) - math.pi, q)
    o[..., layout["qdot"]] = qdot
    o[..., layout["position"]] = position
    o[..., layout["target"]] = target
    o[..., layout["target_vel"]] = target_vel
    o[..., layout["sigma"]] = sigma
    if moving is not None:
        o[..., layout["obstacle_position"]], o[..., layout["obstacle_velocity"]] = moving
    return np.clip(o, lo, hi).astype(np.float32)


class ArmEnv(gym.Env):
    """A scenario from ``envs/`` as a Gymnasium environment (see the module docstring for the spaces).

    Args:
        scenario: a scenario name or path (``smgym list``), or a loaded ``smgym.scenario.Scenario``.
        backend: "pybullet" (default) or "kinematic".
        render_mode: None, "rgb_array" (TinyRenderer, headless) or "human" (PyBullet GUI).
        filter: "none" (default), "sliding-mode", or a ``smgym.filters.Filter``; see ``set_filter``.
        frame_skip: control periods per agent step (default: the scenario's [env] frame_skip).
        control_dt: the control period (s) (default: the scenario's simulation.Ts).
        width, height: rendered image size (pixels).
        report_timing: add the filter's wall time per control step, ``info["filter"]["us_per_step"]`` (off by
            default: timings differ between otherwise identical runs; ``filter_us_per_step`` always has it).
        actuation: "limited" (the default on PyBullet) puts the arm's velocity interface between the filter and the
            motors: each period a joint's velocity moves from the last applied one by at most its acceleration
            limit ([robot] acceleration) times dt (``smgym.control.actuation.RateLimiter``; cut periods are
            counted in ``info["rate_limited"]``); "ideal" (the default on the kinematic backend) is Assumption 1.
            Filters made by name ("sliding-mode", "cbf-qp") are told the same actuation, so they know the limits.
        action_delay, joint_noise, velocity_noise, command_dropout: faults (``smgym.envs.faults``): control periods
            between the filter's output and the motors; encoder noise (standard deviations, rad and rad/s) on the
            q and q_dot the filter sees; the probability that a period's output is lost and the last one held
            (counted in ``info["command_dropped"]``). All 0 by default.
        **settings: scenario overrides, by alias (u_plus=2, Kp_max=10, t_max=5) or dotted key
            (**{"supervisor.alpha": 50}).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, scenario: str = "paper-6r", backend: str = "pybullet", *, render_mode: str | None = None,
                 filter: str | Filter | None = None, frame_skip: int | None = None, control_dt: float | None = None,
                 width: int = 480, height: int = 360, report_timing: bool = False, actuation: str | None = None,
                 action_delay: int = 0, joint_noise: float = 0.0, velocity_noise: float = 0.0,
                 command_dropout: float = 0.0, **settings: Any):
        faults = FaultSpec(action_delay, joint_noise, velocity_noise, command_dropout)  # errors name the keyword
        overrides = dict(settings)
        if frame_skip is not None:
            overrides["frame_skip"] = frame_skip
        if control_dt is not None:
            overrides["control_dt"] = control_dt
        try:
            if isinstance(scenario, scenario_mod.Scenario):  # loaded already (the case studies pass theirs)
                sc = scenario
                if frame_skip is not None:  # (a copy: the caller's scenario is left as it is)
                    sc = copy.copy(sc)
                    sc.env = dataclasses.replace(sc.env, frame_skip=overrides.pop("frame_skip"))
                if overrides:
                    raise ValueError(f"scenario overrides {sorted(overrides)} need a scenario name or path, not a "
                                     "loaded Scenario")
            else:
                sc = scenario_mod.load(scenario, overrides)
        except scenario_mod.UnknownSetting as e:
            valid = scenario_mod.settings(scenario)
            raise TypeError(f"unknown keyword argument {e.key!r}; valid keyword arguments are the environment's "
                            f"{list(_ENV_KWARGS)} and the scenario settings {valid}") from None
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; valid backends are {list(BACKENDS)}")
        if actuation is None:
            actuation = "limited" if backend == "pybullet" else "ideal"
        if actuation not in ACTUATION:
            raise ValueError(f"unknown actuation {actuation!r}; valid ones are {list(ACTUATION)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid modes are {self.metadata['render_modes']}")
        self.scenario = sc
        self.render_mode = render_mode
        self.report_timing = bool(report_timing)
        self.filter_us_per_step = 0.0
        self.robot, self.constraints, self.point = sc.robot, sc.constraints, sc.task
        self.dt = sc.Ts
        self.frame_skip = sc.env.frame_skip
        self.max_steps = int(round(sc.t_max / self.dt))
        self.metadata = {**self.metadata, "render_fps": max(1, int(round(1.0 / (self.dt * self.frame_skip))))}
        n, N, m = self.robot.n, self.constraints.size, sc.task.m
        if N == 0:
            raise ValueError(f"scenario {sc.name} has no constraints; an smgym environment needs at least one")
        self.n, self.N, self.m = n, N, m
        self.task = make_task(sc)
        lim = self.robot.limits
        if not np.all(np.isfinite(lim.velocity)):
            raise ValueError(f"scenario {sc.name}: joint speed limits {lim.velocity.tolist()} must be finite "
                             "(set [robot] velocity)")
        self.v_max = lim.velocity.astype(float)
        self.actuation = actuation
        self._limiter = RateLimiter(self.v_max, lim.acceleration, self.dt) if actuation == "limited" else None
        self._faults = Faults(faults, n) if faults.any else None
        self.faults = faults
        self.filter: Filter = make_filter(filter, sc, **self._told(filter))  # before the backend: leaks no client
        self._check_actuation()
        gui = render_mode == "human"
        if backend == "pybullet":
            self.backend = PyBulletBackend(sc, self.dt, gui=gui)
        else:
            self.backend = KinematicBackend(n, self.dt, lim.lower, lim.upper)

        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self._build_observation_space()
        self._renderer = None
        self.render_size = (int(width), int(height))  # (width, height) of rgb_array renders, pixels
        self._action = np.zeros(n)
        self._loop = Loop(self.robot, self.constraints, self.point, self.task, self.backend, self.filter, self.v_max,
                          self.dt, limiter=self._limiter, faults=self._faults)
        self._filter_owner = None
        if self.render_mode is not None:
            try:
                self._renderer = self._make_renderer()
            except BaseException:
                self.backend.close()
                raise

    # ------------------------------------------------------------------ spaces
    def _build_observation_space(self) -> None:
        N = self.N
        lim = self.robot.limits
        self.wrapped_joints = ~(np.isfinite(lim.lower) & np.isfinite(lim.upper))  # observed wrapped to [-pi, pi]
        q_lo = np.where(self.wrapped_joints, -math.pi, lim.lower - 0.5)
        q_hi = np.where(self.wrapped_joints, math.pi, lim.upper + 0.5)
        base = self.robot.base[:3, 3]
        reach = float(np.linalg.norm(self.robot.fixed[:, :3, 3], axis=1).sum() + np.linalg.norm(self.robot.tool[:3, 3]))
        axes = list(self.point.axes)
        p_lo, p_hi = base[axes] - reach - 0.1, base[axes] + reach + 0.1
        v = self.task.velocity_bound() * 1.1 + 1e-3
        parts = [("q", q_lo, q_hi), ("qdot", -2 * self.v_max, 2 * self.v_max), ("position", p_lo, p_hi),
                 ("target", p_lo, p_hi), ("target_vel", -v, v),
                 ("sigma", np.full(N, -SIGMA_BOUND), np.full(N, SIGMA_BOUND))]
        #: the moving obstacles' motions (``smgym.geometry.motion``), reseeded at every reset
        self.obstacle_motions = [o.motion for o in self.scenario.obstacles if o.moving]
        if self.obstacle_motions:  # the moving obstacles' positions and velocities (m, m/s), 3 per obstacle
            k = 3 * len(self.obstacle_motions)
            far = np.tile(base, len(self.obstacle_motions))
            parts += [("obstacle_position", far - reach - 2.0, far + reach + 2.0),
                      ("obstacle_velocity", np.full(k, -OBSTACLE_SPEED_BOUND), np.full(k, OBSTACLE_SPEED_BOUND))]
        self.observation_layout: dict[str, slice] = {}
        start = 0
        for name, lo, _ in parts:
            self.observation_layout[name] = slice(start, start + len(lo))
            start += len(lo)
        self._obs_lo = np.concatenate([lo for _, lo, _ in parts]).astype(np.float32)
        self._obs_hi = np.concatenate([hi for _, _, hi in parts]).astype(np.float32)
        self.observation_space = gym.spaces.Box(self._obs_lo, self._obs_hi, dtype=np.float32)
        self._obs = np.empty(start)

    def _observation(self) -> np.ndarray:
        q, qdot = self.backend.read()
        target, target_vel = self.task.target()
        moving = None
        if self.obstacle_motions:
            t = self._loop.step * self.dt
            moving = (np.concatenate([m.origin(t) for m in self.obstacle_motions]),
                      np.concatenate([m.origin_velocity(t) for m in self.obstacle_motions]))
        return observe(self._obs, self.observation_layout, self.wrapped_joints, self._obs_lo, self._obs_hi, q, qdot,
                       self.point.position(self._loop.kin), target, target_vel, self._loop.ev.sigma, moving)

    # ------------------------------------------------------------------ what the loop holds (read-only)
    @property
    def kinematics(self):
        """Forward kinematics (``smgym.robots.KinState``: point positions and Jacobians) at the current q."""
        return self._loop.kin

    @property
    def evaluation(self):
        """The constraints at the current state (``smgym.constraints.Evaluation``: sigma (N,), grad (N, n),
        dsdt (N,)); fresh arrays each control period."""
        return self._loop.ev

    @property
    def elapsed_steps(self) -> int:
        """Control periods since the reset (the time is ``elapsed_steps * dt`` s)."""
        return self._loop.step

    @property
    def last_qdot(self) -> np.ndarray:
        """The joint velocity applied in the last control period (n,) rad/s."""
        return self._loop.last_qdot

    @property
    def last_command(self) -> np.ndarray:
        """The joint velocity commanded by the last action, a * v_max (n,) rad/s (a copy)."""
        return self._action.copy()

    @property
    def filter_owner(self):
        """The wrapper (``SafetyFilter``) that installed the current filter, or None."""
        return self._filter_owner

    # ------------------------------------------------------------------ filter slot
    def set_filter(self, filter: str | Filter | None, *, owner: Any = None, replace: bool = False,
                   **params: Any) -> Filter:
        """Install a filter in the control loop ("sliding-mode", "cbf-qp", "none", or a Filter), from the next
        control period on, for every later step of this environment. A filter made by name starts from its
        initial state; ``reset`` resets any filter.

        ``owner`` records who installed it (a ``SafetyFilter`` passes itself). A filter installed by a wrapper
        is replaced only with ``replace=True`` (else ValueError): that wrapper's ``active`` then turns False.
        """
        held = self._filter_owner
        if held is not None and held is not owner and not replace:
            raise ValueError(f"this environment's control loop already holds the {self.filter.name!r} filter of "
                             f"{held!r}; pass replace=True to replace it (that wrapper then reports nothing)")
        self.filter = self._loop.filter = make_filter(filter, self.scenario, **{**self._told(filter), **params})
        self._filter_owner = owner
        self._check_actuation()
        return self.filter

    def _check_actuation(self) -> None:
        """Warn when a filter that assumes ideal joints runs on rate-limited ones (it cannot brake in time)."""
        if self.actuation == "limited" and getattr(self.filter, "actuation", None) == "ideal":
            warnings.warn(f"the {self.filter.name!r} filter assumes ideal joints (actuation='ideal') but this "
                          "environment rate-limits them at their acceleration limits (actuation='limited'): it "
                          "cannot brake in time; make it with actuation='limited' (filters made by name are)",
                          stacklevel=3)

    def _told(self, filter) -> dict:
        """What a filter made here by name is told of the arm: its actuation."""
        return {"actuation": self.actuation} if filter in ("sliding-mode", "cbf-qp") else {}

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        sc = self.scenario
        q0 = sc.q0.copy()
        if options and "q0" in options:
            q0 = np.asarray(options["q0"], dtype=float)
            if q0.shape != (self.n,) or not np.all(np.isfinite(q0)):
                raise ValueError(f"options['q0'] must be {self.n} finite joint positions, got {options['q0']!r}")
        elif sc.env.q0_noise > 0.0:
            q0 = q0 + self.np_random.uniform(-sc.env.q0_noise, sc.env.q0_noise, self.n)
        for motion in self.obstacle_motions:  # a seeded path per episode (smgym.geometry.motion.Crossing)
            if hasattr(motion, "reseed"):
                motion.reseed(self.np_random)
        self.task.reset(self.np_random)
        self.backend.reset(q0)
        if self._limiter is not None:
            self._limiter.reset()
        if self._faults is not None:
            self._faults.reset(self.np_random)
        self.filter.reset()
        self._action_clipped_total = 0
        self.filter.check_start(self._loop.reset())
        ev = self._loop.ev
        sigma = ev.sigma
        info = self._info(cost=float(violation(sigma)), max_violation=max(0.0, float(sigma.max(initial=0.0))),
                          clipped=0, speed_clipped=0, filter_ns=0, steps=1, rate_limited=0, dropped=0,
                          steps_run=False)
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, action):
        a = self._check_action(action)
        clipped = int(np.count_nonzero((a < -1.0) | (a > 1.0)))
        if clipped:
            a = np.clip(a, -1.0, 1.0)
            self._action_clipped_total += clipped
        qdot_cmd = np.multiply(a, self.v_max, out=self._action)
        limiter, faults = self._limiter, self._faults
        limited0 = 0 if limiter is None else limiter.limited
        dropped0 = 0 if faults is None else faults.dropped
        cost, worst, speed_clipped, filter_ns, k = self._control(qdot_cmd)
        task, point = self.task, self.point
        obs = self._observation()
        target, _ = task.target()
        error = float(np.linalg.norm(target - point.position(self._loop.kin)))
        success = task.kind == "reach" and error <= self.scenario.env.success_tolerance
        terminated = bool(task.done or success)
        truncated = bool(self._loop.step >= self.max_steps and not terminated)
        info = self._info(cost=cost / k, max_violation=float(worst), clipped=clipped, speed_clipped=speed_clipped,
                          filter_ns=filter_ns, steps=k, error=error,
                          rate_limited=0 if limiter is None else limiter.limited - limited0,
                          dropped=0 if faults is None else faults.dropped - dropped0)
        if task.kind == "reach":
            info["is_success"] = bool(success)
        if self.render_mode == "human":
            self.render()
        return obs, -error, terminated, truncated, info

    def _control(self, qdot_cmd: np.ndarray) -> tuple[float, float, int, int, int]:
        """Up to frame_skip control periods with the command ``qdot_cmd`` (n,) rad/s held (``Loop.run``)."""
        return self._loop.run(qdot_cmd, self.frame_skip, self.max_steps)

    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=float)
        if a.shape != (self.n,):
            raise ValueError(f"action must have shape ({self.n},), got {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action has non-finite entries at {np.flatnonzero(~np.isfinite(a)).tolist()}: {a}")
        return a

    def _info(self, *, cost, max_violation, clipped, speed_clipped, filter_ns, steps, rate_limited, dropped,
              error=None, steps_run: bool = True) -> dict:
        target, _ = self.task.target()
        if error is None:
            error = float(np.linalg.norm(target - self.point.position(self._loop.kin)))
        sigma = self._loop.ev.sigma
        diag = self.filter.diagnostics()
        self.filter_us_per_step = filter_ns / 1e3 / steps
        if self.report_timing:  # wall-clock figures make info differ between identical runs
            diag["us_per_step"] = self.filter_us_per_step
        return {
            "cost": float(cost),
            "sigma": dict(zip(self.constraints.names, sigma.tolist())),
            "max_violation": float(max_violation),
            "tracking_error": error,
            "f_ar": float(self.task.scale),
            "filter": diag,
            "action_clipped": clipped,
            "action_clipped_total": self._action_clipped_total,
            "speed_clipped": speed_clipped,
            "sigma_max": self._loop.peak.copy() if steps_run else self._loop.ev.sigma.copy(),
            "rate_limited": rate_limited,
            "command_dropped": dropped,
            "violated_periods": self._loop.violated if steps_run else 0,
            "corrected_periods": self._loop.corrected if steps_run else 0,
            "chattering": math.sqrt(self._loop.chatter / steps) if steps_run else 0.0,
            "t": self._loop.step * self.dt,
            "progress": float(self.task.progress),
        }

    # ------------------------------------------------------------------ rendering
    def _make_renderer(self):
        from .viewer import Viewer

        return Viewer(self, gui=self.render_mode == "human")

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        if self._renderer is None:
            self._renderer = self._make_renderer()
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.backend is not None:
            self.backend.close()
        super().close()
