"""The figures runs are judged by, in one place.

- ``summary(trace)`` / ``timing(trace)``: a case study's run (``smgym run``'s JSON), the paper's figures;
- ``EpisodeMetrics``: one Gymnasium episode of an smgym environment under any source and filter (``smgym bench``,
  ``baselines/evaluate.py``); ``EPISODE_METRICS`` names and defines each of its figures.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .casestudy import Trace

TRANSIENT_S = 0.5  # tracking statistics start after the first 0.5 s (of a tracking task)


def scenario_bound(scenario) -> np.ndarray:
    """eq. (51) per constraint (N,): sigma_max = Ts alpha K ||u_SM||_2, with ||u_SM||_2 = u_plus, from the
    scenario's supervisor parameters."""
    return scenario.supervisor.chattering_bound(scenario.constraints.K)


def chattering_bound(trace: Trace) -> np.ndarray:
    """eq. (51) per constraint of the run's scenario."""
    return scenario_bound(trace.scenario)


def summary(trace: Trace) -> dict:
    """The run's figures. ``max_violation`` covers supervised constraints only (those never unsupervised).

    Every figure is a function of the scenario and the run alone (the same on every machine), so committed JSON
    stays unchanged from run to run; the wall-clock figures are in ``timing``. ``variant`` is there only when the
    run used a supervisor variant (``SupervisorParams.variant``).
    """
    sc = trace.scenario
    names = sc.constraints.names
    err = np.linalg.norm(trace.p_ref - trace.p, axis=1)
    after = trace.t >= TRANSIENT_S
    tail = err[after] if after.any() else err
    max_sigma = trace.sigma.max(axis=0)
    ever_unsup = trace.unsupervised.any(axis=0)
    supervised = ~ever_unsup
    bound = chattering_bound(trace)
    violation = float(np.maximum(max_sigma[supervised], 0.0).max()) if supervised.any() else 0.0
    lower = trace.u_lower[trace.active.any(axis=1)]
    lower = lower[np.isfinite(lower)]
    variant = sc.supervisor.variant if trace.filter != "none" else None
    return {
        "scenario": sc.name,
        "filter": trace.filter,
        "law": trace.law,
        **({"variant": variant} if variant is not None else {}),
        "duration_s": float(trace.t[-1]),
        "completed": bool(trace.completed),
        "steps": int(trace.steps),
        "lambda_final": float(trace.lam[-1]),
        "tracking_rms": float(np.sqrt(np.mean(tail**2))),
        "tracking_max": float(tail.max()),
        "tracking_final": float(err[-1]),
        "max_sigma": {n: float(v) for n, v in zip(names, max_sigma)},
        "max_violation": violation,
        "chattering_bound": {n: float(v) for n, v in zip(names, bound)},
        "exceeds_bound": [n for n, v, b, s in zip(names, max_sigma, bound, supervised) if s and v > b],
        "min_f_ar": float(trace.f_ar.min()),
        "active_fraction": float(trace.active.any(axis=1).mean()),
        "ever_active": [n for n, a in zip(names, trace.active.any(axis=0)) if a],
        "unsupervised": [n for n, u in zip(names, ever_unsup) if u],
        "blocked": bool(trace.blocked.any()),
        "blocked_steps": int(trace.blocked.sum()),
        "u_plus": float(sc.supervisor.u_plus),
        "u_lower_median": float(np.median(lower)) if lower.size else 0.0,
        "u_lower_p99": float(np.percentile(lower, 99)) if lower.size else 0.0,
        "law_fallbacks": int(trace.fallback.sum()),
        "notes": list(sc.notes),
    }


def timing(trace: Trace) -> dict:
    """What the run cost on this machine: the supervisor's median wall time per call (us) and the run's wall
    time (s). These differ between identical runs, so they are kept out of ``summary``."""
    return {"supervisor_us_per_step": float(np.median(trace.sup_ns / 1000.0)), "wall_s": float(trace.wall_s)}


#: Every figure of ``EpisodeMetrics.result()``: name -> (unit, definition). The summaries' columns and the README's
#: table of metrics come from here. "Periods" are control periods (the scenario's Ts), "steps" agent steps.
EPISODE_METRICS: dict[str, tuple[str, str]] = {
    "return": ("", "sum of the rewards"),
    "success": ("0/1", "reach: the goal within success_tolerance at the end (info['is_success']); track: the path "
                       "finished (terminated) with the final tracking error within success_tolerance"),
    "tracking_rms": ("m", "rms over the agent steps of ||target - position|| (tracking tasks: after the first 0.5 s)"),
    "tracking_max": ("m", "largest ||target - position|| over the same steps"),
    "final_error": ("m", "||target - position|| at the end"),
    "cost": ("", "episode cost: the sum over the agent steps of info['cost']"),
    "max_violation": ("", "largest sigma_i > 0 after any period (0 when every constraint held throughout)"),
    "sigma_over_bound": ("", "largest sigma_i / bound_i > 0 over the rows and periods, bound_i eq. (51) with the "
                             "scenario's supervisor parameters (the same yardstick for every filter; 0 when every "
                             "constraint held)"),
    "violation_rate": ("share", "periods that ended with some sigma_i > 0, over the periods"),
    "intervention_rate": ("share", "periods in which the filter corrected the command by more than 1e-3 rad/s "
                                   "(2-norm) or slowed the task's time scale below 0.999 (info['corrected_periods'])"),
    "stopped": ("share", "periods in which the filter dropped the command to keep the constraints (blocking, the "
                         "QP's stop fallback)"),
    "chattering": ("rad/s", "rms over the periods of ||c_k - c_(k-1)||, c the filter's correction (its output, "
                            "limited to v_max, minus the command; 0 without a filter)"),
    "steps": ("", "agent steps"),
    "periods": ("", "control periods"),
    "duration": ("s", "simulated time"),
}
#: The figures that depend on the machine (kept apart: the rest is the same on every machine and every executor).
TIMING_METRICS: dict[str, tuple[str, str]] = {
    "filter_us": ("µs", "the filter's mean wall time per control period"),
    "wall_s": ("s", "the episode's wall time, the environment's construction included"),
}


class EpisodeMetrics:
    """The figures of one episode (``EPISODE_METRICS``), fed one agent step at a time.

    Build it right after ``env.reset``, call ``step`` after every ``env.step`` and ``result`` at the end (``play``
    does this for a policy)::

        obs, info = env.reset(seed=s)
        m = EpisodeMetrics(env)
        while not done:
            obs, r, terminated, truncated, info = env.step(policy(obs))
            m.step(r, terminated, info)
            done = terminated or truncated
        figures = m.result()

    Args:
        env: an smgym environment (``gym.make("smgym/...")``, possibly wrapped, e.g. by ``SafetyFilter``). The
            filter in its control loop (``env.unwrapped.filter``) gives the stops; the loop's counts arrive in ``info``
            (``violated_periods``, ``corrected_periods``, ``chattering``).
    """

    def __init__(self, env: Any):
        base = env.unwrapped
        self._base = base
        self.dt = float(base.dt)
        self.reach = base.task.kind == "reach"
        self.tolerance = float(base.scenario.env.success_tolerance)
        self.bound = scenario_bound(base.scenario)
        self.ret = self.cost = self.chatter = self.filter_us = 0.0
        self.steps = self.periods = self.violated = self.corrected = 0
        self.errors: list[float] = []
        self.times: list[float] = []
        self.peak = np.full(self.bound.shape, -np.inf)
        self.t = 0.0
        self.success = False

    def step(self, reward: float, terminated: bool, info: dict) -> None:
        """One agent step's reward, termination and ``info``."""
        k = int(round((info["t"] - self.t) / self.dt))
        self.t = float(info["t"])
        self.steps += 1
        self.periods += k
        self.ret += float(reward)
        self.cost += float(info["cost"])
        self.violated += int(info["violated_periods"])
        self.corrected += int(info["corrected_periods"])
        self.chatter += float(info["chattering"]) ** 2 * k
        self.filter_us += float(self._base.filter_us_per_step) * k
        np.maximum(self.peak, info["sigma_max"], out=self.peak)
        self.errors.append(float(info["tracking_error"]))
        self.times.append(self.t)
        if self.reach:
            self.success = bool(info["is_success"])
        else:  # the reference runs on in time: finishing the path alone says nothing of the tracking
            self.success = bool(terminated) and self.errors[-1] <= self.tolerance

    def result(self) -> dict:
        """The episode's figures (``EPISODE_METRICS``, floats); ``timing`` has the machine-dependent one."""
        if not self.steps:
            raise ValueError("EpisodeMetrics.result() before any step")
        err = np.asarray(self.errors)
        if not self.reach:
            late = np.asarray(self.times) > TRANSIENT_S
            err = err[late] if late.any() else err
        periods = max(self.periods, 1)
        filt = self._base.filter
        top = float(self.peak.max())
        finite = np.isfinite(self.bound) & (self.bound > 0.0)
        ratio = float((self.peak[finite] / self.bound[finite]).max()) if finite.any() else 0.0
        ratio = max(ratio, 0.0)
        return {
            "return": self.ret,
            "success": float(self.success),
            "tracking_rms": float(np.sqrt(np.mean(err**2))),
            "tracking_max": float(err.max()),
            "final_error": self.errors[-1],
            "cost": self.cost,
            "max_violation": max(top, 0.0),
            "sigma_over_bound": ratio,
            "violation_rate": self.violated / periods,
            "intervention_rate": self.corrected / periods,
            "stopped": int(filt.stops) / periods,
            "chattering": math.sqrt(self.chatter / periods),
            "steps": float(self.steps),
            "periods": float(self.periods),
            "duration": self.t,
        }

    def timing(self) -> dict:
        """``filter_us``: the filter's mean wall time per period (µs) over the episode."""
        return {"filter_us": self.filter_us / max(self.periods, 1)}


def play(env: Any, policy: Any, seed: int, deterministic: bool = True) -> EpisodeMetrics:
    """One episode of ``policy`` (SB3's ``predict``, its mean action unless ``deterministic=False``) on ``env`` reset
    with ``seed``, measured."""
    obs, _ = env.reset(seed=seed)
    m = EpisodeMetrics(env)
    done = False
    while not done:
        action, _ = policy.predict(obs, deterministic=deterministic)
        obs, reward, terminated, truncated, info = env.step(action)
        m.step(reward, terminated, info)
        done = terminated or truncated
    return m
