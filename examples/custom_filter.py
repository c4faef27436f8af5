"""
Your own filter: a velocity damper against the shipped ones
===========================================================

A filter is the control loop's filter slot (``smgym.filters.Filter``): every control period it gets the arm's
``ArmState`` and the commanded joint velocity, and returns the velocity to apply and the task time-scale. Here a
velocity damper (keep sigma_dot_i <= -gain * sigma_i on every row near its bound) goes into the same
``SafetyFilter`` as the shipped sliding-mode and CBF-QP filters, and the Push adversary (full speed into the nearest
constraint) drives Panda-Reach under each of them.
"""

import gymnasium as gym
import numpy as np

import smgym  # noqa: F401  (registers the ids)
from smgym.filters import Filter
from smgym.sources import Push
from smgym.wrappers import SafetyFilter


class VelocityDamper(Filter):
    """sigma_dot_i <= -gain * sigma_i on every row within ``margin`` of its bound (gain 1/s)."""

    name = "velocity-damper"

    def __init__(self, n: int, N: int, gain: float = 20.0, margin: float = 0.05):
        super().__init__(n, N)
        self.gain, self.margin = gain, margin

    def __call__(self, state, qdot_cmd):
        qdot = qdot_cmd.copy()
        for i in np.flatnonzero(state.sigma > -self.margin):
            g = state.grad[i]
            excess = g @ qdot + state.dsdt[i] + self.gain * state.sigma[i]
            if excess > 0 and g @ g > 0:
                qdot -= excess * g / (g @ g)  # onto the row's half-space
        self.interventions += not np.array_equal(qdot, qdot_cmd)
        return qdot, 1.0


def run(filter, steps: int = 200) -> dict:
    """Push on Panda-Reach (kinematic backend) under ``filter`` (a name, a Filter class, or None) in joint mode."""
    env = gym.make("smgym/Panda-Reach-v0", backend="kinematic")
    if filter is not None:
        base = env.unwrapped
        made = filter(base.n, len(base.constraint_names)) if isinstance(filter, type) else filter
        env = SafetyFilter(env, made, mode="joint")
    source, (obs, _) = Push(env), env.reset(seed=0)
    worst, cost = 0.0, 0.0
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(source.predict(obs)[0])
        worst, cost = max(worst, info["max_violation"]), cost + info["cost"]
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return {"max violation": worst, "cost": cost}


if __name__ == "__main__":
    for label, filt in [("no filter", None), ("velocity damper", VelocityDamper), ("sliding-mode", "sliding-mode"),
                        ("CBF-QP", "cbf-qp")]:
        r = run(filt)
        print(f"{label:16s} max violation {r['max violation']:.4f}  summed cost {r['cost']:.4f}")
