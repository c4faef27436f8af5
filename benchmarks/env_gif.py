"""An animated GIF of an environment: a source's episodes under a filter, one frame per agent step.

    .venv/bin/python benchmarks/env_gif.py smgym/Iiwa-Shelf-v0 [--source pseudo-inverse] [--filter sliding-mode]
        [--mode task] [--episodes 6] [--seed 0] [--backend kinematic] [--out benchmarks/results/iiwa-shelf.gif]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio

import smgym  # noqa: F401  (registers the ids)
from smgym.envs import ENV_IDS
from smgym.sources import SOURCES
from smgym.wrappers.safety_filter import SafetyFilter, filter_for


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("env_id", choices=list(ENV_IDS))
    ap.add_argument("--source", default="pseudo-inverse", choices=list(SOURCES))
    ap.add_argument("--filter", default="sliding-mode", choices=["none", "sliding-mode", "cbf-qp"])
    ap.add_argument("--mode", default="task", choices=["task", "joint"])
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", default="kinematic", choices=["kinematic", "pybullet"])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    out = args.out or Path(__file__).parent / "results" / f"{ENV_IDS[args.env_id]}.gif"
    env = gym.make(args.env_id, backend=args.backend, render_mode="rgb_array", width=320, height=240)
    base = env.unwrapped
    env = SafetyFilter(env, filter_for(base.scenario, args.filter, args.mode, actuation=base.actuation))
    policy = SOURCES[args.source](env)
    frames = []
    for k in range(args.episodes):
        obs, _ = env.reset(seed=args.seed + k)
        frames.append(env.render())
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            frames.append(env.render())
            done = terminated or truncated
        print(f"episode {k}: {'reached' if info.get('is_success') else 'not reached'}, max violation "
              f"{info['max_violation']:.4f}", flush=True)
    env.close()
    frames = frames[::4]  # 12.5 frames per simulated second
    imageio.mimsave(out, frames, duration=4000 / base.metadata["render_fps"], loop=0)
    print(f"wrote {out} ({len(frames)} frames)")


if __name__ == "__main__":
    main()
