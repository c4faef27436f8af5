"""The summary's figures, one PNG per environment: max violation against the task's quality (success rate or
tracking error) for every source x filter, the intervention rates, and the filter's µs per control period. Error
bars are the 95 % intervals of ``smgym.bench.summary``."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .summary import CellSummary, Stat

MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _err(st: Stat, scale: float = 1.0, top: float = math.inf) -> tuple[float, list[list[float]]]:
    """The mean and its error bar, the interval cut to [0, top] (the metrics plotted are >= 0; shares <= 1)."""
    if st.n < 2 or not math.isfinite(st.lo):
        return st.mean * scale, [[0.0], [0.0]]
    lo, hi = max(st.lo, 0.0), min(st.hi, top)
    return st.mean * scale, [[max(st.mean - lo, 0.0) * scale], [max(hi - st.mean, 0.0) * scale]]


def slug(label: str) -> str:
    """A file name for an env label: ``Planar6R-Reach (kinematic)`` -> ``planar6r-reach-kinematic``."""
    return re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")


def plot_env(cells: list[CellSummary], path: Path) -> None:
    """One environment's figure (``cells`` all of one env)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = [s for s in cells if s.stats]
    if not cells:
        return
    reach = cells[0].reach
    groups = list(dict.fromkeys(_group(s) for s in cells))
    filters = list(dict.fromkeys(s.labels[2] for s in cells))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig = plt.figure(figsize=(14, 9))
    grid = fig.add_gridspec(2, 2, height_ratios=(1.2, 1.0))
    ax = [fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    for s in cells:
        g, f = groups.index(_group(s)), filters.index(s.labels[2])
        x, xerr = _err(s.stats["success"], 100.0, 1.0) if reach else _err(s.stats["tracking_rms"], 1e3)
        y, yerr = _err(s.stats["max_violation"])
        ax[0].errorbar(x, y, xerr=xerr, yerr=yerr, fmt=MARKERS[f % len(MARKERS)], color=colors[g % len(colors)],
                       capsize=3, alpha=0.8)
    ax[0].set_xlabel("success rate (%)" if reach else "tracking error rms (mm)")
    ax[0].set_ylabel("max violation (mean per episode)")
    ax[0].set_yscale("symlog", linthresh=1e-4)
    ax[0].set_ylim(bottom=0.0)
    ax[0].grid(alpha=0.3)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colors[g % len(colors)], marker="o", ls="", label=name)
               for g, name in enumerate(groups)]
    handles += [Line2D([], [], color="k", marker=MARKERS[f % len(MARKERS)], ls="", label=name)
                for f, name in enumerate(filters)]
    ax[0].legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                 title="source (colour), filter (marker)", title_fontsize=8)
    width = 0.8 / max(len(filters), 1)
    for k, (metric, title, scale, top) in enumerate((("intervention_rate", "intervention rate (%)", 100.0, 1.0),
                                                     ("filter_us", "filter µs per control period", 1.0, math.inf)), 1):
        for f, filt in enumerate(filters):
            xs, ys, es = [], [], [[], []]
            for s in cells:
                if s.labels[2] == filt and metric in s.stats:
                    y, e = _err(s.stats[metric], scale, top)
                    xs.append(groups.index(_group(s)) + (f - (len(filters) - 1) / 2) * width)
                    ys.append(y)
                    es[0] += e[0]
                    es[1] += e[1]
            ax[k].bar(xs, ys, width, yerr=np.asarray(es) if xs else None, capsize=2, label=filt)
        ax[k].set_xticks(range(len(groups)), groups, rotation=30, ha="right", fontsize=8)
        ax[k].set_ylabel(title)
        ax[k].grid(axis="y", alpha=0.3)
        ax[k].legend(fontsize=7)
    fig.suptitle(cells[0].labels[0])
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)


def _group(s: CellSummary) -> str:
    src, fl = s.labels[1], s.labels[3]
    return src if fl == "healthy" else f"{src} ({fl})"


def plot_all(cells: list[CellSummary], folder: Path) -> list[Path]:
    """One PNG per environment of ``cells`` in ``folder``; returns the paths written."""
    out = []
    for env in dict.fromkeys(s.labels[0] for s in cells):
        path = folder / f"{slug(env)}.png"
        group = [s for s in cells if s.labels[0] == env]
        if any(s.stats for s in group):
            plot_env(group, path)
            out.append(path)
    return out
