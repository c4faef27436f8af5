"""Per-step cost of the supervisor (Sec. 5.2) and of a whole control step, for both case studies.

Prints, per case study: the median wall time of one supervisor step for each law (measured inside the run,
so on the states the case study actually visits), with and without the per-step lower-bound estimate; the
median of one whole simulation step (kinematics, constraints, resolution, controller, supervisor, Euler)
and of each stage; and the wall time of the whole case study. Writes the table to
benchmarks/results/supervisor_speed.md.

    .venv/bin/python benchmarks/supervisor_speed.py [--repeat 3]

The machine is shared and noisy: compare figures from one run; the best of ``--repeat`` runs is reported.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from smgym import casestudy, scenario

CASES = ("paper-6r", "paper-puma560")
LAWS = ("transpose", "pinv", "qp")


def supervisor_us(name: str, law: str, report_bound: bool) -> float:
    sc = scenario.load(name, [f"law='{law}'"])
    if not report_bound:
        sc.supervisor = type(sc.supervisor)(**{**sc.supervisor.__dict__, "report_bound": False})
    tr = casestudy.run(sc)
    return float(np.median(tr.sup_ns)) / 1000.0


def whole_step_us(name: str) -> tuple[float, dict[str, float], float]:
    """Mean us of one whole control step of the case study (the environment's loop: kinematics, constraints,
    resolution, controller, supervisor, Euler, recording), the median us of each stage on the first 2000 states the
    run visits, and the simulated steps per wall second."""
    sc = scenario.load(name)
    tr = casestudy.run(sc)
    clock = time.perf_counter_ns
    stage: dict[str, list[int]] = {k: [] for k in ("kinematics", "constraints", "resolution", "controller")}
    for q, t, lam in zip(tr.q[:2000], tr.t, tr.lam):
        t0 = clock()
        kin = sc.robot.forward(q)
        t1 = clock()
        sc.constraints.evaluate(kin, t)
        t2 = clock()
        res = sc.resolver(sc.task.jacobian(kin))
        t3 = clock()
        p_ref, dp = sc.reference(lam)
        res.pinv @ sc.controller.command(sc.task.position(kin), p_ref, dp)
        t4 = clock()
        for key, dt in zip(stage, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            stage[key].append(dt)
    whole = 1e6 * tr.wall_s / tr.steps
    return whole, {k: float(np.median(v)) / 1000.0 for k, v in stage.items()}, 1e6 / whole


def case_wall_s(name: str) -> tuple[float, int]:
    tr = casestudy.run(scenario.load(name))
    return tr.wall_s, tr.steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure; the best is reported")
    args = ap.parse_args()
    rep = args.repeat
    lines = [
        f"# supervisor_speed ({platform.processor() or platform.machine()}, numpy {np.__version__}, "
        f"best of {rep})",
        "",
        "| case study | transpose (36) | transpose, no bound | pinv (35) | qp (25) | whole step | "
        "kinematics | constraints | resolution | controller | steps | case wall s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name in CASES:
        sup = {law: min(supervisor_us(name, law, True) for _ in range(rep)) for law in LAWS}
        nob = min(supervisor_us(name, "transpose", False) for _ in range(rep))
        whole, stages, _ = min((whole_step_us(name) for _ in range(rep)), key=lambda r: r[0])
        walls = [case_wall_s(name) for _ in range(rep)]
        wall, steps = min(walls)
        row = (f"| {name} | {sup['transpose']:.1f} | {nob:.1f} | {sup['pinv']:.1f} | {sup['qp']:.1f} | {whole:.1f} | "
               + " | ".join(f"{stages[k]:.1f}" for k in stages) + f" | {steps} | {wall:.2f} |")
        lines.append(row)
        print(row, flush=True)
    lines += ["", "All times are medians in microseconds per step except the whole step (the mean over the case study,",
              "recording included) and the last column (seconds per case study, recording included). Targets:",
              "transpose supervisor step <= 20 us, whole 6R step <= 60 us."]
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(__file__).resolve().parent / "results" / "supervisor_speed.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text(text)


if __name__ == "__main__":
    main()
