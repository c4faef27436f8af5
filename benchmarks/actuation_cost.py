"""What knowing the acceleration limits costs the sliding-mode filter: µs per control step, ideal against limited.

For every environment id and the two workloads of ``filter_speed.py`` (task: the pseudo-inverse source in task
mode; joint: uniformly random actions in joint mode), one run is recorded on the kinematic backend with
``actuation="limited"`` under the filter that knows the limits. The recording is replayed through two fresh
filters, ``actuation="ideal"`` (the paper's supervisor, Assumption 1) and ``actuation="limited"``, one pass each in
turn, ``--passes`` times: the machine's speed drifts by 20-50 % over seconds, and interleaved passes see the same
drift. Reported: the median over passes of each filter's median µs per call, and the median of the per-pass
ratios limited / ideal (the issue's target: within 1.2).

    .venv/bin/python benchmarks/actuation_cost.py [--periods 4000] [--passes 7] [--only smgym/Iiwa-Track-v0]

Writes benchmarks/results/actuation_cost.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _replay import cells, record, time_calls

from smgym.envs import ENV_IDS
from smgym.filters import SlidingModeFilter

OUT = Path(__file__).parent / "results" / "actuation_cost.md"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=4000)
    ap.add_argument("--passes", type=int, default=7)
    ap.add_argument("--only", choices=ENV_IDS)
    args = ap.parse_args()
    lines = [f"Sliding-mode filter µs per control step, ideal against limited actuation on the same states "
             f"(`benchmarks/actuation_cost.py --periods {args.periods} --passes {args.passes}`, kinematic backend, "
             "states recorded with the limits; medians over interleaved passes)", "",
             "| env | mode | ideal µs | limited µs | limited / ideal |", "|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    for env_id, sc, mode, source in cells(args.only):
        seen = stress_states(env_id, sc, mode, source, args.periods)
        filters = {a: SlidingModeFilter(sc, mode=mode, actuation=a) for a in ("ideal", "limited")}
        for f in filters.values():
            time_calls(f, seen[:200], 1)  # warm up (and load the compiled kernels)
        us = {a: [] for a in filters}
        for _ in range(args.passes):
            for a, f in filters.items():
                us[a].append(float(np.median(time_calls(f, seen, 1)[0])) / 1e3)
        ideal, limited = np.array(us["ideal"]), np.array(us["limited"])
        line = (f"| {env_id} | {mode} | {np.median(ideal):.1f} | {np.median(limited):.1f} | "
                f"{np.median(limited / ideal):.2f} |")
        print(line, flush=True)
        lines.append(line)
    if not args.only:
        OUT.write_text("\n".join(lines) + "\n")


def stress_states(env_id: str, scenario, mode: str, source: str, periods: int) -> list:
    """The (state, command) pairs of ``periods`` control periods under the filter that knows the limits."""
    filt = SlidingModeFilter(scenario, mode=mode, actuation="limited")
    return record(env_id, filt, source, periods, env_kwargs={"actuation": "limited"})


if __name__ == "__main__":
    main()
