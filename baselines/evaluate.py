"""Evaluate policies raw, under the sliding-mode filter and under the CBF-QP filter.

    python baselines/evaluate.py --env smgym/Planar6R-Reach-v0 --policy baselines/runs/planar6r-reach-ppo-s0 \\
        --policy source:pseudo-inverse [--episodes 10] [--filters none sliding-mode cbf-qp] [--seed 0]

A policy is a training run folder (``policy.pt`` + ``config.json`` from ``train.py``) or ``source:NAME`` for one of
``smgym.sources.SOURCES``. For each policy and filter it prints the mean return, the success rate (reach) or the
mean tracking error (track, rms after the first 0.5 s), the mean episode cost, the max violation over all episodes,
the share of control periods in which the filter stopped the command (blocking, or the QP's stop fallback), and the
filter's median µs per control period (``smgym.metrics``, as ``smgym bench`` measures them; a progress bar per row).
Filters run in joint mode for trained policies (they know no task), task mode for sources. A trained policy acts with
its mean action; ``--stochastic`` samples its actions instead (torch seeded with each episode's reset seed, so a
row replays). For grids, seeds and confidence intervals use ``smgym bench`` (``benchmarks/specs/``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from smgym import policies
from smgym.envs import task_kind
from smgym.metrics import play


def load_policy(spec: str, env: gym.Env):
    """An object with SB3's ``predict`` for ``env`` (``smgym.policies.load``) and the filter mode it needs."""
    return policies.load(spec, env), policies.default_mode(spec)


check_spaces = policies.check_spaces


def episodes(env_id: str, spec: str, filt: str, seeds, env_kwargs: dict, progress: bool = False,
             deterministic: bool = True) -> list[dict]:
    """One episode of ``spec`` under ``filt`` per reset seed in ``seeds``: each its ``seed``, every
    ``smgym.metrics.EPISODE_METRICS`` figure and ``filter_us`` (the filter's mean µs per period, 0 without one).
    ``deterministic=False``: a trained policy samples its actions, torch's generator seeded with the reset seed."""
    import smgym  # noqa: F401
    from smgym.wrappers import SafetyFilter

    if not policies.is_source(spec):  # the run's own observation form (goal_conditioned, reward_type, frame_skip)
        env_kwargs = {**policies.observation_kwargs(spec), **env_kwargs}
    env = gym.make(env_id, **env_kwargs)
    policy, mode = load_policy(spec, env)
    if filt != "none":
        env = SafetyFilter(env, filt, mode=mode)
    seeds = list(seeds)
    out = []
    it = seeds
    if progress:
        from tqdm import tqdm

        it = tqdm(seeds, desc=f"{spec} / {filt}", unit="episode", leave=False)
    for seed in it:
        if not deterministic:
            import torch

            torch.manual_seed(int(seed))
        m = play(env, policy, int(seed), deterministic)
        out.append({"seed": int(seed), **m.result(),
                    "filter_us": m.timing()["filter_us"] if filt != "none" else 0.0})
    env.close()
    return out


def aggregate(eps: list[dict]) -> dict:
    """The figures of a list of ``episodes``: the mean of each, except ``max_violation``, the largest, and
    ``filter_us``, the median."""
    keys = [k for k in eps[0] if k != "seed"]
    out = {k: float(np.mean([e[k] for e in eps])) for k in keys}
    out["max_violation"] = max(e["max_violation"] for e in eps)
    out["filter_us"] = float(np.median([e["filter_us"] for e in eps]))
    return out


def evaluate(env_id: str, spec: str, filt: str, episodes_: int, seed: int, env_kwargs: dict,
             progress: bool = False) -> dict:
    """``episodes_`` episodes (reset seeds ``seed``, ``seed + 1``, ...) of ``spec`` under ``filt``, aggregated."""
    return aggregate(episodes(env_id, spec, filt, range(seed, seed + episodes_), env_kwargs, progress))


def parse_seeds(text: str) -> range:
    """``A-B`` (inclusive) or ``A`` as a range of reset seeds; ValueError naming the text otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", text)
    if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
        raise ValueError(f"--seeds must be A-B with 0 <= A <= B (or one seed A), got {text!r}")
    a = int(m.group(1))
    return range(a, int(m.group(2) or a) + 1)


#: the figures of each (policy, filter) in ``--json``'s file, besides the episodes themselves
JSON_FIGURES = ("success", "return", "cost", "max_violation", "stopped", "intervention_rate", "final_error",
                "filter_us")


def record(spec: str, filt: str, eps: list[dict], deterministic: bool = True) -> dict:
    """One (policy, filter) entry of ``--json``'s file: its figures (``aggregate``) and its episodes."""
    agg = aggregate(eps)
    entry = {"policy": spec, "filter": filt, "mode": policies.default_mode(spec) if filt != "none" else None,
             "deterministic": deterministic, "episodes": len(eps), **{k: agg[k] for k in JSON_FIGURES},
             "per_episode": eps}
    if not policies.is_source(spec):
        entry["fingerprint"] = policies.fingerprint(Path(spec))
    return entry


TABLE_HEAD = ("| env | policy | filter | return | {quality} | episode cost | max violation | stopped | "
              "filter µs/period |\n|---|---|---|---|---|---|---|---|---|")


def row(env_id: str, spec: str, filt: str, r: dict) -> str:
    """One markdown table row for ``evaluate``'s result ``r`` (success rate for reach, tracking error otherwise)."""
    reach = task_kind(env_id) == "reach"
    quality = f"{100 * r['success']:.0f} %" if reach else f"{1e3 * r['tracking_rms']:.2f} mm"
    return (f"| {env_id} | {spec} | {filt} | {r['return']:.2f} | {quality} | {r['cost']:.3g} | "
            f"{r['max_violation']:.3g} | {100 * r['stopped']:.1f} % | {r['filter_us']:.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", required=True)
    ap.add_argument("--policy", action="append", required=True)
    ap.add_argument("--filters", nargs="*", default=["none", "sliding-mode", "cbf-qp"])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1000, help="the first reset seed (episodes seed, seed + 1, ...)")
    ap.add_argument("--seeds", default=None, help="the reset seeds A-B (inclusive); replaces --seed and --episodes")
    ap.add_argument("--backend", default="kinematic")
    ap.add_argument("--json", type=Path, default=None, help="write every (policy, filter)'s figures and episodes")
    ap.add_argument("--stochastic", action="store_true", help="trained policies sample their actions")
    args = ap.parse_args()
    try:
        seeds = parse_seeds(args.seeds) if args.seeds else range(args.seed, args.seed + args.episodes)
        reach = task_kind(args.env) == "reach"
    except ValueError as e:
        ap.error(str(e))
    print(TABLE_HEAD.format(quality="success" if reach else "tracking error"))
    entries = []
    for spec in args.policy:
        for filt in args.filters:
            eps = episodes(args.env, spec, filt, seeds, {"backend": args.backend}, True, not args.stochastic)
            entries.append(record(spec, filt, eps, not args.stochastic))
            print(row(args.env, spec, filt, aggregate(eps)), flush=True)
    if args.json is not None:
        from smgym.bench.results import provenance

        doc = {"env": args.env, "backend": args.backend, "seeds": [seeds.start, seeds.stop - 1],
               "command": " ".join(["baselines/evaluate.py", *sys.argv[1:]]), **provenance(), "results": entries}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1) + "\n")
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
