"""The installed wheel, away from the checkout: every id made and stepped on both backends (with the sliding-mode
filter), the vector env, and a scenario file from outside the package (examples/xarm6-reach.toml, copied here).

    python .ci/wheel_smoke.py SCENARIO.toml     (run by `make wheel-check` from a temporary folder)
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import smgym
from smgym import scenario


def main(scenario_file: str) -> None:
    here = Path(smgym.__file__).resolve()
    print(f"smgym {smgym.__version__} from {here.parent}")
    for env_id in smgym.ENV_IDS:
        for backend in ("kinematic", "pybullet"):
            env = gym.make(env_id, backend=backend, filter="sliding-mode")
            obs, _ = env.reset(seed=0)
            for _ in range(3):
                obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert np.all(np.isfinite(obs)) and np.isfinite(reward), (env_id, backend)
            env.close()
            print(f"{env_id} ({backend}): 3 steps, reward {reward:.3f}, cost {info['cost']:.3g}")
    vec = gym.make_vec("smgym/Panda-Reach-v0", num_envs=4, filter="sliding-mode")
    vec.reset(seed=0)
    obs, *_ = vec.step(vec.action_space.sample())
    assert obs.shape[0] == 4 and np.all(np.isfinite(obs))
    vec.close()
    print("gym.make_vec('smgym/Panda-Reach-v0', num_envs=4): 1 step")
    sc = scenario.load(scenario_file)
    env = gym.make("smgym/Panda-Reach-v0", scenario=scenario_file, backend="pybullet", filter="sliding-mode")
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    env.close()
    print(f"{scenario_file}: {sc.title}, {sc.robot.n} joints, {sc.constraints.size} rows, 3 steps on PyBullet")


if __name__ == "__main__":
    main(sys.argv[1])
