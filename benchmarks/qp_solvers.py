"""daqp against quadprog inside the CBF-QP filter, on the iiwa scenario (7 joints, 27 rows, J 3x7).

States come from a short run of random actions (kinematic backend, frame_skip=1, a new action every 20 periods)
with the filter installed; then each recorded (state, command) is replayed through a fresh filter per solver and
task form and every call is timed. Reported: the median us per filter call over every call, and over the calls
that reached the solver (the rest take the exact shortcut: the command already satisfies every row).

    .venv/bin/python benchmarks/qp_solvers.py [--periods 3000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import smgym  # noqa: F401
from smgym.filters import ArmState, Filter
from smgym.filters.cbf_qp import SOLVERS, TASKS, CBFQPFilter


class _Recorder(Filter):
    """Wraps a filter and keeps a copy of every state and command it sees."""

    def __init__(self, inner):
        super().__init__(inner.n, inner.N)
        self.inner, self.seen = inner, []

    def __call__(self, st, cmd):
        self.seen.append(ArmState(st.q.copy(), st.qdot.copy(), st.t, None, st.J.copy(), st.sigma.copy(),
                                  st.grad.copy(), st.dsdt.copy()))
        self.seen[-1].kin = cmd.copy()  # the command rides along in the unused kin slot
        return self.inner(st, cmd)


def record(task: str, periods: int, seed: int = 0) -> list[ArmState]:
    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", frame_skip=1).unwrapped
    rec = _Recorder(CBFQPFilter(env.scenario, task=task))
    env.set_filter(rec)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for k in range(periods):
        if k % 20 == 0:
            action = rng.uniform(-1, 1, env.n)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    env.close()
    return rec.seen


def time_calls(filt: CBFQPFilter, states: list[ArmState], repeat: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-state median ns over ``repeat`` passes, and whether the call reached the solver."""
    perf = time.perf_counter_ns
    out = np.empty((repeat, len(states)))
    solved = np.zeros(len(states), dtype=bool)
    for r in range(repeat):
        filt.reset()
        for k, st in enumerate(states):
            cmd = st.kin
            t0 = perf()
            filt(st, cmd)
            out[r, k] = perf() - t0
            solved[k] = filt.status != "unconstrained"
    return np.median(out, axis=0), solved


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
        states = record(task, args.periods)
        for solver in available:
            f = CBFQPFilter(sc, task=task, solver=solver)
            time_calls(f, states[:200], 1)  # warm up
            ns, solved = time_calls(f, states, args.repeat)
            qp = np.median(ns[solved]) / 1e3 if solved.any() else float("nan")
            print(f"{task:>9} {solver:>9} {np.median(ns) / 1e3:8.2f} {qp:8.2f} {int(solved.sum()):9d} "
                  f"{f.infeasible:10d}")


if __name__ == "__main__":
    main()
