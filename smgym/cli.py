"""The ``smgym`` command: run a scenario's case study, print its figures, write JSON and plots."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from . import casestudy, metrics, scenario
from .supervisor import LAWS, VARIANTS


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="smgym", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a scenario in the kinematic framework (Sec. 6)")
    run.add_argument("scenario", help="a scenario name (see `smgym list`) or a path to a .toml file")
    run.add_argument("--filter", choices=("sliding-mode", "none"), default="sliding-mode",
                     help="the sliding-mode supervisor, or none (the unsupervised arm)")
    run.add_argument("--law", choices=LAWS, default=None, help="switching law: eq. (36), (35) or (25)")
    run.add_argument("--variant", choices=list(VARIANTS), default=None,
                     help="a supervisor variant beyond the paper (default: the paper's supervisor): "
                          + "; ".join(f"{v.name}: {v.summary}" for v in VARIANTS.values()))
    run.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                     help="override a scenario value, e.g. --set supervisor.u_plus=2 or --set u_plus=2")
    run.add_argument("--json", metavar="FILE", type=Path,
                     help="write the summary as JSON (the same on every machine; --timing adds wall-clock figures)")
    run.add_argument("--timing", action="store_true",
                     help="add the machine-dependent timings (supervisor us per step, wall time) to the JSON")
    run.add_argument("--plot", metavar="FILE.png", type=Path, help="draw the paper's figures for this run")
    run.add_argument("--gif", metavar="FILE.gif", type=Path,
                     help="write an animation of the run (PyBullet TinyRenderer, real time)")
    run.add_argument("--fps", type=float, default=20.0, help="frames per simulated second of the --gif (20)")
    bench = sub.add_parser("bench", help="run a benchmark spec: a grid of env x source x filter x seed, in parallel",
                           description="Run the episodes of a spec (a TOML grid, see smgym.bench.spec) in parallel, "
                                       "append them to OUT/results.jsonl, write OUT/summary.md, OUT/summary.csv and "
                                       "OUT/plots/*.png.")
    bench.add_argument("spec", type=Path, help="the spec file, e.g. benchmarks/specs/quick.toml")
    bench.add_argument("--out", type=Path, default=None, help="output folder (default: bench/<spec name>)")
    bench.add_argument("--workers", type=int, default=None, help="parallel workers (default: the CPU count)")
    bench.add_argument("--executor", choices=("process", "ray", "serial"), default="process",
                       help="a local process pool (default), Ray tasks (pip install 'smgym[cluster]'), or serial")
    bench.add_argument("--address", default=None,
                       help="the Ray cluster to run on, e.g. auto (ray executor; default: a local Ray with --workers "
                            "CPUs; on a cluster every CPU takes episodes)")
    bench.add_argument("--resume", action="store_true", help="skip the episodes already in OUT/results.jsonl")
    bench.add_argument("--overwrite", action="store_true", help="start OUT/results.jsonl afresh")
    bench.add_argument("--readme", type=Path, default=None, metavar="FILE",
                       help="replace the spec's comparison table in FILE (between <!-- smgym bench: NAME --> markers)")
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    sub.add_parser("list", help="list the scenarios (and which `smgym run` accepts) and the Gymnasium ids")
    urdf = sub.add_parser("urdf", help="write the URDF of a scenario's robot (generated for planar / puma560)")
    urdf.add_argument("scenario", help="a scenario name or path")
    urdf.add_argument("output", type=Path, help="the .urdf file to write")
    return ap


def _print_summary(s: dict, timing: dict) -> None:
    variant = f" variant={s['variant']}" if "variant" in s else ""
    print(f"{s['scenario']}: filter={s['filter']} law={s['law']}{variant}")
    for note in s["notes"]:
        print(f"  note: {note}")
    done = "finished" if s["completed"] else f"NOT finished (lambda = {s['lambda_final']:.3f})"
    print(f"  path {done} in {s['duration_s']:.3f} s simulated, {s['steps']} steps, {timing['wall_s']:.2f} s wall")
    print(f"  tracking error after 0.5 s: rms {s['tracking_rms']:.2e} m, max {s['tracking_max']:.2e} m, "
          f"final {s['tracking_final']:.2e} m")
    print(f"  min f_AR {s['min_f_ar']:.3f}, active {100 * s['active_fraction']:.1f}% of steps, "
          f"blocked {s['blocked']} ({s['blocked_steps']} steps), unsupervised {s['unsupervised'] or 'none'}")
    print(f"  max violation (supervised) {s['max_violation']:.2e}; "
          f"supervisor {timing['supervisor_us_per_step']:.1f} us/step")
    if s["law"] == "qp":
        print(f"  qp law (eq. 25) infeasible, fell back to eq. (35): {s['law_fallbacks']} steps")
    bound = s["chattering_bound"]
    rows = [n for n, v in s["max_sigma"].items() if v > -0.05 or n in s["ever_active"]]
    if rows:
        print(f"  {'constraint':<12} {'max sigma':>11} {'bound (51)':>11}")
        for n in rows:
            flag = "  > bound" if n in s["exceeds_bound"] else ("  unsupervised" if n in s["unsupervised"] else "")
            print(f"  {n:<12} {s['max_sigma'][n]:>11.2e} {bound[n]:>11.2e}{flag}")


def _runnable() -> dict[str, bool]:
    """Every scenario name -> whether `smgym run` simulates it (a tracking scenario, with a [reference] path)."""
    return {name: scenario.load(name).reference is not None for name in scenario.available()}


def _list() -> None:
    from .envs import ENV_IDS

    ids = {name: env_id for env_id, name in ENV_IDS.items()}
    runnable = _runnable()
    width = max(map(len, runnable), default=0)
    print("scenarios (run: `smgym run NAME` simulates its case study; env: a reach task, an environment only):")
    for name, run in runnable.items():
        print(f"  {name:<{width}}  {'run' if run else 'env'}  {ids.get(name, '')}".rstrip())
    print("Gymnasium ids (gym.make):")
    for env_id, name in ENV_IDS.items():
        print(f"  {env_id}  (scenario {name})")


def _reach_error(sc) -> str:
    from .envs import ENV_IDS

    runnable = [name for name, run in _runnable().items() if run]
    env = next((f"; run it as the environment {i} (gym.make)" for i, n in ENV_IDS.items() if n == sc.name), "")
    return (f"{sc.name} is a reach task (goals drawn at reset, no [reference] path to track): `smgym run` simulates "
            f"tracking scenarios, {runnable}{env}")


def main(argv: Sequence[str] | None = None) -> int:
    """The ``smgym`` command; returns the exit code. A closed standard output (``smgym run ... | head``) ends it
    quietly."""
    try:
        code = _main(argv)
        sys.stdout.flush()  # inside the try: a pipe closed early fails here, not at the interpreter's exit
        return code
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)  # Python's own recipe: no second error when it flushes at exit
        os.dup2(devnull, sys.stdout.fileno())
        return 1


def _bench(args, argv: Sequence[str] | None) -> int:
    from . import bench

    try:
        spec = bench.load(args.spec)
        out = args.out or Path("bench") / spec.name
        command = "smgym " + " ".join(sys.argv[1:] if argv is None else argv)
        report = bench.run(spec, out, executor=args.executor, workers=args.workers, address=args.address,
                           resume=args.resume, overwrite=args.overwrite, progress=not args.quiet, command=command)
    except ValueError as e:  # SpecError and bad options
        print(f"smgym bench: error: {e}", file=sys.stderr)
        return 2
    print(f"{spec.name}: {report.total} episodes in {len(spec.cells)} cells; {report.skipped} already in "
          f"{out / 'results.jsonl'}, {report.ran} run now ({report.failed} failed) in {report.wall_s:.1f} s")
    for f in report.files:
        print(f"  wrote {f}")
    if args.readme:
        bench.update_readme(args.readme, bench.readme_block(spec, report.cells, command), spec.name)
        print(f"  updated the table in {args.readme}")
    return 1 if report.failed else 0


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "bench":
        return _bench(args, argv)
    if args.command == "list":
        _list()
        return 0
    if args.command == "urdf":
        try:
            sc = scenario.load(args.scenario)
        except ValueError as e:
            print(f"smgym: error: {e}", file=sys.stderr)
            return 2
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(sc.urdf_path().read_text())
        print(f"wrote {args.output}")
        return 0
    try:
        sets = {**scenario.parse_overrides(args.set), "variant": args.variant} if args.variant else args.set
        sc = scenario.load(args.scenario, sets)
        if sc.reference is None:
            raise ValueError(_reach_error(sc))
        trace = casestudy.run(sc, args.filter, args.law)
    except ValueError as e:  # ScenarioError, InitialStateError and bad parameters
        print(f"smgym: error: {e}", file=sys.stderr)
        return 2
    summary, timing = metrics.summary(trace), metrics.timing(trace)
    _print_summary(summary, timing)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        data = {**summary, "timing": timing} if args.timing else summary
        args.json.write_text(json.dumps(data, indent=2) + "\n")
        print(f"  wrote {args.json}")
    if args.plot:
        from .plotting import plot_trace

        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_trace(trace, args.plot)
        print(f"  wrote {args.plot}")
    if args.gif:
        from .envs.animation import write_gif

        write_gif(trace, args.gif, fps=args.fps)
        print(f"  wrote {args.gif}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
