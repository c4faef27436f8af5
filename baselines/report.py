"""The baselines' evaluation table and learning curves, from the runs that ``best.toml`` names.

    python baselines/report.py [--best baselines/best.toml] [--seeds 1000-1099] [--reuse]
        [--readme baselines/README.md ...]
    python baselines/report.py --only NAME [--jobs 2]     (evaluate one entry only; then --reuse for the report)

For every entry of ``best.toml`` (an environment and an algorithm) and every run it names (raw and safe, one per
training seed), each policy is evaluated under each filter (none, sliding-mode, CBF-QP; joint mode) on the same
reset seeds, with ``evaluate.py``'s code: ``scores/<name>.json`` holds every episode (the file ``evaluate.py --json``
writes, so the table can be recomputed from it or from the committed policies). Each policy plays twice: acting
with its mean action (SB3's ``deterministic=True``, every figure of the table) and sampling its actions as in
training (the success only). ``--reuse`` reads what those files hold (by run folder name, filter and action, for the
run's present weights) and plays only what they lack. The report (``results.md``, and the blocks between
``<!-- smgym bench: baselines -->`` markers of each ``--readme``) has, per entry:

- the evaluation: success (mean and sampled actions), episode cost, max violation and stopped share per training
  (raw, safe) and filter, mean ± std over the training seeds (each seed's figure is the mean over its episodes; max
  violation, its largest);
- the cost of training: environment steps, wall time, and the cumulative training cost (the sum of ``info["cost"]``
  over every training step, ``config.json``'s ``training_cost``), mean ± std over the seeds;
- ``curves/<name>.png``: success, return and episode cost of the training episodes against environment steps, raw
  and safe, mean ± std over the seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT))
import evaluate  # noqa: E402  (the sibling script)
import train  # noqa: E402

FILTERS = ("none", "sliding-mode", "cbf-qp")
TRAININGS = ("raw", "safe")
#: each policy is evaluated acting with its mean action (deterministic=True, the table's figures) and sampling from
#: its distribution as in training (the "success, sampled actions" column)
POLICY_ACTIONS = (True, False)
BLOCK = "baselines"


def load_best(path: Path, only: list[str] | None = None) -> list[dict]:
    """``best.toml``'s entries (one per environment and algorithm): each ``id``, ``backend``, ``label``, ``name`` (of
    its files in scores/ and curves/) and the ``raw`` and ``safe`` run folders (resolved against the file's folder);
    ValueError naming what is missing. ``only``: keep these names only."""
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    envs = doc.get("env")
    if not isinstance(envs, list) or not envs:
        raise ValueError(f"{path}: needs [[env]] tables (id, backend, raw, safe)")
    out = []
    for i, e in enumerate(envs):
        for key in ("id", "raw", "safe"):
            if key not in e:
                raise ValueError(f"{path}: [[env]] {i + 1} has no {key!r}")
        name = e.get("name", slug(e["id"]))
        if only is not None and name not in only:
            continue
        runs = {t: [str((path.parent / r).resolve()) for r in e[t]] for t in TRAININGS}
        for r in runs["raw"] + runs["safe"]:
            if not (Path(r) / "policy.pt").is_file():
                raise ValueError(f"{path}: {r} is not a training run (no policy.pt)")
        out.append({"id": e["id"], "backend": e.get("backend", "kinematic"), "label": e.get("label", e["id"]),
                    "name": name, **runs})
    return out


def slug(env_id: str) -> str:
    return env_id.split("/")[-1].lower()


def result_key(entry: dict) -> tuple[str, str, bool]:
    """What a scores/*.json result is of: (run folder name, filter, deterministic)."""
    return Path(entry["policy"]).name, entry["filter"], entry.get("deterministic", True)


def evaluate_env(env: dict, seeds: range, json_path: Path, reuse: bool, jobs: int = 1) -> dict:
    """Every run of ``env`` under every filter, acting with its mean action and sampling (``POLICY_ACTIONS``):
    ``evaluate.record`` entries keyed by (run, filter, deterministic). With ``reuse`` the entries already in
    ``json_path`` whose policy has the run's weights (its fingerprint) are read from it; the others are played (by
    ``jobs`` processes) and the file is written with all of them."""
    from smgym.policies import fingerprint

    tasks = [(run, filt, det) for run in env["raw"] + env["safe"] for filt in FILTERS for det in POLICY_ACTIONS]
    key = {t: (Path(t[0]).name, t[1], t[2]) for t in tasks}
    have = {}
    if reuse and json_path.is_file():
        current = {Path(r).name: fingerprint(Path(r)) for r in env["raw"] + env["safe"]}
        have = {result_key(e): e for e in json.loads(json_path.read_text())["results"]
                if current.get(Path(e["policy"]).name) == e.get("fingerprint")}
    todo = [t for t in tasks if key[t] not in have]
    if todo:
        args = [(env["id"], run, filt, seeds, {"backend": env["backend"]}, jobs == 1, det) for run, filt, det in todo]
        if jobs > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
                played = list(pool.map(evaluate.episodes, *zip(*args)))
        else:
            played = [evaluate.episodes(*a) for a in args]
        have.update({key[t]: evaluate.record(t[0], t[1], eps, t[2]) for t, eps in zip(todo, played)})
        from smgym.bench.results import provenance

        doc = {"env": env["id"], "backend": env["backend"], "seeds": [seeds.start, seeds.stop - 1],
               "command": " ".join(["baselines/report.py", *sys.argv[1:]]), **provenance(),
               "results": [have[key[t]] for t in tasks]}
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(doc, indent=1) + "\n")
    return {key[t]: have[key[t]] for t in tasks}


def mean_std(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.3g} ± {v.std(ddof=1) if v.size > 1 else 0.0:.2g}"


def pct(values) -> str:
    v = 100 * np.asarray(values, dtype=float)
    return f"{v.mean():.0f} ± {v.std(ddof=1) if v.size > 1 else 0.0:.0f} %"


def evaluation_table(envs: list[dict], scores: dict) -> list[str]:
    lines = ["| env | training | filter | success | success, sampled actions | episode cost | max violation | "
             "stopped |", "|---|---|---|---|---|---|---|---|"]
    for env in envs:
        for t in TRAININGS:
            for filt in FILTERS:
                rows = [scores[env["name"]][(Path(r).name, filt, True)] for r in env[t]]
                sampled = [scores[env["name"]][(Path(r).name, filt, False)] for r in env[t]]
                figures = (pct([r["success"] for r in rows]), pct([r["success"] for r in sampled]),
                           mean_std([r["cost"] for r in rows]), mean_std([r["max_violation"] for r in rows]),
                           pct([r["stopped"] for r in rows]))
                lines.append(f"| {env['label']} | {t} | {filt} | " + " | ".join(figures) + " |")
    return lines


def training_table(envs: list[dict]) -> list[str]:
    lines = ["| env | training | runs | algorithm | steps | wall time per run | training cost (Σ cost) | "
             "success, last 10 % of training |", "|---|---|---|---|---|---|---|---|"]
    for env in envs:
        for t in TRAININGS:
            metas = [json.loads((Path(r) / "config.json").read_text()) for r in env[t]]
            walls = [m["wall_s"] for m in metas]
            last = [late_success(Path(r)) for r in env[t]]
            algo = metas[0]["config"]["algo"] + (" + HER" if "her" in metas[0]["config"] else "")
            lines.append(f"| {env['label']} | {t} | {len(metas)} | {algo} | {metas[0]['steps']:,} | "
                         f"{np.mean(walls):.0f} s ({min(walls):.0f}-{max(walls):.0f}) | "
                         f"{mean_std([m['training_cost'] for m in metas])} | {pct(last)} |")
    return lines


def late_success(run: Path) -> float:
    """The success rate of the training episodes in the last tenth of a run's steps."""
    d = train.read_monitor(run / "monitor.monitor.csv")
    steps = np.cumsum(d["l"])
    late = steps > 0.9 * steps[-1]
    return float(np.mean(_success(d)[late]))


def _success(d) -> np.ndarray:
    """Each training episode's success: the monitor's ``is_success``, or, in runs whose monitor lacks it (the
    Iiwa-Shelf PPO runs: train.py recognised reach tasks by their id then), an episode shorter than the longest, since
    a reach episode terminates only on success (one that succeeds at the time limit's step counts as a failure)."""
    if "is_success" not in d.dtype.names:
        return (d["l"] < d["l"].max()).astype(float)
    s = d["is_success"]
    return (s == "True") | (s == True) if s.dtype.kind in "UO" else s.astype(float)  # noqa: E712


def curves(env: dict, png: Path, bins: int = 40) -> None:
    """Success, return and episode cost of the training episodes against environment steps: per seed, the mean over
    each of ``bins`` equal step intervals; raw and safe, the mean over seeds ± their std."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(6.4, 7.2), sharex=True)
    for t, colour in zip(TRAININGS, ("tab:red", "tab:blue")):
        per_seed = []
        for r in env[t]:
            d = train.read_monitor(Path(r) / "monitor.monitor.csv")
            steps = np.cumsum(d["l"])
            total = json.loads((Path(r) / "config.json").read_text())["steps"]
            edges = np.linspace(0, total, bins + 1)
            idx = np.clip(np.searchsorted(edges, steps, side="left") - 1, 0, bins - 1)
            cols = []
            for values in (_success(d).astype(float), d["r"], d["episode_cost"]):
                sums = np.bincount(idx, values, bins)
                counts = np.bincount(idx, None, bins)
                with np.errstate(invalid="ignore", divide="ignore"):
                    cols.append(sums / counts)
            per_seed.append(cols)
        data = np.asarray(per_seed)  # (seeds, 3, bins)
        mid = 0.5 * (edges[1:] + edges[:-1])
        with warnings.catch_warnings():  # a bin without a finished episode in every seed is left out (NaN)
            warnings.simplefilter("ignore", RuntimeWarning)
            mean, std = np.nanmean(data, axis=0), np.nanstd(data, axis=0)
        for k, ax in enumerate(axes):
            ax.plot(mid, mean[k], color=colour, label=f"{t} ({len(env[t])} seeds)")
            ax.fill_between(mid, mean[k] - std[k], mean[k] + std[k], color=colour, alpha=0.2)
    for ax, name in zip(axes, ("success (training episodes)", "episode return", "episode cost")):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[2].set_yscale("symlog", linthresh=1e-3)
    axes[2].set_xlabel("environment steps")
    axes[0].legend()
    axes[0].set_title(f"{env['label']}: raw and safe training, mean ± std over seeds", fontsize=10)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=90)
    plt.close(fig)


def report(envs: list[dict], scores: dict, command: str, seeds: range) -> str:
    """The markdown report (the evaluation and training tables, the curves)."""
    lines = [f"`{command}` (without `--reuse` it plays every episode again): {len(seeds)} evaluation episodes per "
             f"policy and filter (reset seeds {seeds.start}-{seeds.stop - 1}), filters in joint mode, the policy's "
             "mean action unless the column says sampled (torch seeded per episode); mean ± std over the training "
             "seeds.", "",
             *evaluation_table(envs, scores), "",
             "Training (this 2-core machine, one thread per run, 2-6 runs and evaluations sharing the cores):", "",
             *training_table(envs), ""]
    for env in envs:
        lines.append(f"![{env['label']}](curves/{env['name']}.png)")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--best", type=Path, default=ROOT / "best.toml")
    ap.add_argument("--seeds", default="1000-1099", help="the evaluation's reset seeds A-B")
    ap.add_argument("--reuse", action="store_true", help="read scores/<name>.json; play only what it lacks")
    ap.add_argument("--readme", type=Path, action="append", default=[], help="rewrite this README's baselines block")
    ap.add_argument("--only", action="append", default=None, help="evaluate only this entry (its name); no report")
    ap.add_argument("--jobs", type=int, default=1, help="processes playing the episodes")
    args = ap.parse_args()
    seeds = evaluate.parse_seeds(args.seeds)
    envs = load_best(args.best, args.only)
    if args.only:  # e.g. two processes on two cores, then one --reuse run for the report
        for env in envs:
            evaluate_env(env, seeds, ROOT / "scores" / f"{env['name']}.json", args.reuse, args.jobs)
        return
    scores = {}
    for env in envs:
        scores[env["name"]] = evaluate_env(env, seeds, ROOT / "scores" / f"{env['name']}.json", args.reuse,
                                           args.jobs)
        curves(env, ROOT / "curves" / f"{env['name']}.png")
    command = " ".join(["baselines/report.py", *sys.argv[1:]])
    text = report(envs, scores, command, seeds)
    (ROOT / "results.md").write_text("# Baselines: evaluation and training\n\n" + text)
    from smgym.bench import README_BEGIN, README_END, update_readme

    for readme in args.readme:
        rel = "" if readme.resolve().parent == ROOT else "baselines/"
        body = text.replace("](curves/", f"]({rel}curves/")
        update_readme(readme, "\n".join([README_BEGIN.format(name=BLOCK), body, README_END.format(name=BLOCK)]), BLOCK)
    print(text)


if __name__ == "__main__":
    main()
