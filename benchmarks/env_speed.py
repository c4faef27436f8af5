"""Control steps per second of every environment id, on each backend, with and without the sliding-mode filter.

Two workloads, each acting every frame_skip control steps (the scenario's default); episodes are reset when they
end. ``random``: uniform random actions in [-1, 1] (seeded), which keep pushing the arm into its constraints.
``task``: the resolved-rate controller of eq. (53), q_dot = J^+ (v_ref + Kp_max e) toward the path or goal
(``smgym.sources.PseudoInverse``), computed at the agent's rate, so constraints are active only where the task
drives the arm into them.
A control step is one period of the loop: constraints, filter, backend. Results go to the terminal and to
benchmarks/results/env_speed.md. The machine is shared: figures move by 10-30 % between runs, and the random
workload's figure depends on how often the random sequence drives the arm into its constraints.

    python benchmarks/env_speed.py [--seconds 3] [--ids smgym/Iiwa-Track-v0 ...] [--workloads random task]
    python benchmarks/env_speed.py --before c6c4ec8 --workloads random   # before/after, side by side in one run

With ``--before REV`` every row is measured twice, alternately, each in a fresh process: once with the smgym of git
revision REV (a worktree of it in the system's temp directory) and once with this tree's; the table gets both figures
and their ratio (results in benchmarks/results/env_speed_before_after.md).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from smgym.envs import ENV_IDS
from smgym.sources import PseudoInverse

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "env_speed.md"
OUT_BEFORE_AFTER = ROOT / "benchmarks" / "results" / "env_speed_before_after.md"
TARGETS = {("smgym/Iiwa-Track-v0", "pybullet", "sliding-mode"): 8000,
           ("smgym/Iiwa-Track-v0", "kinematic", "sliding-mode"): 20000}


def measure(env_id: str, backend: str, filt: str, seconds: float, workload: str = "random") -> dict:
    """Control steps per second of one row (see the module docstring)."""
    env = gym.make(env_id, backend=backend, filter=filt, report_timing=True).unwrapped
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    source = PseudoInverse(env)
    act = (lambda: rng.uniform(-1, 1, env.n)) if workload == "random" else (lambda: source.predict(obs)[0])
    obs, *_ = env.step(act())  # warm-up
    steps = agent_steps = 0
    filter_us = []
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        before = env.elapsed_steps
        obs, _, terminated, truncated, info = env.step(act())
        steps += env.elapsed_steps - before
        agent_steps += 1
        filter_us.append(info["filter"]["us_per_step"])
        if terminated or truncated:
            obs, _ = env.reset()
    wall = time.perf_counter() - start
    env.close()
    return {"steps_per_s": steps / wall, "us_per_step": 1e6 * wall / steps, "agent_steps": agent_steps,
            "filter_us": float(np.median(filter_us))}


def worktree(rev: str) -> Path:
    """A git worktree of ``rev`` (made once, in the temp directory)."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev], check=True, capture_output=True,
                         text=True).stdout.strip()
    path = Path(tempfile.gettempdir()) / f"smgym-{sha}"
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), sha], check=True,
                       capture_output=True)
    return path


def measure_in(tree: Path, *row) -> dict:
    """``measure(*row)`` in a fresh process importing the smgym of ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, __file__, "--one", json.dumps(row)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def before_after(args) -> None:
    old = worktree(args.before)
    header = (f"| id | workload | backend | filter | before ({args.before}) steps/s | after steps/s | after / before |")
    print(header)
    print("|---|---|---|---|---|---|---|")
    rows = []
    for env_id, workload, backend, filt in itertools.product(args.ids, args.workloads, ("pybullet", "kinematic"),
                                                              ("none", "sliding-mode")):
        row = (env_id, backend, filt, args.seconds, workload)
        a = measure_in(old, *row)
        b = measure_in(ROOT, *row)
        line = (f"| {env_id} | {workload} | {backend} | {filt} | {a['steps_per_s']:,.0f} | {b['steps_per_s']:,.0f} | "
                f"{b['steps_per_s'] / a['steps_per_s']:.2f} |")
        print(line, flush=True)
        rows.append(line)
    if not args.no_write:
        OUT_BEFORE_AFTER.write_text(
            f"# The scalar environment before and after (`python benchmarks/env_speed.py --before {args.before}`)\n\n"
            f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
            f"{args.seconds:.0f} s per row, each in a fresh process, the two versions alternating.\n\n"
            + header + "\n|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
        print(f"wrote {OUT_BEFORE_AFTER}")


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--one":  # a row for before_after, in this process's smgym
        print(json.dumps(measure(*json.loads(sys.argv[2]))))
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=3.0, help="wall time per configuration")
    ap.add_argument("--ids", nargs="*", default=list(ENV_IDS))
    ap.add_argument("--workloads", nargs="*", default=["random", "task"], choices=["random", "task"])
    ap.add_argument("--no-write", action="store_true", help="do not rewrite the results file")
    ap.add_argument("--before", metavar="REV", help="measure git revision REV too, side by side")
    args = ap.parse_args()
    if args.before:
        return before_after(args)
    rows = []
    header = "| id | workload | backend | filter | control steps/s | µs/step | filter µs/step (median) | target |"
    print(header)
    print("|---|---|---|---|---|---|---|---|")
    for env_id, workload, backend, filt in itertools.product(args.ids, args.workloads, ("pybullet", "kinematic"),
                                                              ("none", "sliding-mode")):
        r = measure(env_id, backend, filt, args.seconds, workload)
        target = TARGETS.get((env_id, backend, filt))
        met = target is not None and r["steps_per_s"] >= target
        verdict = "" if target is None else f"≥ {target:,}: {'met' if met else 'NOT met'}"
        row = (f"| {env_id} | {workload} | {backend} | {filt} | {r['steps_per_s']:,.0f} | {r['us_per_step']:.1f} | "
               f"{r['filter_us']:.1f} | {verdict} |")
        print(row, flush=True)
        rows.append(row)
    if not args.no_write:
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(
            "# Environment speed (`python benchmarks/env_speed.py`)\n\n"
            f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
            f"{args.seconds:.0f} s per row, the scenario's frame_skip; workloads as in the script's docstring.\n\n"
            + header + "\n|---|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n")
        print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
