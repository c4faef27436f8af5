"""``SafetyFilter``: the sliding-mode supervisor (or a rival) between any action source and an smgym arm.

The paper's claim is that the supervisor "can be easily added as a supervisory block to pre-existing redundancy
resolution schemes". This wrapper does that for any source of joint velocity commands: a classical resolution,
a potential field, a stable-baselines3 policy. It installs the filter in the environment's control loop, so
the filter runs every control period, not at the agent's rate.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from ..filters import Filter, make_filter

MODES = ("task", "joint")


def filter_for(scenario, filter: str | Filter = "sliding-mode", mode: str = "task", **params: Any) -> Filter:
    """The filter ``SafetyFilter`` installs: a Filter object as it is, or one made by name for ``mode`` (the
    sliding-mode filter gets the mode; the QP keeps the task as equality rows in task mode, ignores it in joint
    mode, unless ``task`` is given)."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; valid modes are {list(MODES)}")
    if filter == "sliding-mode":
        params["mode"] = mode
    elif filter == "cbf-qp":
        params.setdefault("task", "equality" if mode == "task" else "none")
    return make_filter(filter, scenario, **params)


class SafetyFilter(gym.Wrapper):
    """Filter every control period of an smgym environment.

    Args:
        env: an smgym environment (``gym.make("smgym/...")``), possibly wrapped.
        filter: "sliding-mode" (default), "cbf-qp" (the rival QP, ``smgym.filters.CBFQPFilter``), "none", or a
            ``smgym.filters.Filter`` object.
        mode: "task", the paper's form: the correction acts in the null space of the task Jacobian and f_AR slows
            the task; "joint": B = I, the correction may use every joint (for sources that know no task).
        **params: the filter's parameters (for "sliding-mode": alpha, u_plus, law, alpha_ar, block_violation, ...;
            for "cbf-qp": task, task_weight, solver, fallback — task defaults to "equality" in task mode, "none" in
            joint mode).

    The sliding-mode filter keeps every supervised sigma_i below its chattering bound (51) or reports blocking
    and drops the command; the guard that makes this hold for any source (``block_violation``, default 1.0) is
    described in ``smgym.filters.SlidingModeFilter``.

    ``info["filter"]`` gains ``nominal`` and ``applied`` (the commanded and the applied joint velocity of the last
    control period, rad/s), ``intervened`` (control periods of this step where the filter changed the command),
    and ``us_per_step`` (the filter's wall time per control period), besides the filter's own diagnostics (active
    constraints, f_AR, blocking, ``stops``: periods since the reset in which the command was dropped).
    """

    def __init__(self, env: gym.Env, filter: str | Filter = "sliding-mode", mode: str = "task", **params: Any):
        base = env.unwrapped
        if not (hasattr(base, "set_filter") and hasattr(base, "constraints") and hasattr(base, "scenario")):
            raise TypeError(f"SafetyFilter needs an smgym environment (gym.make('smgym/...')) with a constraint "
                            f"interface; {type(base).__name__} has none")
        made = filter_for(base.scenario, filter, mode, **params)
        super().__init__(env)
        self.filter = base.set_filter(made)
        self.mode = mode
        self._count = 0

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)  # resets the filter too (which may zero its counters)
        self._count = self.filter.interventions
        return out

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        base = self.env.unwrapped
        diag = info["filter"]
        diag["nominal"] = base._action.copy()
        diag["applied"] = base.last_qdot.copy()
        diag["intervened"] = self.filter.interventions - self._count
        diag["us_per_step"] = base.filter_us_per_step
        self._count = self.filter.interventions
        return obs, reward, terminated, truncated, info
