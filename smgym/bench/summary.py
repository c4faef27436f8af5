"""Per-cell statistics of a results file: the mean and a 95 % confidence interval of every metric over the cell's
episodes (its seeds x episodes, independent draws), written as ``summary.md`` and ``summary.csv``.

Intervals: Student's t for the continuous metrics (mean +- t(0.975, n-1) s / sqrt(n)); Wilson's score interval for
``success`` (a proportion, which stays inside [0, 1] at 0 % and 100 %). One episode gives no interval (NaN).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..envs import task_kind
from ..metrics import EPISODE_METRICS, TIMING_METRICS
from .spec import Spec

LEVEL = 0.95
BINARY = ("success",)
METRICS = tuple(EPISODE_METRICS) + tuple(TIMING_METRICS)


@dataclass(frozen=True)
class Stat:
    """mean, the interval [lo, hi] (NaN for n < 2), n, and the smallest and largest value."""

    mean: float
    lo: float
    hi: float
    n: int
    min: float
    max: float

    @property
    def half(self) -> float:
        return (self.hi - self.lo) / 2


def interval(values, binary: bool = False, level: float = LEVEL) -> Stat:
    """The mean of ``values`` (n,) and its ``level`` confidence interval: Wilson's for 0/1 values (``binary``),
    Student's t otherwise."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    n = x.size
    if n == 0:
        raise ValueError("interval of no values")
    mean = float(x.mean())
    if n < 2:
        return Stat(mean, math.nan, math.nan, n, float(x.min()), float(x.max()))
    if binary:
        z = float(stats.norm.ppf(0.5 + level / 2))
        centre = (mean + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * math.sqrt(mean * (1 - mean) / n + z * z / (4 * n * n))
        lo, hi = centre - half, centre + half
    else:
        half = float(stats.t.ppf(0.5 + level / 2, n - 1)) * float(x.std(ddof=1)) / math.sqrt(n)
        lo, hi = mean - half, mean + half
    return Stat(mean, lo, hi, n, float(x.min()), float(x.max()))


@dataclass
class CellSummary:
    """One cell: its labels (env, source, filter, faults), config, the episodes' figures and their errors."""

    labels: tuple[str, str, str, str]
    config: dict
    expected: int
    stats: dict[str, Stat] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.stats["return"].n if self.stats else 0

    @property
    def reach(self) -> bool:
        e = self.config["env"]
        return task_kind(e["id"], e["kwargs"].get("scenario")) == "reach"


def summarize(spec: Spec, lines: dict[str, dict]) -> list[CellSummary]:
    """The spec's cells, in grid order, with the statistics of their lines in ``lines`` (``results.read``); lines of
    other specs are ignored."""
    out = []
    for cell in spec.cells:
        eps = cell.episodes()
        got = [lines[e["key"]] for e in eps if e["key"] in lines]
        s = CellSummary(cell.labels, eps[0], len(eps), errors=[g["error"] for g in got if "error" in g])
        ok = [g for g in got if "error" not in g]
        if ok:
            for m in METRICS:
                src = "timing" if m in TIMING_METRICS else "metrics"
                vals = [g[src][m] for g in ok if m in g.get(src, {})]
                if vals:
                    s.stats[m] = interval(vals, binary=m in BINARY)
        out.append(s)
    return out


# ---------------------------------------------------------------------------------------------------- formatting
def _g(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.3g}"


def fmt(stat: Stat | None, kind: str = "g") -> str:
    """``mean ± half`` of Student's interval, plain ("g"), as a percentage ("%") or in mm ("mm"); a success rate
    with its Wilson interval, ``mean % [lo, hi]`` ("wilson")."""
    if stat is None:
        return "-"
    if kind == "wilson":
        m = f"{100 * stat.mean:.0f} %"
        return m if stat.n < 2 else f"{m} [{100 * stat.lo:.0f}, {100 * stat.hi:.0f}]"
    scale, unit = {"%": (100.0, " %"), "mm": (1e3, " mm"), "g": (1.0, "")}[kind]
    if stat.n < 2:
        return f"{_g(stat.mean * scale)}{unit}"
    half = 0.0 if stat.min == stat.max else stat.half  # identical episodes: no round-off of the std shown
    return f"{_g(stat.mean * scale)} ± {_g(half * scale)}{unit}"


COLUMNS = (("success", "success"), ("tracking_rms", "tracking rms"), ("cost", "episode cost"),
           ("max_violation", "max violation"),
           ("sigma_over_bound", "σ / bound (51)"), ("violation_rate", "violation rate"),
           ("intervention_rate", "intervention"), ("stopped", "stopped"), ("chattering", "chattering (rad/s)"),
           ("filter_us", "filter µs/period"))
_KIND = {"success": "wilson", "tracking_rms": "mm", "violation_rate": "%", "intervention_rate": "%", "stopped": "%"}


def _cell(s: CellSummary, col: str) -> str:
    return fmt(s.stats.get(col), _KIND.get(col, "g"))


def table(cells: list[CellSummary], columns=COLUMNS, env: bool = False, faults: bool = False) -> list[str]:
    """A markdown table of ``cells``: source, filter (and env, faults), n, then ``columns``."""
    head = (["env"] if env else []) + ["source", "filter"] + (["faults"] if faults else []) + ["n"]
    head += [title for _, title in columns]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in cells:
        e, src, filt, fl = s.labels
        n = f"{s.n}" + (f" ({len(s.errors)} failed)" if s.errors else "") + (
            f" of {s.expected}" if s.n + len(s.errors) < s.expected else "")
        row = ([e] if env else []) + [src, filt] + ([fl] if faults else []) + [n]
        rows.append("| " + " | ".join(row + [_cell(s, c) for c, _ in columns]) + " |")
    return rows


def markdown(spec: Spec, cells: list[CellSummary], command: str, provenance: dict) -> str:
    """``summary.md``: one table per environment, the spec's reference figures beside it."""
    faults = len({s.labels[3] for s in cells}) > 1
    total = sum(s.expected for s in cells)
    done = sum(s.n for s in cells)
    lines = [f"# {spec.name}", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [f"`{command}`: {done} of {total} episodes in {len(cells)} cells (smgym {provenance['smgym']}, git "
              f"{provenance['git']}). Each figure is the mean over the cell's episodes (n: seeds x episodes) with a "
              f"95 % confidence interval: ± the half-width of Student's t interval, or [Wilson's interval] for the "
              f"success rate (the goal within tolerance at the end; on tracking tasks, the path finished with the "
              f"final error within it). The tracking rms is over the agent steps (after the first 0.5 s on tracking "
              f"tasks; on reach tasks, the distance to the goal). The metrics are defined in the README "
              f"(`smgym.metrics.EPISODE_METRICS`).", ""]
    for env in dict.fromkeys(s.labels[0] for s in cells):
        group = [s for s in cells if s.labels[0] == env]
        lines += [f"## {env}", ""]
        ref = spec.reference.get(group[0].config["env"]["id"], {})
        if ref:
            lines += [f"- {k}: {v}" for k, v in ref.items()] + [""]
        lines += table(group, faults=faults) + [""]
        errors = sorted({e for s in group for e in s.errors})
        if errors:
            lines += ["Failed episodes: " + "; ".join(errors), ""]
    return "\n".join(lines)


def write_csv(cells: list[CellSummary], path: Path) -> None:
    """``summary.csv``: one row per cell; per metric its mean, lo, hi, min and max."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["env", "source", "filter", "faults", "env_id", "mode", "n", "failed", "expected"]
                   + [f"{m}_{k}" for m in METRICS for k in ("mean", "lo", "hi", "min", "max")])
        for s in cells:
            row = [*s.labels, s.config["env"]["id"], s.config["filter"]["mode"], s.n, len(s.errors), s.expected]
            for m in METRICS:
                st = s.stats.get(m)
                row += [""] * 5 if st is None else [repr(st.mean), repr(st.lo), repr(st.hi), repr(st.min), repr(st.max)]
            w.writerow(row)
