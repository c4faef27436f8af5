"""Evaluate policies raw, under the sliding-mode filter and under the CBF-QP filter.

    python baselines/evaluate.py --env smgym/Planar6R-Reach-v0 --policy baselines/runs/planar6r-reach-ppo-s0 \\
        --policy source:pseudo-inverse [--episodes 10] [--filters none sliding-mode cbf-qp] [--seed 0]

A policy is a training run folder (``policy.pt`` + ``config.json`` from ``train.py``) or ``source:NAME`` for one of
``smgym.sources.SOURCES``. For each policy and filter it prints the mean return, the success rate (reach) or the
mean tracking error (track), the mean episode cost, the max violation over all episodes, the share of control
periods in which the filter stopped the command (blocking, or the QP's stop fallback), and the filter's median µs
per control period. Filters run in joint mode for trained policies (they know no task), task mode for sources.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np


def load_policy(spec: str, env: gym.Env):
    """An object with SB3's ``predict`` for ``env``: a source by name, or a trained run's weights."""
    if spec.startswith("source:"):
        from smgym.sources import SOURCES

        name = spec.split(":", 1)[1]
        if name not in SOURCES:
            raise ValueError(f"unknown source {name!r}; valid sources are {sorted(SOURCES)}")
        return SOURCES[name](env), "task"
    run = Path(spec)
    if not (run / "policy.pt").is_file() or not (run / "config.json").is_file():
        raise FileNotFoundError(f"{run} is not a training run: it needs policy.pt and config.json (baselines/train.py)")
    import torch
    from stable_baselines3 import PPO, SAC

    torch.set_num_threads(1)  # small MLPs: threads only contend with the simulation on a small machine

    meta = json.loads((run / "config.json").read_text())
    cfg = meta["config"]
    algo = {"ppo": PPO, "sac": SAC}[cfg["algo"]]
    model = algo("MlpPolicy", env, device="cpu", **cfg.get("algo_kwargs", {}))
    try:
        state = torch.load(run / "policy.pt", weights_only=True)
        model.policy.load_state_dict(state)
    except Exception as e:  # a corrupt file, or weights of another network shape
        raise ValueError(f"{run / 'policy.pt'} cannot be loaded into a {cfg['algo']} policy for {env.spec.id}: "
                         f"{e}") from None
    return model, "joint"


def check_spaces(policy, env: gym.Env) -> None:
    """The policy's action and observation spaces must be the environment's (checked before the first step)."""
    for what in ("action_space", "observation_space"):
        mine, theirs = getattr(policy, what, None), getattr(env, what)
        if mine is not None and (mine.shape != theirs.shape or not np.allclose(mine.low, theirs.low)
                                 or not np.allclose(mine.high, theirs.high)):
            raise ValueError(f"the policy's {what} {mine} does not match the environment's {theirs}")


def evaluate(env_id: str, spec: str, filt: str, episodes: int, seed: int, env_kwargs: dict) -> dict:
    import smgym  # noqa: F401
    from smgym.wrappers import SafetyFilter

    env = gym.make(env_id, **env_kwargs)
    policy, mode = load_policy(spec, env)
    check_spaces(policy, env)
    if filt != "none":
        env = SafetyFilter(env, filt, mode=mode)
    returns, costs, errors, successes, us = [], [], [], [], []
    stops = periods = 0
    worst = 0.0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total = cost = 0.0
        errs = []
        done = False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            cost += info["cost"]
            worst = max(worst, info["max_violation"])
            errs.append(info["tracking_error"])
            if filt != "none":
                us.append(info["filter"]["us_per_step"])
            done = terminated or truncated
        stops += env.unwrapped.filter.stops  # this episode's (the filters count from their reset)
        periods += round(info["t"] / env.unwrapped.dt)
        returns.append(total)
        costs.append(cost)
        errors.append(float(np.mean(errs)))
        successes.append(bool(info.get("is_success", False)))
    env.close()
    return {"return": float(np.mean(returns)), "success": float(np.mean(successes)),
            "tracking_error": float(np.mean(errors)), "cost": float(np.mean(costs)), "max_violation": worst,
            "filter_us": float(np.median(us)) if us else 0.0, "stopped": stops / max(periods, 1)}


TABLE_HEAD = ("| env | policy | filter | return | {quality} | episode cost | max violation | stopped | "
              "filter µs/period |\n|---|---|---|---|---|---|---|---|---|")


def row(env_id: str, spec: str, filt: str, r: dict) -> str:
    """One markdown table row for ``evaluate``'s result ``r`` (success rate for reach, tracking error otherwise)."""
    quality = f"{100 * r['success']:.0f} %" if "Reach" in env_id else f"{1e3 * r['tracking_error']:.2f} mm"
    return (f"| {env_id} | {spec} | {filt} | {r['return']:.2f} | {quality} | {r['cost']:.3g} | "
            f"{r['max_violation']:.3g} | {100 * r['stopped']:.1f} % | {r['filter_us']:.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", required=True)
    ap.add_argument("--policy", action="append", required=True)
    ap.add_argument("--filters", nargs="*", default=["none", "sliding-mode", "cbf-qp"])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--backend", default="kinematic")
    args = ap.parse_args()
    print(TABLE_HEAD.format(quality="success" if "Reach" in args.env else "tracking error"))
    for spec in args.policy:
        for filt in args.filters:
            r = evaluate(args.env, spec, filt, args.episodes, args.seed, {"backend": args.backend})
            print(row(args.env, spec, filt, r), flush=True)


if __name__ == "__main__":
    main()
