"""The adversaries of tests/test_adversarial.py as figures: how far each gets, and how often the filter stops it.

For every environment id, adversarial source (``random``, ``push``, ``greedy``) and filter mode, ``--periods``
control periods under the sliding-mode filter (``smgym.stress.run``, kinematic backend), and the same source
unfiltered. Reported (``smgym.stress.promise``): the largest sigma / chattering bound (51) over all constraints,
the largest sigma, the share of periods with the command stopped, the periods beyond the bound while the command
ran (allowed only for rows the filter cannot move and that are not being driven out), the periods where the
promise broke (must be 0), and the unfiltered source's largest sigma / bound. A second table runs ``greedy`` on
PyBullet (joint mode) and counts the broken periods twice: judged by the motion the filter commanded, and by the
motion the torque-limited motors delivered (measured at the next period).

    .venv/bin/python benchmarks/adversarial.py [--periods 10000]

Writes benchmarks/results/adversarial.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import smgym  # noqa: F401
from smgym import stress
from smgym.envs import ENV_IDS

OUT = Path(__file__).parent / "results" / "adversarial.md"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=10_000)
    args = ap.parse_args()
    lines = [f"`benchmarks/adversarial.py --periods {args.periods}` (kinematic backend, seed 0)", "",
             "| env | source | mode | max σ / bound | max σ | stopped | beyond bound, running | broken | "
             "unfiltered max σ / bound |", "|---|---|---|---|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    for env_id in ENV_IDS:
        for source in ("random", "push", "greedy"):
            raw = None
            for mode in ("joint", "task"):
                rec = stress.run(env_id, source, mode=mode, periods=args.periods)
                r = stress.promise(rec)
                if raw is None:
                    raw = stress.promise(stress.run(env_id, source, "none", periods=args.periods),
                                         rec.chattering_bound)
                line = (f"| {env_id} | {source} | {mode} | {r['max_ratio']:.2f} | {r['max_violation']:.3g} | "
                        f"{100 * r['stopped']:.1f} % | {r['over_running']} | {r['broken']} | "
                        f"{raw['max_ratio']:.0f} |")
                lines.append(line)
                print(line, flush=True)
    lines += ["", "greedy on PyBullet, joint mode:", "",
              "| env | max σ / bound | stopped | broken (commanded motion) | broken (measured motion) |",
              "|---|---|---|---|---|"]
    print("\n".join(lines[-5:]), flush=True)
    for env_id in ENV_IDS:
        rec = stress.run(env_id, "greedy", mode="joint", periods=args.periods, backend="pybullet")
        r, c = stress.promise(rec), stress.promise(rec, motion="commanded")
        line = f"| {env_id} | {r['max_ratio']:.2f} | {100 * r['stopped']:.1f} % | {c['broken']} | {r['broken']} |"
        lines.append(line)
        print(line, flush=True)
    OUT.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
