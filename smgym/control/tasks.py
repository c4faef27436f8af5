"""What the arm is asked to do: follow the scenario's path (track) or reach random goals (reach).

A task gives the target of the task point (position (m,) m and velocity (m,) m/s), advances with the
filter's time-scale, and says when it is done. Rewards and costs live in the environment.
"""

from __future__ import annotations

import math

import numpy as np


class TrackTask:
    """Follow p_ref = v(lambda) (eq. 3); lambda advances at f_AR lambda_dot_max (Sec. 6.1).

    The target velocity is the full-rate dv/dlambda lambda_dot_max, the feed-forward of eq. (53): a filter
    that slows the task scales the whole command by f_AR (Sec. 6.1), reference included, so a source that
    commands the full rate moves exactly as fast as the slowed reference. Done when lambda reaches the path's end.
    """

    kind = "track"

    def __init__(self, scenario):
        self.path = scenario.reference
        self.controller = scenario.controller
        self.lambda_end = self.path.lambda_end
        self.lambda_dot = self.controller.lambda_dot_max
        self.m = self.path.m
        self.reset(None)

    def reset(self, rng: np.random.Generator | None) -> None:
        self.lam = 0.0
        self.scale = 1.0
        self.done = False

    def advance(self, time_scale: float, dt: float) -> None:
        self.scale = time_scale
        lam = self.controller.advance(self.lam, time_scale, dt)
        if lam >= self.lambda_end:
            lam, self.done = self.lambda_end, True
        self.lam = lam

    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        """p_ref (m,) and dv/dlambda (m,) at the current lambda."""
        return self.path(self.lam)

    def target(self) -> tuple[np.ndarray, np.ndarray]:
        p, dp = self.path(self.lam)
        return p, dp * self.lambda_dot

    @property
    def progress(self) -> float:
        return self.lam / self.lambda_end

    def velocity_bound(self, samples: int = 2001) -> np.ndarray:
        """max |v_ref| per coordinate over the path at full rate (m,) m/s, from ``samples`` points."""
        lam = np.linspace(0.0, self.lambda_end, samples)
        dp = np.array([self.path(x)[1] for x in lam])
        return np.abs(dp).max(axis=0) * self.lambda_dot


class ReachTask:
    """Reach a goal drawn at reset: the task point at a random configuration inside every constraint.

    Configurations are drawn uniformly in the goal box of the scenario's ``[goal]`` table and kept when every
    constraint has sigma <= -margin (and the task point lies in the goal region, if the table sets one), so the
    goal is reachable with the constraints fulfilled. Never done by
    itself; the environment ends the episode when the goal is within the success tolerance.
    """

    kind = "reach"

    def __init__(self, scenario):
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
        self.goal = self.task.position(sc.robot.forward(sc.q0)).copy()
        self.goal_q = sc.q0.copy()
        self._zero = np.zeros(self.m)
        self.scale = 1.0

    def reset(self, rng: np.random.Generator | None) -> None:
        self.scale = 1.0
        if rng is None:
            return
        for _ in range(self.max_tries):
            q = rng.uniform(self.lower, self.upper)
            kin = self.robot.forward(q)
            p = self.task.position(kin)
            if self.region is not None and not (np.all(p >= self.region[0]) and np.all(p <= self.region[1])):
                continue
            if np.all(self.constraints.evaluate(kin, 0.0).sigma <= self._limit):
                self.goal = p.copy()
                self.goal_q = q
                return
        raise RuntimeError(f"no goal inside the constraints (margin {self.margin}) in {self.max_tries} draws; "
                           "widen the goal box or lower goal.margin")

    def advance(self, time_scale: float, dt: float) -> None:
        self.scale = time_scale

    def target(self) -> tuple[np.ndarray, np.ndarray]:
        return self.goal, self._zero

    done = False
    progress = 0.0

    def velocity_bound(self) -> np.ndarray:
        return np.ones(self.m)


def task_kind(scenario) -> str:
    """``"reach"`` for a scenario with a ``[goal]`` table, ``"track"`` otherwise (the ``kind`` of ``make_task``'s
    task)."""
    return "reach" if scenario.goal is not None else "track"


def make_task(scenario) -> TrackTask | ReachTask:
    return ReachTask(scenario) if task_kind(scenario) == "reach" else TrackTask(scenario)
