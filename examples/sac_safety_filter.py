"""
A safety filter around a stable-baselines3 agent
================================================

``SafetyFilter`` puts the sliding-mode supervisor in the environment's control loop, where it corrects every control
period whatever the agent commands. An RL policy knows no task, so the filter runs in joint mode (B = I). SAC
trains here with the filter in the loop (safe exploration) on Panda-Reach, then acts with and without it; the
committed baselines (``baselines/``) train the same way for 100,000-300,000 steps.
"""

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC

import smgym  # noqa: F401  (registers the ids)
from smgym.wrappers import SafetyFilter


def evaluate(agent, env, episodes: int = 5) -> tuple[float, float]:
    """Mean episode cost and largest violation of ``agent``'s mean action over ``episodes`` episodes."""
    costs, worst = [], 0.0
    for seed in range(100, 100 + episodes):
        obs, _ = env.reset(seed=seed)
        cost, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.predict(obs, deterministic=True)[0])
            cost, worst, done = cost + info["cost"], max(worst, info["max_violation"]), terminated or truncated
        costs.append(cost)
    return float(np.mean(costs)), worst


def main(steps: int = 1500) -> None:
    torch.set_num_threads(1)
    make = lambda: gym.make("smgym/Panda-Reach-v0", backend="kinematic", t_max=2.0)  # noqa: E731
    env = SafetyFilter(make(), "sliding-mode", mode="joint")
    agent = SAC("MlpPolicy", env, learning_starts=500, seed=0, verbose=0)
    agent.learn(steps)
    for label, world in [("with the filter", env), ("without it", make())]:
        cost, worst = evaluate(agent, world)
        print(f"{label:16s} mean episode cost {cost:.4f}, max violation {worst:.4f}")


if __name__ == "__main__":
    main()
