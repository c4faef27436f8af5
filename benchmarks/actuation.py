"""Which filter for torque-limited arms: the alternatives of issue 10, measured on PyBullet with actuation "limited".

Variants of the sliding-mode filter (``SlidingModeFilter`` keywords):
- paper: ``actuation="ideal"``, the paper's supervisor (phi with the commanded velocity, Assumption 1); the
  velocity interface then cuts its output at the acceleration limits;
- reachable: ``actuation="limited", brake_share=None``: phi with the velocity the joints will really reach, the
  output one they can reach (direction kept), the reference advancing with the task motion;
- braking 0.5 (the default) and braking 1.0: the same, plus the braking-aware K (phi_i = sigma_i + max(K_i
  sigma_dot_i, D_i), D_i the row's stopping distance at that share of the acceleration limits) and guards that
  judge where a stop would end.
For each: the largest sigma / bound (eq. (51), the scenario's K) over every environment under the ``push`` and
``greedy`` adversaries in both modes (``--periods`` control periods per cell, ``smgym.stress.measure``), the
periods whose promise broke (measured motion), and the mean tracking error of the pseudo-inverse source on the
three tracking environments (task mode, one episode, seed 1000, as issue 10's comparison script measured them).

    .venv/bin/python benchmarks/actuation.py [--periods 5000]

Writes benchmarks/results/actuation.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import smgym  # noqa: F401
from smgym import stress
from smgym.envs import ENV_IDS
from smgym.sources import SOURCES
from smgym.wrappers import SafetyFilter

OUT = Path(__file__).parent / "results" / "actuation.md"
VARIANTS = {"paper": {"actuation": "ideal"}, "reachable": {"actuation": "limited", "brake_share": None},
            "braking 0.5 (default)": {"actuation": "limited", "brake_share": 0.5},
            "braking 1.0": {"actuation": "limited", "brake_share": 1.0}}
TRACK = ("smgym/Planar6R-Track-v0", "smgym/Puma560-Track-v0", "smgym/Iiwa-Track-v0")


def tracking(env_id: str, **params) -> float:
    """Mean tracking error (mm) over one episode of the pseudo-inverse source, task mode, PyBullet."""
    env = SafetyFilter(gym.make(env_id, backend="pybullet"), "sliding-mode", mode="task", **params)
    source = SOURCES["pseudo-inverse"](env)
    obs, _ = env.reset(seed=1000)
    errors, done = [], False
    while not done:
        obs, _, terminated, truncated, info = env.step(source.predict(obs)[0])
        errors.append(info["tracking_error"])
        done = terminated or truncated
    env.close()
    return 1000 * float(np.mean(errors))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=5000)
    args = ap.parse_args()
    lines = [f"`benchmarks/actuation.py --periods {args.periods}` (PyBullet, actuation limited, seed 0)", "",
             "| variant | worst max σ / bound (push, greedy; joint, task; every env) | worst cell | broken periods | "
             "tracking mm: " + ", ".join(e.split("/")[1][:-3] for e in TRACK) + " |", "|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    for name, params in VARIANTS.items():
        cells = [(stress.measure(e, s, "sliding-mode", mode=m, periods=args.periods, **params), e, s, m)
                 for e in ENV_IDS for s in ("push", "greedy") for m in ("joint", "task")]
        worst = max(cells, key=lambda c: c[0]["max_ratio"])
        track = ", ".join(f"{tracking(e, **params):.2f}" for e in TRACK)
        line = (f"| {name} | {worst[0]['max_ratio']:.2f} | {worst[1].split('/')[1]} {worst[2]} {worst[3]} | "
                f"{sum(c[0]['broken'] for c in cells)} | {track} |")
        lines.append(line)
        print(line, flush=True)
    OUT.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
