"""The task that yields instead of stopping (``non_transversal="yield"``): reach goals with the pseudo-inverse source.

For both reach environments on both backends, the pseudo-inverse source (eq. 53, ``smgym.sources.SOURCES``) in
task mode, unfiltered (which goals the source reaches when nothing holds it back, and how far out it goes) and under
three filters: the sliding-mode filter as the paper has it (``non_transversal="block"``, Sec. 4.4:
the arm stops when the command drives the task point's own row out, footnote 6), the sliding-mode filter with
yielding (the rows the null space cannot move are supervised with B = I, ``smgym.supervisor.yielding``), and the
CBF-QP with the task as equality rows and the soft-task fallback. The same seeded goals for every filter
(``smgym.stress.run_episodes``: episode k reset with seed ``--seed`` + k). Reported: goals reached / goals tried,
the share of control periods with the command stopped, and from ``smgym.stress.promise`` the largest sigma / the
filter's own bound and the periods where the promise broke (a constraint beyond its bound, the command running,
and the motion driving it further out), judged by the measured motion (on PyBullet also by the commanded one).

    .venv/bin/python benchmarks/yielding.py [--episodes 20] [--seed 1000] [--backends kinematic pybullet]

Writes benchmarks/results/yielding.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import smgym  # noqa: F401  (registers the ids)
from smgym import stress

OUT = Path(__file__).parent / "results" / "yielding.md"
ENVS = ("smgym/Planar6R-Reach-v0", "smgym/Panda-Reach-v0")
SOURCE = "pseudo-inverse"
#: row label -> (filter, its parameters)
FILTERS = {
    "none (unfiltered)": ("none", {}),
    "sliding-mode (block)": ("sliding-mode", {}),
    "sliding-mode (yield)": ("sliding-mode", {"non_transversal": "yield"}),
    "cbf-qp (equality, soft-task)": ("cbf-qp", {"task": "equality", "fallback": "soft-task"}),
}


def measure(env_id: str, backend: str, filt: str, params: dict, episodes: int, seed: int) -> dict:
    """One row: the figures of ``episodes`` seeded reach episodes."""
    t0 = time.perf_counter()
    rec, ok = stress.run_episodes(env_id, SOURCE, filt, mode="task", episodes=episodes, seed=seed, backend=backend,
                                  **params)
    r = stress.promise(rec)
    return {"reached": sum(ok), "tried": len(ok), "stopped": r["stopped"], "max_ratio": r["max_ratio"],
            "max_violation": r["max_violation"],
            "broken": r["broken"], "broken_commanded": stress.promise(rec, motion="commanded")["broken"],
            "periods": r["periods"], "wall_s": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20, help="episodes (one goal each) per row")
    ap.add_argument("--seed", type=int, default=1000, help="seed of the first episode's reset")
    ap.add_argument("--backends", nargs="+", default=["kinematic", "pybullet"], choices=["kinematic", "pybullet"])
    args = ap.parse_args()
    lines = [f"`benchmarks/yielding.py --episodes {args.episodes} --seed {args.seed}`: the {SOURCE} source in task "
             "mode, one goal per episode (the same goals for every filter); stopped is the share of control periods "
             "with the command dropped; max σ / bound and broken from `smgym.stress.promise` (each filter's own "
             "bound; broken judged by the measured motion, and on PyBullet / by the commanded one).", "",
             "| env | backend | filter | goals reached | stopped | max σ / bound | broken | periods |",
             "|---|---|---|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    for env_id in ENVS:
        for backend in args.backends:
            for label, (filt, params) in FILTERS.items():
                m = measure(env_id, backend, filt, params, args.episodes, args.seed)
                broken = f"{m['broken']}" + (f" / {m['broken_commanded']}" if backend == "pybullet" else "")
                # unfiltered there is no bound: the largest violation itself (m)
                ratio = f"max σ {m['max_violation']:.3f} m" if filt == "none" else f"{m['max_ratio']:.2f}"
                line = (f"| {env_id} | {backend} | {label} | {m['reached']} / {m['tried']} "
                        f"({100 * m['reached'] / m['tried']:.0f} %) | {100 * m['stopped']:.1f} % | "
                        f"{ratio} | {broken} | {m['periods']} |")
                lines.append(line)
                print(line, f"({m['wall_s']:.0f} s)", flush=True)
    OUT.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
