"""``Arms``: B arms of one scenario, what both Gymnasium environments are made of (``ArmEnv`` is B = 1,
``ArmVectorEnv`` is B = N): the backend, the velocity interface, the faults, the task, the control loop, and what a
step reports, robot by robot, as arrays with a leading robot axis.

Action: a joint velocity command in [-1, 1]^n per robot, q_dot_cmd = a * v_max (the joints' speed limits);
components outside [-1, 1] are clipped and counted in ``info["action_clipped"]``. The filter's output is limited to
v_max as well (``info["speed_clipped"]``).

Observation (per robot, float32; ``observation_layout`` gives each part's slice):
    q (n)           joint positions, rad; joints without limits wrapped to [-pi, pi], bounds limits +- 0.5
    qdot (n)        joint velocities, rad/s, bounds +- 2 v_max
    position (m)    task point position, m, bounds base +- (reach + 0.1)
    target (m)      reference position (track) or goal (reach), m, same bounds
    target_vel (m)  reference velocity at full rate, dv/dlambda * lambda_dot_max, m/s (zeros for reach; the filter
                    slows the whole command, this included, by f_AR), bounds its path maximum
    sigma (N)       constraint values (<= 0 fulfilled), bounds +- 10
    obstacle_position, obstacle_velocity (3 per moving obstacle, m and m/s), only when the scenario has them
Every part is clipped into its bounds; ``info`` carries the raw values.

Reward: -||target - position|| (m) at the end of the agent step. Cost (Safety-Gymnasium convention): the mean over
the agent step's control periods of sum_i max(sigma_i, 0), taken after each period (>= 0, 0 exactly when no
constraint was violated at any of them; units those of the sigmas). Termination: track, the path is finished; reach,
the goal is within success_tolerance. Truncation: the scenario's time limit t_max (s).

``info``: one key set for both environments, ``INFO`` (below; per robot, so (B, ...) arrays here and in the vector
env, plain values in the scalar env). ``INFO_KEYS`` are the keys every step reports; ``OPTIONAL_INFO`` the two that
depend on the task and on ``report_timing``.
"""

from __future__ import annotations

import copy
import math

import gymnasium as gym
import numpy as np

from ..control.actuation import RateLimiter
from ..control.loop import Loop, violation
from ..control.tasks import make_task
from .backends import make_backend
from .faults import Faults
from .randomization import Sizes

SIGMA_BOUND = 10.0
OBSTACLE_SPEED_BOUND = 10.0  # m/s, the observation bound of a moving obstacle's velocity
#: every ``info`` key: (shape per robot, unit, meaning); the docs' table of ``info`` keys is generated from it
INFO = {
    "cost": ("()", "sigma units", "the step's cost: the mean over its control periods of sum_i max(sigma_i, 0)"),
    "max_violation": ("()", "sigma units", "the largest sigma_i over the step's periods, 0 if none was positive"),
    "tracking_error": ("()", "m", "norm of target - position at the end of the step"),
    "f_ar": ("()", "1", "the task time-scale of the last period (the paper's f_AR; 0 while stopped)"),
    "sigma": ("(N,)", "sigma units", "the constraint values at the end of the step (names: ``constraint_names``)"),
    "sigma_max": ("(N,)", "sigma units", "each row's largest sigma over the step's periods"),
    "action_clipped": ("()", "count", "action components outside [-1, 1] in this step"),
    "action_clipped_total": ("()", "count", "action components outside [-1, 1] since the reset"),
    "speed_clipped": ("()", "periods", "periods whose filtered velocity was limited to v_max"),
    "rate_limited": ("()", "periods",
                     "periods in which the velocity interface cut some joint's command (``actuation=\"limited\"``)"),
    "command_dropped": ("()", "periods", "periods whose filter output was lost (``command_dropout``)"),
    "violated_periods": ("()", "periods", "periods that ended with some sigma_i > 0"),
    "corrected_periods": ("()", "periods",
                          "periods in which the filter's correction exceeded 1e-3 rad/s or it slowed the task"),
    "chattering": ("()", "rad/s", "the rms per period of the change of the filter's correction"),
    "interventions": ("()", "count", "the filter's calls since the reset whose output differed from the command"),
    "stops": ("()", "count", "the filter's calls since the reset that dropped the command to keep the constraints"),
    "t": ("()", "s", "time since the reset"),
    "progress": ("()", "1", "track: the share of the path done; reach: 0"),
    "filter": ("dict", "-", "the filter's own diagnostics (``Filter.diagnostics``; ``BatchFilter.diagnostics``)"),
    "is_success": ("()", "bool", "reach tasks only: the goal is within ``success_tolerance``"),
    "filter_us": ("()", "us", "with ``report_timing=True`` only: the filter's wall time per control period and robot"),
}
#: the keys that depend on the task (``is_success``) and on ``report_timing`` (``filter_us``)
OPTIONAL_INFO = ("is_success", "filter_us")
#: the keys every step reports
INFO_KEYS = tuple(k for k in INFO if k not in OPTIONAL_INFO)


def observe(o: np.ndarray, layout: dict, wrap: np.ndarray, lo: np.ndarray, hi: np.ndarray, q, qdot, position, target,
            target_vel, sigma, moving=None) -> np.ndarray:
    """The observation (B, obs_dim) float32 of B robots (every part with the leading robot axis), written into ``o``
    and clipped into [lo, hi]: joints without limits (``wrap``) wrapped to [-pi, pi]; ``moving`` the moving
    obstacles' (positions, velocities), 3 per obstacle, or None."""
    o[..., layout["q"]] = np.where(wrap, np.remainder(q + math.pi, 2 * math.pi) - math.pi, q)
    o[..., layout["qdot"]] = qdot
    o[..., layout["position"]] = position
    o[..., layout["target"]] = target
    o[..., layout["target_vel"]] = target_vel
    o[..., layout["sigma"]] = sigma
    if moving is not None:
        o[..., layout["obstacle_position"]], o[..., layout["obstacle_velocity"]] = moving
    return np.clip(o, lo, hi).astype(np.float32)


def observation_space(scenario, task) -> tuple[gym.spaces.Box, dict[str, slice], np.ndarray]:
    """One robot's observation space, the slice of each part (module docstring) and the joints observed wrapped to
    [-pi, pi] (those without limits), for ``scenario`` and its ``task``."""
    robot, N = scenario.robot, scenario.constraints.size
    lim = robot.limits
    v_max = lim.velocity.astype(float)
    wrapped = ~(np.isfinite(lim.lower) & np.isfinite(lim.upper))
    q_lo = np.where(wrapped, -math.pi, lim.lower - 0.5)
    q_hi = np.where(wrapped, math.pi, lim.upper + 0.5)
    base = robot.base[:3, 3]
    reach = float(np.linalg.norm(robot.fixed[:, :3, 3], axis=1).sum() + np.linalg.norm(robot.tool[:3, 3]))
    axes = list(scenario.task.axes)
    p_lo, p_hi = base[axes] - reach - 0.1, base[axes] + reach + 0.1
    v = task.velocity_bound() * 1.1 + 1e-3
    parts = [("q", q_lo, q_hi), ("qdot", -2 * v_max, 2 * v_max), ("position", p_lo, p_hi),
             ("target", p_lo, p_hi), ("target_vel", -v, v),
             ("sigma", np.full(N, -SIGMA_BOUND), np.full(N, SIGMA_BOUND))]
    moving = sum(o.moving for o in scenario.obstacles)
    if moving:  # the moving obstacles' positions and velocities (m, m/s), 3 per obstacle
        far = np.tile(base, moving)
        parts += [("obstacle_position", far - reach - 2.0, far + reach + 2.0),
                  ("obstacle_velocity", np.full(3 * moving, -OBSTACLE_SPEED_BOUND),
                   np.full(3 * moving, OBSTACLE_SPEED_BOUND))]
    layout: dict[str, slice] = {}
    start = 0
    for name, lo, _ in parts:
        layout[name] = slice(start, start + len(lo))
        start += len(lo)
    lo = np.concatenate([lo for _, lo, _ in parts]).astype(np.float32)
    hi = np.concatenate([hi for _, _, hi in parts]).astype(np.float32)
    return gym.spaces.Box(lo, hi, dtype=np.float32), layout, wrapped


class Arms:
    """B arms of a loaded ``scenario`` (module docstring).

    Args:
        scenario: a loaded ``smgym.scenario.Scenario``.
        robots: B.
        backend: "kinematic" or "pybullet".
        filter: the filter in the loop, a ``BatchFilter`` of B robots (``set_filter`` replaces it).
        actuation: "ideal" or "limited" (the joints' velocity interface between the filter and the motors).
        sizes: the faults' and the acceleration limits' sizes, fixed or randomised (``smgym.envs.randomization``).
        gui: the PyBullet GUI (one robot).
        report_timing: add ``filter_us`` to the info.

    Attributes: ``rngs`` (each robot's generator: the environment sets them), ``task`` (the batched task),
    ``loop``, ``backend``, ``limiter``, ``faults``, ``motions`` (per robot its moving obstacles' motion objects),
    ``observation_space`` (one robot's), ``observation_layout``, ``wrapped_joints``, ``last_command`` (B, n) rad/s.
    """

    def __init__(self, scenario, robots: int, backend: str, filter, *, actuation: str = "ideal", sizes: Sizes,
                 gui: bool = False, report_timing: bool = False):
        sc = scenario
        self.scenario, self.B = sc, int(robots)
        B = self.B
        self.robot, self.constraints, self.point = sc.robot, sc.constraints, sc.task
        self.dt, self.frame_skip = sc.Ts, sc.env.frame_skip
        self.max_steps = int(round(sc.t_max / self.dt))
        self.n, self.N, self.m = sc.robot.n, sc.constraints.size, sc.task.m
        if self.N == 0:
            raise ValueError(f"scenario {sc.name} has no constraints; an smgym environment needs at least one")
        lim = sc.robot.limits
        if not np.all(np.isfinite(lim.velocity)):
            raise ValueError(f"scenario {sc.name}: joint speed limits {lim.velocity.tolist()} must be finite "
                             "(set [robot] velocity)")
        self.v_max = lim.velocity.astype(float)
        self.actuation, self.sizes, self.report_timing = actuation, sizes, bool(report_timing)
        if "acceleration_scale" in sizes.ranges or sizes.acceleration_scale != 1.0:
            if actuation != "limited":
                raise ValueError(f"acceleration_scale needs the joints' velocity interface (actuation='limited'), got "
                                 f"actuation={actuation!r}")
        self.task = make_task(sc, B)
        self.kind = self.task.kind
        self.observation_space, self.observation_layout, self.wrapped_joints = observation_space(sc, self.task)
        self._obs = np.empty((B, self.observation_space.shape[0]))
        self.limiter = RateLimiter(self.v_max, lim.acceleration, self.dt, robots=B) if actuation == "limited" else None
        self._scales = np.full(B, sizes.acceleration_scale)
        if self.limiter is not None and sizes.acceleration_scale != 1.0:
            self.limiter.scale_acceleration(self._scales)
        self.faults = Faults(sizes.spec, self.n, B, max_delay=sizes.max_delay) if sizes.faulty else None
        moving = [o.motion for o in sc.obstacles if o.moving]
        self.motions = [moving] if B == 1 else [[copy.deepcopy(mo) for mo in moving] for _ in range(B)]
        if moving:
            self._share_motions(moving)
        self.rngs: list = [None] * B
        self.backend = make_backend(backend, sc, self.dt, B, motions=self.motions if moving else None, gui=gui)
        self.loop = Loop(self.robot, self.constraints, self.point, self.task, self.backend, filter, self.v_max,
                         self.dt, limiter=self.limiter, faults=self.faults, robots=B)
        self.last_command = np.zeros((B, self.n))
        self.action_clipped_total = np.zeros(B, dtype=np.int64)
        self.periods = np.zeros(B, dtype=np.int64)  # control periods each robot ran in the last step
        self.filter_us = 0.0

    def _share_motions(self, moving: list) -> None:
        """Tell the distance rows each robot's own obstacle motions (by obstacle, in their order)."""
        index = {id(mo): j for j, mo in enumerate(moving)}
        by_name = {o.name: index[id(o.motion)] for o in self.scenario.obstacles if id(o.motion) in index}
        for g in self.constraints.groups:
            if hasattr(g, "robot_motions") and g.moving_obstacles:
                cols = [by_name[name] for name in g.moving_obstacles]
                g.robot_motions = None if self.B == 1 else [[own[j] for j in cols] for own in self.motions]

    @property
    def filter(self):
        return self.loop.filter

    def set_filter(self, filter) -> None:
        """Put ``filter`` (a ``BatchFilter`` of B robots) in the loop, from the next control period on."""
        self.loop.filter = filter

    # ------------------------------------------------------------------ episodes
    def reset(self, mask: np.ndarray, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """A new episode for the robots ``mask`` (B,) bool, each from its generator ``rngs[b]`` in this order: the q0
        noise, the obstacles' paths, the goal, the randomised sizes, the faults. ``options`` may give ``q0`` (n,) or
        one row per robot (B, n). Returns every robot's observation (B, obs_dim) and info."""
        sc = self.scenario
        q0 = np.tile(sc.q0, (self.B, 1))
        if options and "q0" in options:
            given = np.asarray(options["q0"], dtype=float)
            if given.shape not in ((self.n,), (self.B, self.n)) or not np.all(np.isfinite(given)):
                rows = f" (or one row per robot, ({self.B}, {self.n}))" if self.B > 1 else ""
                raise ValueError(f"options['q0'] must be {self.n} finite joint positions{rows}, got {options['q0']!r}")
            q0[:] = given
        sizes = {}
        for b in np.flatnonzero(mask):
            rng = self.rngs[b]
            if not (options and "q0" in options) and sc.env.q0_noise > 0.0:
                q0[b] = q0[b] + rng.uniform(-sc.env.q0_noise, sc.env.q0_noise, self.n)
            for mo in self.motions[b]:  # a seeded path per episode (smgym.geometry.motion.Crossing)
                if hasattr(mo, "reseed"):
                    mo.reseed(rng)
            self.task.reset(_only(mask, b), self.rngs)
            for name, v in self.sizes.draw(rng).items():
                sizes.setdefault(name, np.zeros(self.B))[b] = v
        if "acceleration_scale" in sizes:
            self._scales[mask] = sizes.pop("acceleration_scale")[mask]
            self.limiter.scale_acceleration(self._scales)
        self.backend.reset(q0, mask=mask)
        if self.limiter is not None:
            self.limiter.reset(mask=mask)
        if self.faults is not None:
            self.faults.resize(mask, delay=sizes.get("action_delay"), joint_noise=sizes.get("joint_noise"),
                               velocity_noise=sizes.get("velocity_noise"), dropout=sizes.get("command_dropout"))
            self.faults.reset(mask, self.rngs)
        self.filter.reset(mask)
        self.action_clipped_total[mask] = 0
        self.last_command[mask] = 0.0
        self.filter.check_start(self.loop.reset(mask), mask)
        sigma = self.loop.ev.sigma
        zeros, ints = np.zeros(self.B), np.zeros(self.B, dtype=np.int64)
        info = self.info(cost=violation(sigma), worst=np.maximum(sigma, 0.0).max(axis=1), peak=sigma.copy(),
                         clipped=ints, speed_clipped=ints, violated=ints, corrected=ints, chatter=zeros,
                         periods=np.ones(self.B, dtype=np.int64), filter_ns=0, rate_limited=ints, dropped=ints)
        return self.observation(), info

    def step(self, actions: np.ndarray, running: np.ndarray | None = None):
        """One agent step: the actions (B, n) in [-1, 1] (clipped, and counted) held for up to frame_skip control
        periods, for the robots ``running`` (B,) bool (default all). Returns (observation (B, obs_dim), reward (B,),
        terminated (B,), truncated (B,), info)."""
        clipped = ((actions < -1.0) | (actions > 1.0)).sum(axis=1)
        if running is not None:
            clipped[~running] = 0
        self.action_clipped_total += clipped
        qdot_cmd = np.multiply(np.clip(actions, -1.0, 1.0), self.v_max, out=self.last_command)
        lim, faults = self.limiter, self.faults
        limited0 = None if lim is None else lim.limited.copy()
        dropped0 = None if faults is None else faults.dropped.copy()
        st = self.loop.run(qdot_cmd, self.frame_skip, self.max_steps, running)  # (its arrays: valid until the next)
        self.periods = st.periods.copy()
        error = self.tracking_error()
        success = (error <= self.scenario.env.success_tolerance) if self.kind == "reach" else np.zeros(self.B, bool)
        terminated = self.task.done | success
        truncated = (self.loop.steps >= self.max_steps) & ~terminated
        ints = np.zeros(self.B, dtype=np.int64)
        info = self.info(cost=st.cost / np.maximum(st.periods, 1), worst=st.worst.copy(), peak=st.peak.copy(),
                         clipped=clipped, speed_clipped=st.speed_clipped.copy(), violated=st.violated.copy(),
                         corrected=st.corrected.copy(), chatter=st.chatter, periods=st.periods, filter_ns=st.filter_ns,
                         rate_limited=ints if lim is None else lim.limited - limited0,
                         dropped=ints if faults is None else faults.dropped - dropped0, error=error)
        if self.kind == "reach":
            info["is_success"] = success
        return self.observation(), -error, terminated, truncated, info

    # ------------------------------------------------------------------ what a step reports
    def tracking_error(self) -> np.ndarray:
        target, _ = self.task.target()
        return np.linalg.norm(target - self.point.position(self.loop.kin), axis=1)

    def observation(self) -> np.ndarray:
        target, target_vel = self.task.target()
        moving = None
        if self.motions[0]:
            t = self.loop.steps * self.dt
            moving = (np.array([np.concatenate([mo.origin(tr) for mo in own]) for own, tr in zip(self.motions, t)]),
                      np.array([np.concatenate([mo.origin_velocity(tr) for mo in own])
                                for own, tr in zip(self.motions, t)]))
        space, loop = self.observation_space, self.loop
        return observe(self._obs, self.observation_layout, self.wrapped_joints, space.low, space.high, loop.q,
                       loop.qdot, self.point.position(loop.kin), target, target_vel, loop.ev.sigma, moving)

    def info(self, *, cost, worst, peak, clipped, speed_clipped, violated, corrected, chatter, periods, filter_ns,
             rate_limited, dropped, error=None) -> dict:
        """The info (module docstring) from one step's figures, per robot (B,)."""
        if error is None:
            error = self.tracking_error()
        filt = self.filter
        self.filter_us = filter_ns / 1e3 / max(int(periods.max()), 1) / self.B
        info = {"cost": np.asarray(cost, dtype=float), "max_violation": np.asarray(worst, dtype=float),
                "tracking_error": error, "f_ar": self.task.scale.copy(), "sigma": self.loop.ev.sigma.copy(),
                "sigma_max": np.asarray(peak, dtype=float), "action_clipped": clipped,
                "action_clipped_total": self.action_clipped_total.copy(), "speed_clipped": speed_clipped,
                "rate_limited": rate_limited, "command_dropped": dropped, "violated_periods": violated,
                "corrected_periods": corrected, "chattering": np.sqrt(chatter / np.maximum(periods, 1)),
                "interventions": filt.interventions.copy(), "stops": filt.stops.copy(),
                "t": self.loop.steps * self.dt, "progress": self.task.progress.copy(),
                "filter": filt.diagnostics()}
        if self.report_timing:  # wall-clock figures make info differ between identical runs
            info["filter_us"] = np.full(self.B, self.filter_us)
        return info

    def close(self) -> None:
        self.backend.close()


def _only(mask: np.ndarray, b: int) -> np.ndarray:
    """The mask of robot b alone (B,) bool."""
    one = np.zeros(mask.shape[0], dtype=bool)
    one[b] = True
    return one
