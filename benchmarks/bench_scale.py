"""How `smgym bench` scales on this machine: the same grid with 1 and 2 process workers and through a local Ray.

    .venv/bin/python benchmarks/bench_scale.py [--spec benchmarks/specs/quick.toml] [--repeats 2] [--seeds N]

``--seeds N`` runs the spec's grid with seeds 0 .. N-1 instead of its own (a longer run: the fixed costs, the
workers' start-up, the spec's check in this process and the summaries and plots, weigh less).

Each run starts from an empty output folder and is timed from the call to the written summary (worker start-up,
spec check, episodes, summaries and plots), repeated alternately. It also checks that every run gives the same
episode figures (timing apart). Writes benchmarks/results/bench_scale.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

from smgym import bench
from smgym.bench import results

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "bench_scale.md"
SETUPS = (("process", 1), ("process", 2), ("ray", 2))


def timed(spec, executor: str, workers: int, folder: Path) -> tuple[float, dict]:
    start = time.perf_counter()
    bench.run(spec, folder, executor=executor, workers=workers, progress=False)
    wall = time.perf_counter() - start
    return wall, {k: v["metrics"] for k, v in results.read(folder / results.FILE).items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=ROOT / "benchmarks" / "specs" / "quick.toml")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=None, help="run seeds 0 .. N-1 instead of the spec's")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    spec = bench.load(args.spec)
    if args.seeds:
        entries: dict[int, object] = {}
        spec.cells = [dataclasses.replace(c, env=entries.setdefault(
            id(c.env), dataclasses.replace(c.env, seeds=tuple(range(args.seeds))))) for c in spec.cells]
    walls: dict[tuple[str, int], list[float]] = {s: [] for s in SETUPS}
    figures = None
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for executor, workers in SETUPS:
                wall, got = timed(spec, executor, workers, Path(tmp) / f"{executor}-{workers}-{r}")
                walls[(executor, workers)].append(wall)
                same = figures is None or got == figures
                figures = figures or got
                print(f"{executor} x {workers}: {wall:.1f} s, {len(got)} episodes, same figures: {same}", flush=True)
                if not same:
                    sys.exit(f"{executor} x {workers} gave other episode figures")
    one = statistics.median(walls[("process", 1)])
    seeds = f" --seeds {args.seeds}" if args.seeds else ""
    lines = [f"`.venv/bin/python benchmarks/bench_scale.py --spec {args.spec.relative_to(ROOT)} --repeats "
             f"{args.repeats}{seeds}`: {len(spec.episodes())} episodes in {len(spec.cells)} cells, wall time from the "
             "call to the written summary (median of the repeats; every run gave the same episode figures).", "",
             "| executor | workers | wall s (each run) | median | speed-up over 1 worker |", "|---|---|---|---|---|"]
    for (executor, workers), w in walls.items():
        med = statistics.median(w)
        lines.append(f"| {executor} | {workers} | {', '.join(f'{x:.1f}' for x in w)} | {med:.1f} | "
                     f"{one / med:.2f}x |")
    print("\n".join(lines))
    if not args.no_write:
        with open(OUT, "a") as fh:  # one table per command
            fh.write("\n".join(lines) + "\n\n")


if __name__ == "__main__":
    main()
