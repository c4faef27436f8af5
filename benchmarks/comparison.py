"""Every environment x action source x filter: violations, cost, task quality and filter time in one table.

Sources: the classical ones (``pseudo-inverse``, ``gradient-projection``, ``potential-field``; filters in task
mode) on every environment, and on the reach environments every trained policy in ``baselines/runs`` whose config
names that environment (filters in joint mode). Filters: none, sliding-mode, cbf-qp. The rows come from
``baselines/evaluate.py``'s ``evaluate`` (same seeds, 1000 on): mean return, success rate (reach) or mean tracking
error (track), mean episode cost, max violation over the episodes, share of control periods with the command
stopped, and the filter's median µs per control period.

    .venv/bin/python benchmarks/comparison.py [--episodes 10] [--track-episodes 1] [--only smgym/Iiwa-Track-v0]

Writes benchmarks/results/comparison.md.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "comparison.md"
#: env id -> backend (the reach policies are evaluated on the backend they were trained on)
ENVS = {"smgym/Planar6R-Track-v0": "pybullet", "smgym/Puma560-Track-v0": "pybullet",
        "smgym/Iiwa-Track-v0": "pybullet", "smgym/Planar6R-Reach-v0": "kinematic",
        "smgym/Panda-Reach-v0": "pybullet"}
SOURCES = ("source:pseudo-inverse", "source:gradient-projection", "source:potential-field")
FILTERS = ("none", "sliding-mode", "cbf-qp")


def _evaluate_module():
    spec = importlib.util.spec_from_file_location("smgym_baselines_evaluate", ROOT / "baselines" / "evaluate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def trained_runs(env_id: str) -> list[str]:
    """The run folders in baselines/runs trained on ``env_id``, relative to the repository."""
    runs = []
    for cfg in sorted((ROOT / "baselines" / "runs").glob("*/config.json")):
        if json.loads(cfg.read_text())["config"]["env"] == env_id and (cfg.parent / "policy.pt").is_file():
            runs.append(str(cfg.parent.relative_to(ROOT)))
    return runs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10, help="episodes per row on the reach environments")
    ap.add_argument("--track-episodes", type=int, default=1, help="episodes per row on the track environments")
    ap.add_argument("--only", choices=list(ENVS))
    args = ap.parse_args()
    ev = _evaluate_module()
    lines = [f"`benchmarks/comparison.py --episodes {args.episodes} --track-episodes {args.track_episodes}`: "
             "classical sources with the filters in task mode, trained policies with the filters in joint mode; "
             "tracking error is the mean over the episode's agent steps; stopped is the share of control periods "
             "in which the filter dropped the command.", "",
             ev.TABLE_HEAD.format(quality="success / tracking error")]
    print("\n".join(lines), flush=True)
    for env_id, backend in ENVS.items():
        if args.only and env_id != args.only:
            continue
        reach = "Reach" in env_id
        episodes = args.episodes if reach else args.track_episodes
        specs = list(SOURCES) + (trained_runs(env_id) if reach else [])
        for spec in specs:
            for filt in FILTERS:
                r = ev.evaluate(env_id, spec, filt, episodes, 1000, {"backend": backend})
                line = ev.row(f"{env_id} ({backend})", spec, filt, r)
                lines.append(line)
                print(line, flush=True)
    if not args.only:
        OUT.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
