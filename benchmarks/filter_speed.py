"""The sliding-mode filter against the CBF-QP filter: µs per control step on the same robot, constraints and states.

For every environment id and two workloads, one recorded run feeds both filters (``_replay.py``):
- task: the pseudo-inverse source (eq. 53) with the filters in task mode (the QP keeps J q_dot = p_dot_d as
  equality rows, the supervisor corrects in the null space);
- joint: uniformly random actions with the filters in joint mode (the QP has no task rows, B = I).
Each workload is recorded twice, once under each filter (the states a filter visits depend on the filter), and
each recording is replayed through fresh copies of both, every call timed (median of ``--repeat`` passes per
call). Reported per filter: the median and 90th percentile µs over all calls, and the median over the calls where
the filter was engaged (sliding mode: some phi_i > 0 or b_SM != 0; QP: the solver ran), with their share.

    .venv/bin/python benchmarks/filter_speed.py [--periods 4000] [--repeat 3] [--only smgym/Iiwa-Track-v0]
        [--actuation ideal|limited]

Writes benchmarks/results/filter_speed.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _replay import cells, record, time_calls

from smgym.envs import ENV_IDS
from smgym.filters import CBFQPFilter, SlidingModeFilter

OUT = Path(__file__).parent / "results" / "filter_speed.md"


ACTUATION = "ideal"  # --actuation: "limited" times the filters that know the acceleration limits


def make(name: str, scenario, mode: str):
    if name == "sliding-mode":
        return SlidingModeFilter(scenario, mode=mode, actuation=ACTUATION)
    return CBFQPFilter(scenario, task="equality" if mode == "task" else "none", actuation=ACTUATION)


def engaged(f) -> bool:
    if isinstance(f, SlidingModeFilter):
        return f.supervisor.info.active.any() or not f.supervisor.idle
    return f.status != "unconstrained"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=4000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", choices=ENV_IDS)
    ap.add_argument("--actuation", choices=("ideal", "limited"), default="ideal",
                    help="the filters' actuation (limited: they know the acceleration limits); writes "
                         "filter_speed-limited.md")
    args = ap.parse_args()
    global ACTUATION
    ACTUATION = args.actuation
    out = OUT if args.actuation == "ideal" else OUT.with_name("filter_speed-limited.md")
    lines = [f"Filter µs per control step (`benchmarks/filter_speed.py --periods {args.periods} --repeat "
             f"{args.repeat} --actuation {args.actuation}`, kinematic backend; median of {args.repeat} passes per "
             "call)", "",
             "| env | mode | states from | filter | median µs | p90 µs | engaged median µs | engaged |",
             "|---|---|---|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    for env_id, sc, mode, source in cells(args.only):
        for origin in ("sliding-mode", "cbf-qp"):
            seen = record(env_id, make(origin, sc, mode), source, args.periods)
            for name in ("sliding-mode", "cbf-qp"):
                f = make(name, sc, mode)
                time_calls(f, seen[:200], 1)  # warm up
                ns, on = time_calls(f, seen, args.repeat, engaged)
                us = ns / 1e3
                busy = f"{np.median(us[on]):.1f}" if on.any() else "—"
                line = (f"| {env_id} | {mode} | {origin} | {name} | {np.median(us):.1f} | "
                        f"{np.percentile(us, 90):.1f} | {busy} | {100 * on.mean():.0f} % |")
                lines.append(line)
                print(line, flush=True)
    if not args.only:
        out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
