"""Train a stable-baselines3 policy on an smgym environment, optionally with the sliding-mode filter in the loop.

    python baselines/train.py --config baselines/configs/panda-reach-sac-her.toml [--safe] [--steps N] [--seed S]
        [--out DIR] [--resume]

A config file names the environment id, the algorithm (ppo, sac, or tqc from sb3-contrib), the number of environment
steps and the algorithm's keyword arguments; optional keys:

- ``env_kwargs``: ``gym.make`` keywords (backend, ``goal_conditioned``, ``reward_type``, scenario overrides such as
  ``frame_skip`` and ``t_max``);
- ``[her]``: SB3's ``HerReplayBuffer`` with these keywords (sac or tqc on a ``goal_conditioned`` env);
- ``n_envs``: train on the vector environment (``smgym.envs.sb3.SB3VecEnv``, kinematic backend) of that many arms;
- ``checkpoint_every``: environment steps between checkpoints (default: a tenth of the run).

``--safe`` trains with the sliding-mode filter in the loop (``SafetyFilter(mode="joint")``, or the vector env's
``filter="sliding-mode"`` in joint mode): safe exploration. The run writes, under ``baselines/runs/<name>/``:
``policy.pt`` (the policy network's weights only: ``torch.load(weights_only=True)`` loads them without unpickling
code), ``config.json`` (what is needed to rebuild the policy: the config, the seed, the command; and what the run
cost: its wall time, steps per second, and ``training_cost``, the sum of ``info["cost"]`` over every training step),
``monitor.monitor.csv`` (return, length, summed cost and success per training episode), ``curve.png`` (the learning
curve) and ``checkpoint/`` (the model and its replay buffer, every ``checkpoint_every`` steps: ``--resume`` continues
an interrupted run from there; not committed).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnvWrapper

from smgym.policies import ALGOS, algorithm, policy_name

ROOT = Path(__file__).resolve().parent
OFF_POLICY = ("sac", "tqc")
CHECKPOINT = "checkpoint"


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
    goal = cfg.get("env_kwargs", {}).get("goal_conditioned")
    if "her" in cfg and (cfg["algo"] not in OFF_POLICY or not goal):
        raise ValueError(f"{path}: [her] needs algo = 'sac' or 'tqc' and env_kwargs goal_conditioned = true")
    n = cfg.get("n_envs")
    if n is not None and (not isinstance(n, int) or isinstance(n, bool) or n < 1):
        raise ValueError(f"{path}: n_envs must be a positive integer, got {n!r}")
    if n is not None and goal:
        raise ValueError(f"{path}: n_envs (the vector env) has the flat observation only; drop goal_conditioned")
    every = cfg.get("checkpoint_every")
    if every is not None and (not isinstance(every, int) or every < 1):
        raise ValueError(f"{path}: checkpoint_every must be a positive number of steps, got {every!r}")
    return cfg


def make_env(cfg: dict, safe: bool, monitor_file: str | None = None, append: bool = False):
    """The training environment: Monitor-ed, with ``episode_cost`` and (reach) ``is_success`` per episode; with
    ``n_envs`` the vector env under ``VecMonitor``. ``append`` keeps an existing monitor file (``--resume``)."""
    import smgym  # noqa: F401
    from smgym.envs import task_kind
    from smgym.wrappers import SafetyFilter

    kwargs = dict(cfg.get("env_kwargs", {}))
    keywords = monitor_keys(task_kind(cfg["env"], kwargs.get("scenario")))
    if cfg.get("n_envs"):
        from stable_baselines3.common.vec_env import VecMonitor

        from smgym.envs.sb3 import SB3VecEnv

        kwargs.pop("backend", None)  # the vector env is kinematic
        if safe:
            kwargs.update(filter="sliding-mode", filter_params={"mode": "joint"})
        vec = SB3VecEnv(cfg["env"], cfg["n_envs"], **kwargs)
        if monitor_file is not None and append:
            monitor_file = _append_target(monitor_file)
        return VecMonitor(VecEpisodeCost(vec), monitor_file, info_keywords=keywords)
    from stable_baselines3.common.monitor import Monitor

    env = gym.make(cfg["env"], **kwargs)
    if safe:
        env = SafetyFilter(env, mode="joint")
    return Monitor(EpisodeCost(env), monitor_file, info_keywords=keywords, override_existing=not append)


def monitor_keys(kind: str) -> tuple[str, ...]:
    """The info keys a monitor records per episode: the episode cost, and for reach tasks the success."""
    return ("episode_cost", "is_success") if kind == "reach" else ("episode_cost",)


def _append_target(monitor_file: str) -> str:
    """VecMonitor always starts a new file: on resume it writes a side file that ``train`` appends afterwards."""
    return monitor_file + ".resumed"


class VecEpisodeCost(VecEnvWrapper):
    """``EpisodeCost`` for an SB3 VecEnv: ``episode_cost`` in every robot's info."""

    def reset(self):
        self.total = np.zeros(self.num_envs)
        return self.venv.reset()

    def step_wait(self):
        obs, reward, done, infos = self.venv.step_wait()
        for i, info in enumerate(infos):
            self.total[i] += info["cost"]
            info["episode_cost"] = float(self.total[i])
        self.total[done] = 0.0
        return obs, reward, done, infos


def train(cfg: dict, *, safe: bool, seed: int, out: Path, steps: int | None = None, resume: bool = False) -> dict:
    """Train (or, with ``resume``, continue from ``out/checkpoint``) and write the run folder; returns config.json's
    content."""
    import torch

    torch.set_num_threads(1)  # 2 cores: more threads make the updates slower
    out.mkdir(parents=True, exist_ok=True)
    total = int(steps or cfg["steps"])
    ckpt = out / CHECKPOINT
    state = json.loads((ckpt / "state.json").read_text()) if resume and (ckpt / "state.json").is_file() else None
    if resume and state is None:
        raise ValueError(f"--resume: {ckpt} holds no checkpoint (state.json); train without --resume")
    monitor = str(out / "monitor")
    if state is not None:
        _truncate_monitor(out / "monitor.monitor.csv", state["steps"])
    env = make_env(cfg, safe, monitor, append=state is not None)
    algo = algorithm(cfg["algo"])
    if state is None:
        model = algo(policy_name(env.observation_space), env, seed=seed, verbose=0, device="cpu", **algo_kwargs(cfg))
        done, cost0, wall0 = 0, 0.0, 0.0
    else:
        model = algo.load(ckpt / "model.zip", env=env, device="cpu")
        if cfg["algo"] in OFF_POLICY:
            load_replay_buffer(model, ckpt / "replay.pkl")
        done, cost0, wall0 = int(state["steps"]), float(state["training_cost"]), float(state["wall_s"])
    every = int(cfg.get("checkpoint_every") or max(1000, total // 10))
    tally = CostTally(cost0)
    start = time.perf_counter()
    checkpoints = Checkpoints(ckpt, every, cfg["algo"] in OFF_POLICY, tally,
                              lambda: wall0 + time.perf_counter() - start)
    model.learn(total_timesteps=max(total - done, 0), reset_num_timesteps=state is None,
                callback=CallbackList([tally, checkpoints, Progress(total, out.name, done)]))
    wall = wall0 + time.perf_counter() - start
    env.close()
    if state is not None and cfg.get("n_envs"):
        _append_monitor(out / "monitor.monitor.csv", Path(_append_target(monitor) + ".monitor.csv"))
    torch.save(model.policy.state_dict(), out / "policy.pt")
    meta = {"config": cfg, "safe": safe, "seed": seed, "steps": total, "wall_s": wall,
            "steps_per_s": total / wall if wall > 0 else None, "training_cost": tally.total,
            "machine": {"host": platform.node(), "cpus": os.cpu_count(), "torch_threads": torch.get_num_threads()},
            "resumed_at": None if state is None else int(state["steps"]),
            "command": " ".join(["baselines/train.py", *sys.argv[1:]])}
    (out / "config.json").write_text(json.dumps(meta, indent=2) + "\n")
    plot_curve(out / "monitor.monitor.csv", out / "curve.png", f"{cfg['env']} {cfg['algo']}{' safe' if safe else ''}")
    return meta


def load_replay_buffer(model, path: Path) -> None:
    """A checkpoint's replay buffer into ``model``. HER's drops the unfinished last episode, as it should: the
    resumed run starts a new one (its warning about it is silenced)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The last trajectory in the replay buffer will be truncated")
        model.load_replay_buffer(path)


def algo_kwargs(cfg: dict) -> dict:
    """The algorithm's keywords; a ``[her]`` table (off-policy algos, goal-conditioned envs) adds SB3's
    HerReplayBuffer with its keywords (``n_sampled_goal``, ``goal_selection_strategy``)."""
    kw = dict(cfg.get("algo_kwargs", {}))
    if "her" in cfg:
        from stable_baselines3 import HerReplayBuffer

        kw.update(replay_buffer_class=HerReplayBuffer, replay_buffer_kwargs=dict(cfg["her"]))
    return kw


class CostTally(BaseCallback):
    """Sums ``info["cost"]`` over every training step of every env (``total``), from ``start``."""

    def __init__(self, start: float = 0.0):
        super().__init__()
        self.total = float(start)

    def _on_step(self) -> bool:
        self.total += sum(float(info["cost"]) for info in self.locals["infos"])
        return True


class Checkpoints(BaseCallback):
    """Writes ``folder/model.zip`` (and ``replay.pkl`` for off-policy algos) and ``state.json`` (steps, training
    cost, wall time so far: ``wall()``) every ``every`` environment steps."""

    def __init__(self, folder: Path, every: int, buffer: bool, tally: CostTally, wall):
        super().__init__()
        self.folder, self.every, self.buffer, self.tally, self.wall = folder, every, buffer, tally, wall

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        if n // self.every > (n - self.training_env.num_envs) // self.every:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.model.save(self.folder / "model.zip")
            if self.buffer:
                self.model.save_replay_buffer(self.folder / "replay.pkl")
            state = {"steps": int(n), "training_cost": self.tally.total, "wall_s": self.wall()}
            (self.folder / "state.json").write_text(json.dumps(state) + "\n")
        return True


def _truncate_monitor(csv: Path, steps: int) -> None:
    """Drop the monitor rows of episodes that ended after the checkpoint (they are run again on resume)."""
    if not csv.is_file():
        return
    lines = csv.read_text().splitlines(keepends=True)
    head, rows = lines[:2], lines[2:]
    keep, n = [], 0
    for line in rows:
        n += int(float(line.split(",")[1]))
        if n > steps:
            break
        keep.append(line)
    csv.write_text("".join(head + keep))


def _append_monitor(csv: Path, extra: Path) -> None:
    """Append the rows of a resumed VecMonitor file to the run's monitor file."""
    if extra.is_file():
        rows = extra.read_text().splitlines(keepends=True)[2:]
        with open(csv, "a") as fh:
            fh.writelines(rows)
        extra.unlink()


class Progress(BaseCallback):
    """Shows the environment steps done, their rate and the ETA (tqdm, on stderr)."""

    def __init__(self, total: int, desc: str, initial: int = 0):
        super().__init__()
        self.total, self.desc, self.initial = total, desc, initial

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=self.total, initial=self.initial, desc=self.desc, unit="step", dynamic_ncols=True,
                        mininterval=1.0)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def read_monitor(csv: Path) -> np.ndarray:
    """A run's monitor file as a structured array (r, l, t, episode_cost, is_success per training episode)."""
    data = np.genfromtxt(csv, delimiter=",", names=True, skip_header=1, dtype=None, encoding="utf-8")
    return np.atleast_1d(data)


def plot_curve(csv: Path, png: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_monitor(csv)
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
    ap.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    args = ap.parse_args()
    cfg = load_config(args.config)
    out = args.out or ROOT / "runs" / f"{args.config.stem}{'-safe' if args.safe else ''}-s{args.seed}"
    meta = train(cfg, safe=args.safe, seed=args.seed, out=out, steps=args.steps, resume=args.resume)
    print(f"trained {cfg['env']} {cfg['algo']} for {meta['steps']} steps in {meta['wall_s']:.0f} s "
          f"(training cost {meta['training_cost']:.4g}) -> {out}")


if __name__ == "__main__":
    main()
