"""Evaluate policies raw, under the sliding-mode filter and under the CBF-QP filter.

    python baselines/evaluate.py --env smgym/Planar6R-Reach-v0 --policy baselines/runs/planar6r-reach-ppo-s0 \\
        --policy source:pseudo-inverse [--episodes 10] [--filters none sliding-mode cbf-qp] [--seed 0]

A policy is a training run folder (``policy.pt`` + ``config.json`` from ``train.py``) or ``source:NAME`` for one of
``smgym.sources.SOURCES``. For each policy and filter it prints the mean return, the success rate (reach) or the
mean tracking error (track, rms after the first 0.5 s), the mean episode cost, the max violation over all episodes,
the share of control periods in which the filter stopped the command (blocking, or the QP's stop fallback), and the
filter's median µs per control period (``smgym.metrics``, as ``smgym bench`` measures them; a progress bar per row).
Filters run in joint mode for trained policies (they know no task), task mode for sources. For grids, seeds and
confidence intervals use ``smgym bench`` (``benchmarks/specs/``).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

from smgym import policies
from smgym.metrics import play


def load_policy(spec: str, env: gym.Env):
    """An object with SB3's ``predict`` for ``env`` (``smgym.policies.load``) and the filter mode it needs."""
    return policies.load(spec, env), policies.default_mode(spec)


check_spaces = policies.check_spaces


def evaluate(env_id: str, spec: str, filt: str, episodes: int, seed: int, env_kwargs: dict,
             progress: bool = False) -> dict:
    """``episodes`` episodes (reset seeds ``seed``, ``seed + 1``, ...) of ``spec`` under ``filt``: the mean over the
    episodes of every ``smgym.metrics.EPISODE_METRICS`` figure, except ``max_violation``, the largest over them, and
    ``filter_us``, the median over the episodes of the filter's mean µs per period (0 without a filter)."""
    import smgym  # noqa: F401
    from smgym.wrappers import SafetyFilter

    if not policies.is_source(spec):  # the run's own observation form (goal_conditioned, reward_type)
        env_kwargs = {**policies.observation_kwargs(spec), **env_kwargs}
    env = gym.make(env_id, **env_kwargs)
    policy, mode = load_policy(spec, env)
    if filt != "none":
        env = SafetyFilter(env, filt, mode=mode)
    figures, us = [], []
    eps = range(episodes)
    if progress:
        from tqdm import tqdm

        eps = tqdm(eps, desc=f"{spec} / {filt}", unit="episode", leave=False)
    for ep in eps:
        m = play(env, policy, seed + ep)
        figures.append(m.result())
        us.append(m.timing()["filter_us"])
    env.close()
    out = {k: float(np.mean([f[k] for f in figures])) for k in figures[0]}
    out["max_violation"] = max(f["max_violation"] for f in figures)
    out["filter_us"] = float(np.median(us)) if filt != "none" else 0.0
    return out


TABLE_HEAD = ("| env | policy | filter | return | {quality} | episode cost | max violation | stopped | "
              "filter µs/period |\n|---|---|---|---|---|---|---|---|---|")


def row(env_id: str, spec: str, filt: str, r: dict) -> str:
    """One markdown table row for ``evaluate``'s result ``r`` (success rate for reach, tracking error otherwise)."""
    quality = f"{100 * r['success']:.0f} %" if "Reach" in env_id else f"{1e3 * r['tracking_rms']:.2f} mm"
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
            r = evaluate(args.env, spec, filt, args.episodes, args.seed, {"backend": args.backend}, progress=True)
            print(row(args.env, spec, filt, r), flush=True)


if __name__ == "__main__":
    main()
