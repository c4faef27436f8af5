"""Train a stable-baselines3 policy on an smgym environment, optionally with the sliding-mode filter in the loop.

    python baselines/train.py --config baselines/configs/planar6r-reach-ppo.toml [--safe] [--steps N] [--seed S]

A config file names the environment id, the algorithm (ppo or sac), the number of environment steps and the
algorithm's keyword arguments. ``--safe`` trains with ``SafetyFilter(mode="joint")`` inside the loop (safe
exploration). The run writes, under ``baselines/runs/<name>/``: ``policy.pt`` (the policy network's weights only:
``torch.load(weights_only=True)`` loads them without unpickling code), ``config.json`` (what is needed to rebuild
the policy: the config, the seed, the command), ``monitor.csv`` (SB3's Monitor: return, length, and the episode's
summed cost) and ``curve.png`` (the learning curve).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import gymnasium as gym
import numpy as np

ROOT = Path(__file__).resolve().parent
ALGOS = ("ppo", "sac")


class EpisodeCost(gym.Wrapper):
    """Adds ``episode_cost`` (the running sum of ``info["cost"]``) to every info, for Monitor's info_keywords."""

    def reset(self, **kwargs):
        self.total = 0.0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.total += info["cost"]
        info["episode_cost"] = self.total
        return obs, reward, terminated, truncated, info


def load_config(path: Path) -> dict:
    with open(path, "rb") as fh:
        cfg = tomllib.load(fh)
    for key in ("env", "algo", "steps"):
        if key not in cfg:
            raise ValueError(f"{path}: missing key {key!r}")
    if cfg["algo"] not in ALGOS:
        raise ValueError(f"{path}: unknown algo {cfg['algo']!r}; valid algos are {list(ALGOS)}")
    if "her" in cfg and (cfg["algo"] != "sac" or not cfg.get("env_kwargs", {}).get("goal_conditioned")):
        raise ValueError(f"{path}: [her] needs algo = 'sac' and env_kwargs goal_conditioned = true")
    return cfg


def make_env(cfg: dict, safe: bool, monitor_file: str | None = None):
    from stable_baselines3.common.monitor import Monitor

    import smgym  # noqa: F401
    from smgym.wrappers import SafetyFilter

    env = gym.make(cfg["env"], **cfg.get("env_kwargs", {}))
    if safe:
        env = SafetyFilter(env, mode="joint")
    env = EpisodeCost(env)
    return Monitor(env, monitor_file, info_keywords=("episode_cost", "is_success") if "Reach" in cfg["env"]
                   else ("episode_cost",))


def train(cfg: dict, *, safe: bool, seed: int, out: Path, steps: int | None = None) -> dict:
    import torch
    from stable_baselines3 import PPO, SAC

    torch.set_num_threads(1)  # 2 cores: more threads make the updates slower
    out.mkdir(parents=True, exist_ok=True)
    env = make_env(cfg, safe, str(out / "monitor"))
    algo = {"ppo": PPO, "sac": SAC}[cfg["algo"]]
    model = algo(policy_name(env.observation_space), env, seed=seed, verbose=0, device="cpu", **algo_kwargs(cfg))
    start = time.perf_counter()
    total = int(steps or cfg["steps"])
    model.learn(total_timesteps=total, callback=progress_bar(total, f"{out.name}"))
    wall = time.perf_counter() - start
    torch.save(model.policy.state_dict(), out / "policy.pt")
    meta = {"config": cfg, "safe": safe, "seed": seed, "steps": int(steps or cfg["steps"]), "wall_s": wall,
            "command": " ".join(sys.argv)}
    (out / "config.json").write_text(json.dumps(meta, indent=2) + "\n")
    plot_curve(out / "monitor.monitor.csv", out / "curve.png", f"{cfg['env']} {cfg['algo']}{' safe' if safe else ''}")
    env.close()
    return meta


def policy_name(space) -> str:
    """SB3's policy for an observation space: MultiInputPolicy for the Dict of ``goal_conditioned=True``."""
    return "MultiInputPolicy" if isinstance(space, gym.spaces.Dict) else "MlpPolicy"


def algo_kwargs(cfg: dict) -> dict:
    """The algorithm's keywords; a ``[her]`` table (off-policy algos, goal-conditioned envs) adds SB3's
    HerReplayBuffer with its keywords (``n_sampled_goal``, ``goal_selection_strategy``)."""
    kw = dict(cfg.get("algo_kwargs", {}))
    if "her" in cfg:
        from stable_baselines3 import HerReplayBuffer

        kw.update(replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs=dict(cfg["her"]))
    return kw


def progress_bar(total: int, desc: str):
    """An SB3 callback that shows the environment steps done, their rate and the ETA (tqdm, on stderr)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, desc=desc, unit="step", dynamic_ncols=True, mininterval=1.0)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return Progress()


def plot_curve(csv: Path, png: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.genfromtxt(csv, delimiter=",", names=True, skip_header=1)
    data = np.atleast_1d(data)
    steps = np.cumsum(data["l"])
    fig, ax = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    ax[0].plot(steps, data["r"])
    ax[0].set_ylabel("episode return")
    ax[1].plot(steps, data["episode_cost"])
    ax[1].set_ylabel("episode cost")
    ax[1].set_xlabel("environment steps")
    ax[0].set_title(title)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--safe", action="store_true", help="train with the sliding-mode filter in the loop")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=None, help="override the config's number of steps")
    ap.add_argument("--out", type=Path, default=None, help="default baselines/runs/<config stem>[-safe]-s<seed>")
    args = ap.parse_args()
    cfg = load_config(args.config)
    out = args.out or ROOT / "runs" / f"{args.config.stem}{'-safe' if args.safe else ''}-s{args.seed}"
    meta = train(cfg, safe=args.safe, seed=args.seed, out=out, steps=args.steps)
    print(f"trained {cfg['env']} {cfg['algo']} for {meta['steps']} steps in {meta['wall_s']:.0f} s -> {out}")


if __name__ == "__main__":
    main()
