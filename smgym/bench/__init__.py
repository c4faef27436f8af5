"""``smgym bench``: a declared grid of env x source x filter x faults x seed x episode, run in parallel, resumable,
summarised with confidence intervals and plotted.

    smgym bench benchmarks/specs/quick.toml --out DIR [--workers N] [--executor process|ray] [--resume]

- ``spec``: the TOML grid (``load``, ``Spec``, ``SpecError``);
- ``episode``: one episode as a pure function of its config (``run_episode``);
- ``executors``: a local process pool, Ray, or serial;
- ``results``: ``DIR/results.jsonl``, one line per episode;
- ``summary``: ``DIR/summary.md`` and ``DIR/summary.csv``, mean and 95 % interval per cell;
- ``plots``: ``DIR/plots/<env>.png``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from . import results, summary
from .executors import EXECUTORS, default_workers, execute
from .plots import plot_all
from .spec import Spec, SpecError, load, reset_seed

README_BEGIN = "<!-- smgym bench: {name} -->"
README_END = "<!-- /smgym bench: {name} -->"


@dataclass
class Report:
    """What a ``run`` did: episodes in the grid, already finished (skipped), run now, failed now; its wall time;
    the files written; the cells' statistics."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_s: float
    files: list[Path]
    cells: list[summary.CellSummary]


def run(spec: Spec | str | Path, out: Path, *, executor: str = "process", workers: int | None = None,
        address: str | None = None, resume: bool = False, overwrite: bool = False, progress: bool = True,
        command: str | None = None) -> Report:
    """Run a spec's missing episodes into ``out/results.jsonl`` and write the summaries and plots.

    Without ``resume``, an existing results file is an error unless ``overwrite`` (which starts it afresh). With
    ``resume``, episodes whose lines are in the file without an error are skipped (failed ones run again)."""
    spec = load(spec) if not isinstance(spec, Spec) else spec
    out = Path(out)
    path = out / results.FILE
    if path.exists() and not resume and not overwrite:
        raise SpecError(f"{path} exists: pass --resume to continue it or --overwrite to start again")
    if overwrite and not resume:
        spec.check()  # before the old results go
        if path.exists():
            path.unlink()
    episodes = spec.episodes()
    done = results.finished(results.read(path))
    todo = [e for e in episodes if e["key"] not in done]
    start = time.perf_counter()
    failed = 0
    bar = _bar(len(todo), spec.name, progress)
    with results.Writer(path, spec.name) as writer:
        def on_result(line: dict) -> None:
            nonlocal failed
            failed += "error" in line
            writer.write(line)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=failed, refresh=False)

        try:
            execute(todo, on_result, executor=executor, workers=workers, address=address,
                    before=None if overwrite and not resume else spec.check)
        finally:
            if bar is not None:
                bar.close()
    wall = time.perf_counter() - start
    cells, files = write_summaries(spec, out, command or f"smgym bench {spec.path}")
    return Report(len(episodes), len(episodes) - len(todo), len(todo), failed, wall, files, cells)


def write_summaries(spec: Spec, out: Path, command: str) -> tuple[list[summary.CellSummary], list[Path]]:
    """``summary.md``, ``summary.csv`` and the plots of ``out/results.jsonl`` for ``spec``'s cells."""
    out.mkdir(parents=True, exist_ok=True)
    lines = results.read(out / results.FILE)
    cells = summary.summarize(spec, lines)
    prov = next(iter(lines.values()), {}) if lines else {}
    prov = {"smgym": prov.get("smgym", "?"), "git": prov.get("git", "?")}
    md, csv = out / "summary.md", out / "summary.csv"
    md.write_text(summary.markdown(spec, cells, command, prov) + "\n")
    summary.write_csv(cells, csv)
    return cells, [out / results.FILE, md, csv, *plot_all(cells, out / "plots")]


def readme_block(spec: Spec, cells: list[summary.CellSummary], command: str) -> str:
    """The comparison table of a run for a README, between markers naming the spec."""
    keep = ("success", "tracking_rms", "cost", "max_violation", "stopped", "filter_us")
    cols = tuple(c for c in summary.COLUMNS if c[0] in keep)
    body = [f"`{command}` ({sum(s.n for s in cells)} episodes; mean ± 95 % interval, success with Wilson's "
            "interval):", "", *summary.table(cells, cols, env=True)]
    return "\n".join([README_BEGIN.format(name=spec.name), *body, README_END.format(name=spec.name)])


def update_readme(readme: Path, block: str, name: str) -> None:
    """Replace the block between the markers of ``name`` in ``readme`` (ValueError when they are missing)."""
    text = readme.read_text()
    begin, end = README_BEGIN.format(name=name), README_END.format(name=name)
    if begin not in text or end not in text:
        raise ValueError(f"{readme} has no block {begin} ... {end} to replace")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    readme.write_text(head + block + tail)


def _bar(total: int, name: str, enabled: bool):
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="episode", dynamic_ncols=True, mininterval=1.0)


__all__ = ["EXECUTORS", "Report", "Spec", "SpecError", "default_workers", "execute", "load", "readme_block",
           "reset_seed", "run", "update_readme", "write_summaries"]
