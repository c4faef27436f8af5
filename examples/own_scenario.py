"""
Your own robot and scenario file
================================

``xarm6-reach.toml`` (next to this script) describes a robot smgym does not ship, UFACTORY's xArm 6 from
``pybullet_data``: its URDF, the task point, a goal box, the supervisor's gains, a table, a wall and three joint
ranges. Any id's ``gym.make`` takes it as ``scenario=``; here the resolved-rate source ``PseudoInverse`` reaches for
random goals under the sliding-mode filter on PyBullet.
"""

from pathlib import Path

import gymnasium as gym

import smgym  # noqa: F401  (registers the ids)
from smgym import scenario
from smgym.sources import PseudoInverse

# next to this script (the gallery runs it from its own folder, where __file__ is not set)
FILE = (Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()) / "xarm6-reach.toml"


def main(episodes: int = 5) -> None:
    sc = scenario.load(FILE)
    print(f"{sc.title}: {sc.robot.n} joints, {sc.constraints.size} constraint rows {list(sc.constraints.names)}")
    env = gym.make("smgym/Panda-Reach-v0", scenario=str(FILE), backend="pybullet", filter="sliding-mode")
    source = PseudoInverse(env)
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        worst, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(source.predict(obs)[0])
            worst, steps, done = max(worst, info["max_violation"]), steps + 1, terminated or truncated
        print(f"goal {seed}: reached {bool(info['is_success'])} in {steps} agent steps, max violation {worst:.4f}")
    env.close()


if __name__ == "__main__":
    main()
