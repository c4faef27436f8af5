"""What B arms are asked to do: follow the scenario's path (track) or reach random goals (reach), one task per robot.

A task gives the target of each robot's task point (positions (B, m) m and velocities (B, m) m/s), advances with
the filters' time-scales (B,), and says which robots are done. Rewards and costs live in the environment. One arm is
a batch of one.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernels


class TrackTask:
    """Follow p_ref = v(lambda) (eq. 3); each robot's lambda advances at f_AR lambda_dot_max (Sec. 6.1).

    The target velocity is the full-rate dv/dlambda lambda_dot_max, the feed-forward of eq. (53): a filter
    that slows the task scales the whole command by f_AR (Sec. 6.1), reference included, so a source that
    commands the full rate moves exactly as fast as the slowed reference. A robot is done when its lambda reaches the
    path's end.

    Attributes (B,): ``lam``, ``scale`` (the last time-scale), ``done``.
    """

    kind = "track"

    def __init__(self, scenario, robots: int = 1):
        self.path = scenario.reference
        self.controller = scenario.controller
        self.lambda_end = self.path.lambda_end
        self.lambda_dot = self.controller.lambda_dot_max
        self.m = self.path.m
        self.B = int(robots)
        self.lam, self.scale, self.done = np.zeros(self.B), np.ones(self.B), np.zeros(self.B, dtype=bool)
        self._all = np.ones(self.B, dtype=bool)

    def reset(self, mask: np.ndarray | None = None, rngs=None) -> None:
        """Robots ``mask`` (B,) bool (default all) back to lambda = 0 (``rngs``, their generators, are not needed)."""
        m = slice(None) if mask is None else mask
        self.lam[m], self.scale[m], self.done[m] = 0.0, 1.0, False

    def advance(self, time_scale: np.ndarray, dt: float, running: np.ndarray | None = None) -> None:
        """One period dt (s) at the time-scales (B,) for the robots ``running`` (B,) bool (default all)."""
        run = self._all if running is None else running
        kernels.advance_track(self.lam, self.scale, self.done, np.asarray(time_scale, dtype=float), run,
                              dt * self.lambda_dot, self.lambda_end)

    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        """p_ref (B, m) and dv/dlambda (B, m) at each robot's lambda."""
        return self.path(self.lam)

    def target(self) -> tuple[np.ndarray, np.ndarray]:
        p, dp = self.path(self.lam)
        return p, dp * self.lambda_dot

    @property
    def progress(self) -> np.ndarray:
        return self.lam / self.lambda_end

    def velocity_bound(self, samples: int = 2001) -> np.ndarray:
        """max |v_ref| per coordinate over the path at full rate (m,) m/s, from ``samples`` points."""
        _, dp = self.path(np.linspace(0.0, self.lambda_end, samples))
        return np.abs(dp).max(axis=0) * self.lambda_dot


class ReachTask:
    """Reach a goal drawn at reset: each robot's task point at a random configuration inside every constraint.

    Configurations are drawn uniformly in the goal box of the scenario's ``[goal]`` table from the robot's own
    generator and kept when every constraint has sigma <= -margin (and the task point lies in the goal region, if the
    table sets one), so the goal is reachable with the constraints fulfilled. Never done by itself; the environment
    ends the episode when the goal is within the success tolerance.

    Attributes: ``goal`` (B, m) m, ``goal_q`` (B, n) rad, ``scale`` (B,).
    """

    kind = "reach"

    def __init__(self, scenario, robots: int = 1):
        sc = scenario
        self.robot, self.task, self.constraints = sc.robot, sc.task, sc.constraints
        g = sc.goal
        lim = sc.robot.limits
        self.lower = g.lower if g.lower is not None else np.where(np.isfinite(lim.lower), lim.lower, -math.pi)
        self.upper = g.upper if g.upper is not None else np.where(np.isfinite(lim.upper), lim.upper, math.pi)
        if np.any(self.lower >= self.upper):
            raise ValueError(f"goal box: lower {self.lower.tolist()} must be below upper {self.upper.tolist()}")
        self.margin, self.max_tries, self.region = g.margin, g.max_tries, g.region
        self._limit = -g.margins(sc.constraints.names)  # sigma_i <= -margin_i at a goal
        self.m = sc.task.m
        self.B = int(robots)
        start = self.task.position(sc.robot.forward(sc.q0))
        self.goal = np.tile(start, (self.B, 1))
        self.goal_q = np.tile(sc.q0, (self.B, 1))
        self._zero = np.zeros((self.B, self.m))
        self.scale = np.ones(self.B)
        self.done = np.zeros(self.B, dtype=bool)
        self.progress = np.zeros(self.B)

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One goal from ``rng``: (task position (m,) m, configuration (n,) rad)."""
        for _ in range(self.max_tries):
            q = rng.uniform(self.lower, self.upper)
            kin = self.robot.forward(q)
            p = self.task.position(kin)
            if self.region is not None and not (np.all(p >= self.region[0]) and np.all(p <= self.region[1])):
                continue
            if np.all(self.constraints.evaluate(kin, 0.0).sigma <= self._limit):
                return p.copy(), q
        raise RuntimeError(f"no goal inside the constraints (margin {self.margin}) in {self.max_tries} draws; "
                           "widen the goal box or lower goal.margin")

    def reset(self, mask: np.ndarray | None = None, rngs=None) -> None:
        """A new goal for the robots ``mask`` (B,) bool (default all), each from its generator ``rngs[b]`` (None: the
        goals stay)."""
        m = np.ones(self.B, dtype=bool) if mask is None else mask
        self.scale[m] = 1.0
        if rngs is None:
            return
        for b in np.flatnonzero(m):
            self.goal[b], self.goal_q[b] = self.draw(rngs[b])

    def advance(self, time_scale: np.ndarray, dt: float, running: np.ndarray | None = None) -> None:
        np.copyto(self.scale, time_scale, where=True if running is None else running)

    def target(self) -> tuple[np.ndarray, np.ndarray]:
        return self.goal, self._zero

    def velocity_bound(self) -> np.ndarray:
        return np.ones(self.m)


def task_kind(scenario) -> str:
    """``"reach"`` for a scenario with a ``[goal]`` table, ``"track"`` otherwise (the ``kind`` of ``make_task``'s
    task)."""
    return "reach" if scenario.goal is not None else "track"


def make_task(scenario, robots: int = 1) -> TrackTask | ReachTask:
    """The scenario's task for ``robots`` arms."""
    return (ReachTask if task_kind(scenario) == "reach" else TrackTask)(scenario, robots)
