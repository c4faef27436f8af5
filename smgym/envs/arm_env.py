"""``ArmEnv``: a redundant arm with workspace constraints, one Gymnasium environment for every scenario.

Two rates. Every control period ``dt`` (the scenario's Ts, at most 1 ms in the shipped scenarios) the loop
evaluates the constraints, passes the commanded joint velocity through the installed filter and steps the
backend; the agent acts every ``frame_skip`` control periods. The arm is ``Arms`` of one robot (``smgym.envs.arms``,
which documents the action, the observation, the reward, the cost and every ``info`` key); a wrong action shape, NaN
or inf is a ValueError.
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from .. import scenario as scenario_mod
from ..constraints import Evaluation
from ..control.actuation import ACTUATION
from ..filters import Filter, make_filter
from ..robots.chain import KinState
from .arms import INFO_KEYS, Arms, observe  # noqa: F401  (observe: re-exported for the sources' tests)
from .backends import BACKENDS
from .faults import FAULT_KWARGS
from .randomization import Sizes

_ENV_KWARGS = ("scenario", "backend", "render_mode", "filter", "frame_skip", "control_dt", "width", "height",
               "report_timing", "actuation", "acceleration_scale", *FAULT_KWARGS)


def load_scenario(scenario, frame_skip: int | None, control_dt: float | None, settings: dict):
    """The scenario of an environment: a name or path loaded with ``settings`` (overrides, by alias or dotted key),
    or a loaded ``Scenario`` (only ``frame_skip`` may change it, in a copy). Unknown settings are a TypeError naming
    the environment's keywords and the scenario's settings."""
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
            return sc
        return scenario_mod.load(scenario, overrides)
    except scenario_mod.UnknownSetting as e:
        valid = scenario_mod.settings(scenario)
        raise TypeError(f"unknown keyword argument {e.key!r}; valid keyword arguments are the environment's "
                        f"{list(_ENV_KWARGS)} and the scenario settings {valid}") from None


def check_actuation(backend: str, actuation: str | None) -> str:
    """The actuation of an environment on ``backend``: "limited" on PyBullet, "ideal" on the kinematic backend unless
    given; ValueError for an unknown backend or actuation."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends are {list(BACKENDS)}")
    if actuation is None:
        actuation = "limited" if backend == "pybullet" else "ideal"
    if actuation not in ACTUATION:
        raise ValueError(f"unknown actuation {actuation!r}; valid ones are {list(ACTUATION)}")
    return actuation


class ArmEnv(gym.Env):
    """A scenario from ``envs/`` as a Gymnasium environment (``smgym.envs.arms`` for the spaces and the info).

    Args:
        scenario: a scenario name or path (``smgym list``), or a loaded ``smgym.scenario.Scenario``.
        backend: "pybullet" (default) or "kinematic".
        render_mode: None, "rgb_array" (TinyRenderer, headless) or "human" (PyBullet GUI).
        filter: "none" (default), "sliding-mode", or a ``smgym.filters.Filter``; see ``set_filter``.
        frame_skip: control periods per agent step (default: the scenario's [env] frame_skip).
        control_dt: the control period (s) (default: the scenario's simulation.Ts).
        width, height: rendered image size (pixels).
        report_timing: add the filter's wall time per control step, ``info["filter"]["us_per_step"]`` and
            ``info["filter_us"]`` (off by default: timings differ between otherwise identical runs;
            ``filter_us_per_step`` always has it).
        actuation: "limited" (the default on PyBullet) puts the arm's velocity interface between the filter and the
            motors: each period a joint's velocity moves from the last applied one by at most its acceleration
            limit ([robot] acceleration) times dt (``smgym.control.actuation.RateLimiter``; cut periods are
            counted in ``info["rate_limited"]``); "ideal" (the default on the kinematic backend) is Assumption 1.
            Filters made by name ("sliding-mode", "cbf-qp") are told the same actuation, so they know the limits.
        action_delay, joint_noise, velocity_noise, command_dropout: faults (``smgym.envs.faults``): control periods
            between the filter's output and the motors; encoder noise (standard deviations, rad and rad/s) on the
            q and q_dot the filter sees; the probability that a period's output is lost and the last one held
            (counted in ``info["command_dropped"]``). All 0 by default. Each may be a (low, high) range instead:
            drawn at every reset (``smgym.envs.randomization``).
        acceleration_scale: the velocity interface's acceleration limits times this (default 1; with
            actuation="limited"), or a (low, high) range drawn at every reset.
        **settings: scenario overrides, by alias (u_plus=2, Kp_max=10, t_max=5) or dotted key
            (**{"supervisor.alpha": 50}).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(self, scenario: str = "paper-6r", backend: str = "pybullet", *, render_mode: str | None = None,
                 filter: str | Filter | None = None, frame_skip: int | None = None, control_dt: float | None = None,
                 width: int = 480, height: int = 360, report_timing: bool = False, actuation: str | None = None,
                 action_delay=0, joint_noise=0.0, velocity_noise=0.0, command_dropout=0.0, acceleration_scale=1.0,
                 **settings: Any):
        sizes = Sizes({"action_delay": action_delay, "joint_noise": joint_noise, "velocity_noise": velocity_noise,
                       "command_dropout": command_dropout, "acceleration_scale": acceleration_scale})
        sc = load_scenario(scenario, frame_skip, control_dt, settings)
        actuation = check_actuation(backend, actuation)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; valid modes are {self.metadata['render_modes']}")
        self.scenario = sc
        self.render_mode = render_mode
        self.report_timing = bool(report_timing)
        self.actuation = actuation
        self.faults = sizes.spec
        self.filter: Filter = make_filter(filter, sc, **self._told(filter))  # before the backend: leaks no client
        self._filter_owner = None
        self.arms = Arms(sc, 1, backend, self.filter.as_batch(), actuation=actuation, sizes=sizes,
                         gui=render_mode == "human", report_timing=report_timing)
        a = self.arms
        self.robot, self.constraints, self.point, self.task = a.robot, a.constraints, a.point, a.task
        self.dt, self.frame_skip, self.max_steps, self.v_max = a.dt, a.frame_skip, a.max_steps, a.v_max
        self.n, self.N, self.m = a.n, a.N, a.m
        self.backend = a.backend
        self.metadata = {**self.metadata, "render_fps": max(1, int(round(1.0 / (self.dt * self.frame_skip))))}
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.n,), np.float32)
        self.observation_space, self.observation_layout = a.observation_space, a.observation_layout
        self.wrapped_joints = a.wrapped_joints
        #: the moving obstacles' motions (``smgym.geometry.motion``), reseeded at every reset
        self.obstacle_motions = a.motions[0]
        self._check_actuation()
        self._renderer = None
        self.render_size = (int(width), int(height))  # (width, height) of rgb_array renders, pixels
        self._action = np.zeros(self.n)
        if self.render_mode is not None:
            try:
                self._renderer = self._make_renderer()
            except BaseException:
                self.arms.close()
                raise

    # ------------------------------------------------------------------ what the loop holds (read-only)
    @property
    def kinematics(self) -> KinState:
        """Forward kinematics (``smgym.robots.KinState``: point positions and Jacobians) at the current q."""
        k = self.arms.loop.kin
        return KinState(k.q[0], k.frames[0], k.points[0], k.jacobians[0])

    @property
    def evaluation(self) -> Evaluation:
        """The constraints at the current state (``smgym.constraints.Evaluation``: sigma (N,), grad (N, n),
        dsdt (N,)); fresh arrays each control period."""
        ev = self.arms.loop.ev
        return Evaluation(ev.sigma[0], ev.grad[0], ev.dsdt[0])

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint positions (n,) rad and velocities (n,) rad/s now (copies)."""
        loop = self.arms.loop
        return loop.q[0].copy(), loop.qdot[0].copy()

    @property
    def elapsed_steps(self) -> int:
        """Control periods since the reset (the time is ``elapsed_steps * dt`` s)."""
        return int(self.arms.loop.steps[0])

    @property
    def last_qdot(self) -> np.ndarray:
        """The joint velocity applied in the last control period (n,) rad/s."""
        return self.arms.loop.last_qdot[0]

    @property
    def last_command(self) -> np.ndarray:
        """The joint velocity commanded by the last action, a * v_max (n,) rad/s (a copy)."""
        return self.arms.last_command[0].copy()

    @property
    def filter_us_per_step(self) -> float:
        """The filter's wall time per control period in the last step (or reset), us."""
        return self.arms.filter_us

    @property
    def filter_owner(self):
        """The wrapper (``SafetyFilter``) that installed the current filter, or None."""
        return self._filter_owner

    @property
    def constraint_names(self) -> tuple[str, ...]:
        """The names of the N constraint rows, the entries of ``info["sigma"]`` and of the observation's sigma."""
        return self.constraints.names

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
        self.filter = make_filter(filter, self.scenario, **{**self._told(filter), **params})
        self.arms.set_filter(self.filter.as_batch())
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
        self.arms.rngs[0] = self.np_random
        obs, info = self.arms.reset(np.ones(1, dtype=bool), options)
        if self.render_mode == "human":
            self.render()
        return obs[0], self._one(info)

    def step(self, action):
        a = self._check_action(action)
        obs, reward, terminated, truncated, info = self.arms.step(a[None])
        if self.render_mode == "human":
            self.render()
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), self._one(info)

    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=float)
        if a.shape != (self.n,):
            raise ValueError(f"action must have shape ({self.n},), got {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action has non-finite entries at {np.flatnonzero(~np.isfinite(a)).tolist()}: {a}")
        return a

    def _one(self, info: dict) -> dict:
        """The batch's info of this one robot: plain numbers, (N,) arrays for sigma and sigma_max, and the filter's
        own diagnostics."""
        out = {}
        for key, v in info.items():
            if key == "filter":
                diag = self.filter.diagnostics()
                if self.report_timing:
                    diag["us_per_step"] = self.filter_us_per_step
                out[key] = diag
            elif v.ndim > 1:
                out[key] = v[0]
            else:
                out[key] = v[0].item()
        return out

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
        if getattr(self, "arms", None) is not None:
            self.arms.close()
        super().close()
