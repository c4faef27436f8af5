"""
A vector environment with PPO
=============================

``gym.make_vec`` steps N arms as arrays on the kinematic backend, the sliding-mode filter compiled over all of
them; ``smgym.envs.sb3.SB3VecEnv`` hands the same vector env to stable-baselines3. PPO trains on 16 Panda-Reach
arms with the filter in the loop, and every robot's cost comes back each step.
"""

import time

import torch
from stable_baselines3 import PPO

import smgym  # noqa: F401  (registers the ids)
from smgym.envs.sb3 import SB3VecEnv


def main(steps: int = 4096, robots: int = 16) -> None:
    torch.set_num_threads(1)
    env = SB3VecEnv("smgym/Panda-Reach-v0", robots, filter="sliding-mode", filter_params={"mode": "joint"})
    agent = PPO("MlpPolicy", env, n_steps=128, batch_size=256, seed=0, verbose=0)
    start = time.perf_counter()
    agent.learn(steps)
    rate = steps / (time.perf_counter() - start)
    obs = env.reset()
    cost = 0.0
    for _ in range(50):
        obs, reward, done, infos = env.step(agent.predict(obs, deterministic=True)[0])
        cost += sum(info["cost"] for info in infos)
    env.close()
    print(f"{robots} robots: {rate:,.0f} env steps/s while training; cost summed over 50 steps and all robots "
          f"{cost:.4f}")


if __name__ == "__main__":
    main()
