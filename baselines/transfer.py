"""Where the baselines deploy: every policy ``best.toml`` names, played in three worlds under each filter.

    python baselines/transfer.py [--best baselines/best.toml] [--seeds 1000-1099] [--jobs 2] [--only NAME ...]
        [--readme baselines/README.md]

The worlds (``WORLDS``): the kinematic backend with ideal joints (Assumption 1), the kinematic backend with the joints'
velocity interface (``actuation="limited"``: each period a joint's velocity moves by at most its acceleration limit
times dt) and PyBullet (velocity motors within the URDF's effort limits, ``actuation="limited"``, its default). Under
each filter (none, sliding-mode, CBF-QP; joint mode, told the world's actuation), each policy acts with its mean action
on the same reset seeds as ``report.py``. ``scores/transfer-<name>.json`` holds every episode, one result per (run,
world, filter) with the weights' fingerprint; a run replays only what the file lacks or holds for other weights. The
table (``transfer.md``, and the block between ``<!-- smgym bench: transfer -->`` markers of each ``--readme``): the
success per entry, training (raw, safe), filter and world, mean ± std over the training seeds, and the targets of the
runs trained with the velocity interface (on PyBullet: raw >= 90 %, safe under the sliding-mode filter within 5
points of raw).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
import evaluate  # noqa: E402  (the sibling scripts)
import report  # noqa: E402

#: label -> gym.make keywords of the world (they override the run's own, e.g. the actuation it trained with)
WORLDS = {
    "kinematic, ideal": {"backend": "kinematic", "actuation": "ideal"},
    "kinematic, limited": {"backend": "kinematic", "actuation": "limited"},
    "PyBullet": {"backend": "pybullet", "actuation": "limited"},
}
BLOCK = "transfer"
RAW_TARGET, GAP_TARGET = 0.90, 0.05  # on PyBullet: raw success, and how far below it safe may be under the filter


def play(env: dict, seeds: range, path: Path, jobs: int) -> dict:
    """Every (run, world, filter) of ``env``: ``evaluate.record`` entries, read from ``path`` where it holds them for
    the run's present weights, the others played (by ``jobs`` processes) and the file written with all of them."""
    from smgym.policies import fingerprint

    runs = env["raw"] + env["safe"]
    tasks = [(run, world, filt) for run in runs for world in WORLDS for filt in report.FILTERS]
    key = {t: (Path(t[0]).name, t[1], t[2]) for t in tasks}
    current = {Path(r).name: fingerprint(Path(r)) for r in runs}
    have = {}
    if path.is_file():
        for e in json.loads(path.read_text())["results"]:
            k = (Path(e["policy"]).name, e["world"], e["filter"])
            if current.get(k[0]) == e.get("fingerprint") and e.get("episodes") == len(seeds):
                have[k] = e
    todo = [t for t in tasks if key[t] not in have]
    if todo:
        args = [(env["id"], run, filt, seeds, WORLDS[world], jobs == 1, True) for run, world, filt in todo]
        if jobs > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
                played = list(pool.map(evaluate.episodes, *zip(*args)))
        else:
            played = [evaluate.episodes(*a) for a in args]
        for t, eps in zip(todo, played):
            have[key[t]] = {**evaluate.record(t[0], t[2], eps), "world": t[1]}
        from smgym.bench.results import provenance

        doc = {"env": env["id"], "worlds": WORLDS, "seeds": [seeds.start, seeds.stop - 1],
               "command": " ".join(["baselines/transfer.py", *sys.argv[1:]]), **provenance(),
               "results": [have[key[t]] for t in tasks]}
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=1) + "\n")
    return {key[t]: have[key[t]] for t in tasks}


def trained_with(env: dict) -> str:
    """The actuation the entry's runs trained with (their config's env_kwargs; "ideal" by default)."""
    cfg = json.loads((Path(env["raw"][0]) / "config.json").read_text())["config"]
    return cfg.get("env_kwargs", {}).get("actuation", "ideal")


def table(envs: list[dict], results: dict) -> list[str]:
    lines = ["| env | trained with | training | filter | " + " | ".join(WORLDS) + " |",
             "|---|---|---|---|" + "---|" * len(WORLDS)]
    for env in envs:
        for t in report.TRAININGS:
            for filt in report.FILTERS:
                cells = [report.pct([results[env["name"]][(Path(r).name, w, filt)]["success"] for r in env[t]])
                         for w in WORLDS]
                lines.append(f"| {env['label']} | {trained_with(env)} | {t} | {filt} | " + " | ".join(cells) + " |")
    return lines


def targets(envs: list[dict], results: dict) -> list[str]:
    """The targets of the entries trained with the velocity interface, on PyBullet, with their figures."""
    lines = []
    for env in envs:
        if trained_with(env) != "limited":
            continue
        res = results[env["name"]]
        raw, safe = (sum(res[(Path(r).name, "PyBullet", filt)]["success"] for r in env[t]) / len(env[t])
                     for t, filt in (("raw", "none"), ("safe", "sliding-mode")))
        lines.append(f"- {env['label']}: on PyBullet raw {100 * raw:.0f} % (target ≥ {100 * RAW_TARGET:.0f} %: "
                     f"{'met' if raw >= RAW_TARGET else 'NOT met'}); safe under the sliding-mode filter "
                     f"{100 * safe:.0f} %, {100 * (raw - safe):+.0f} points from raw (target within "
                     f"{100 * GAP_TARGET:.0f}: {'met' if raw - safe <= GAP_TARGET + 1e-9 else 'NOT met'}).")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--best", type=Path, default=ROOT / "best.toml")
    ap.add_argument("--seeds", default="1000-1099", help="the reset seeds A-B")
    ap.add_argument("--only", action="append", default=None, help="this entry only (its name); repeatable")
    ap.add_argument("--jobs", type=int, default=1, help="processes playing the episodes")
    ap.add_argument("--readme", type=Path, action="append", default=[], help="rewrite this README's transfer block")
    args = ap.parse_args()
    seeds = evaluate.parse_seeds(args.seeds)
    envs = report.load_best(args.best, args.only)
    results = {env["name"]: play(env, seeds, ROOT / "scores" / f"transfer-{env['name']}.json", args.jobs)
               for env in envs}
    command = " ".join(["baselines/transfer.py", *sys.argv[1:]])
    text = "\n".join([
        f"`{command}`: success over {len(seeds)} goals per policy, world and filter (reset seeds {seeds.start}-"
        f"{seeds.stop - 1}), the policy's mean action, filters in joint mode told the world's actuation; mean ± std "
        "over the training seeds. Worlds: " + "; ".join(f"{w}: `{kw}`" for w, kw in WORLDS.items()) + ".", "",
        *table(envs, results), "", *targets(envs, results)]) + "\n"
    (ROOT / "transfer.md").write_text("# Baselines where they deploy\n\n" + text)
    from smgym.bench import README_BEGIN, README_END, update_readme

    for readme in args.readme:
        update_readme(readme, "\n".join([README_BEGIN.format(name=BLOCK), text, README_END.format(name=BLOCK)]), BLOCK)
    print(text)


if __name__ == "__main__":
    main()
