"""
A moving obstacle, rendered to a GIF
====================================

On Panda-MovingObstacle a ball crosses the workspace on a path drawn per episode; the sliding-mode filter keeps the
links off it (python-fcl distance rows with the ball's velocity in d sigma / dt). PyBullet's TinyRenderer draws
each agent step headless (``render_mode="rgb_array"``) and imageio writes the frames as a GIF.
"""

from pathlib import Path

import gymnasium as gym
import imageio.v3 as iio
import matplotlib.pyplot as plt

import smgym  # noqa: F401  (registers the ids)
from smgym.sources import PseudoInverse


def main(steps: int = 40, out: str = "moving-obstacle.gif") -> Path:
    env = gym.make("smgym/Panda-MovingObstacle-v0", render_mode="rgb_array", width=320, height=240,
                   filter="sliding-mode")
    source = PseudoInverse(env)
    obs, _ = env.reset(seed=3)
    frames, worst = [env.render()], 0.0
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(source.predict(obs)[0])
        frames.append(env.render())
        worst = max(worst, info["max_violation"])
        if terminated or truncated:
            break
    env.close()
    path = Path(out)
    iio.imwrite(path, frames, extension=".gif", duration=40, loop=0)
    print(f"{len(frames)} frames -> {path} ({path.stat().st_size / 1e3:.0f} kB), max violation {worst:.4f}")
    plt.imshow(frames[-1])
    plt.axis("off")
    plt.title("the last frame")
    return path


if __name__ == "__main__":
    main()
