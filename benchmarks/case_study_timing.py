"""``smgym run paper-6r`` against an earlier revision, alternated in one run: the supervisor's µs per step (what the
command prints) and the whole command's wall time, process start and imports included.

    python benchmarks/case_study_timing.py [--revision 4355c89] [--rounds 5] [--scenario paper-6r] [--no-write]

The earlier revision is checked out into a temporary git worktree and run with the same interpreter and packages
(``PYTHONPATH`` pointing at it), the current tree as it is; the two alternate round by round, so both see the same
machine. Results: the terminal and ``benchmarks/results/case_study_timing.md``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "case_study_timing.md"


def run(scenario: str, pythonpath: str | None) -> tuple[float, float]:
    """One ``smgym run``: (the supervisor's µs per step it prints, the command's wall time s)."""
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "smgym.cli", "run", scenario], capture_output=True, text=True,
                         env=env, cwd=tempfile.gettempdir(), check=True).stdout
    wall = time.perf_counter() - start
    us = float(re.search(r"supervisor ([0-9.]+) us/step", out).group(1))
    return us, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--revision", default="4355c89")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--scenario", default="paper-6r")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old), args.revision],
                       check=True, capture_output=True)
        try:
            run(args.scenario, str(old))  # warm-up: both sides' caches (numba's, the generated URDFs)
            run(args.scenario, None)
            rows = []
            for k in range(args.rounds):
                before, now = run(args.scenario, str(old)), run(args.scenario, None)
                rows.append((before, now))
                print(f"round {k + 1}: {args.revision} {before[0]:.1f} us/step {before[1]:.2f} s; "
                      f"this tree {now[0]:.1f} us/step {now[1]:.2f} s", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], capture_output=True)
    b, n = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True).stdout.strip()
    lines = [f"# `smgym run {args.scenario}` against {args.revision}", "",
             f"`python benchmarks/case_study_timing.py {' '.join(sys.argv[1:])}` at revision {rev} "
             f"(working tree as committed), {datetime.date.today().isoformat()}, {os.cpu_count()} cores: the two "
             f"alternated, {args.rounds} rounds (after one warm-up run each).", "",
             "| | supervisor µs/step (min-max) | whole command s (min-max) |", "|---|---|---|",
             f"| {args.revision} | {b[:, 0].min():.1f}-{b[:, 0].max():.1f} | {b[:, 1].min():.2f}-{b[:, 1].max():.2f} |",
             f"| this tree | {n[:, 0].min():.1f}-{n[:, 0].max():.1f} | {n[:, 1].min():.2f}-{n[:, 1].max():.2f} |",
             f"| ratio of medians | {np.median(n[:, 0]) / np.median(b[:, 0]):.2f} | "
             f"{np.median(n[:, 1]) / np.median(b[:, 1]):.2f} |"]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        OUT.write_text(text)
        print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
