"""daqp against quadprog inside the CBF-QP filter, on the iiwa scenario (7 joints, 27 rows, J 3x7).

States come from a short run of random actions (``smgym.sources.UniformRandom``, kinematic backend, a new action
every agent step of 20 periods) with the filter installed (``_replay.py``); then each recorded (state, command) is
replayed through a fresh filter per solver and task form and every call is timed. Reported: the median us per filter
call over every call, and over the calls that reached the solver (the rest take the exact shortcut: the command
already satisfies every row).

    .venv/bin/python benchmarks/qp_solvers.py [--periods 3000] [--repeat 5]
"""

from __future__ import annotations

import argparse

import numpy as np
from _replay import record, time_calls

from smgym.filters.cbf_qp import SOLVERS, TASKS, CBFQPFilter


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    from smgym.scenario import load

    sc = load("iiwa-track")
    available = []
    for solver in SOLVERS:
        try:
            CBFQPFilter(sc, solver=solver)
            available.append(solver)
        except ImportError as e:
            print(f"{solver}: unavailable ({e})")
    print(f"iiwa-track: n={sc.robot.n}, N={sc.constraints.size}, m={sc.task.m}; {args.periods} periods, "
          f"median of {args.repeat} passes per state")
    print(f"{'task':>9} {'solver':>9} {'all us':>8} {'QP us':>8} {'QP calls':>9} {'infeasible':>10}")
    for task in TASKS:
        states = record("smgym/Iiwa-Track-v0", CBFQPFilter(sc, task=task), "random", args.periods)
        for solver in available:
            f = CBFQPFilter(sc, task=task, solver=solver)
            time_calls(f, states[:200], 1)  # warm up
            ns, solved = time_calls(f, states, args.repeat, lambda f: f.status != "unconstrained")
            qp = np.median(ns[solved]) / 1e3 if solved.any() else float("nan")
            print(f"{task:>9} {solver:>9} {np.median(ns) / 1e3:8.2f} {qp:8.2f} {int(solved.sum()):9d} "
                  f"{f.infeasible:10d}")


if __name__ == "__main__":
    main()
