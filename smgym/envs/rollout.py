"""Run an environment under the paper's own controller, for comparisons with the kinematic case study.

The controller is eq. (53) with b_c = 0, q_dot_cmd = J^+ (dv/dlambda lambda_dot_max + Kp_max e_p), computed
from the environment's state every agent step (use ``frame_skip=1`` for the paper's control rate) and given as
the normalised action q_dot_cmd / v_max, so that the installed filter and the backend do the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Rollout:
    """One episode: completed (path finished), t (s), tracking rms and max after ``settle`` s (m), the largest
    sigma of each constraint (name -> value), the constraints the filter left unsupervised, clipped actions."""

    completed: bool
    t: float
    rms: float
    max: float
    max_sigma: dict
    unsupervised: set
    action_clipped: int


def track(env, settle: float = 0.5) -> Rollout:
    """Drive ``env`` (an ``ArmEnv`` of a tracking scenario, unwrapped) with eq. (53) until the episode ends."""
    sc, point = env.scenario, env.point
    if sc.controller is None:
        raise ValueError(f"scenario {sc.name} has no [controller]: track() needs a tracking scenario")
    env.reset(seed=0)
    top = np.full(env.N, -np.inf)
    times, errors = [], []
    clipped = 0
    unsupervised: set = set()
    while True:
        kin = env.kinematics
        p_ref, dv = (x[0] for x in env.task.reference())
        qdot_cmd = sc.resolver.pinv(point.jacobian(kin)) @ sc.controller.command(point.position(kin), p_ref, dv)
        _, _, terminated, truncated, info = env.step(qdot_cmd / env.v_max)
        clipped += info["action_clipped"]
        top = np.maximum(top, env.evaluation.sigma)
        unsupervised.update(info["filter"].get("unsupervised", ()))
        times.append(info["t"])
        errors.append(info["tracking_error"])
        if terminated or truncated:
            break
    e = np.asarray(errors)[np.asarray(times) > settle]
    return Rollout(bool(terminated), float(times[-1]), float(np.sqrt(np.mean(e**2))), float(e.max()),
                   dict(zip(env.constraints.names, top.tolist())), unsupervised, clipped)
