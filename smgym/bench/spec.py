"""A benchmark spec: a TOML file that declares a grid of env x source x filter x faults x seed x episode.

    name = "quick"                       # default: the file's stem
    description = "..."
    seeds = [0, 1]                       # or a count: seeds = 2 is [0, 1]
    episodes = 2                         # episodes per seed and cell (default 1)
    sources = ["source:pseudo-inverse",  # a hand-written source (smgym.sources.SOURCES) ...
               { source = "source:gradient-projection", params = { k = 50.0 }, label = "gp-k50" },
               "../../baselines/runs/panda-reach-sac-s0",   # ... a training run folder (relative to this file)
               "runs:../../baselines/runs"]                 # ... or every run in a folder trained on the cell's env
                                         # (a run's results are keyed by its weights, not its path)
    filters = ["none", "sliding-mode", { filter = "cbf-qp", mode = "task", params = { solver = "daqp" } }]
    faults = { healthy = {}, noisy = { joint_noise = 1e-3 } }   # an optional axis (default: healthy only)

    [[env]]
    id = "smgym/Planar6R-Reach-v0"
    backend = "kinematic"                # default: the environment's (pybullet)
    kwargs = { t_max = 3.0 }             # gym.make keywords: scenario overrides, frame_skip, faults, actuation
    episodes = 4                         # optional: overrides the top-level count for this env (seeds too)
    sources = ["runs:../../baselines/runs"]   # optional: sources for this env only, after the top-level ones

    [reference."smgym/Planar6R-Track-v0"]     # optional: figures to print beside the results (the paper's)
    success = "path finished (Figs. 10-11)"

A filter's ``mode`` defaults to "task" for hand-written sources and "joint" for trained policies. Every cell runs
``seeds x episodes`` episodes; episode e of seed s resets with ``reset_seed(s, e)``. ``load`` checks the keys and
names; ``Spec.check`` builds every environment, source and filter once, so that bad keywords, parameters and
policies whose spaces do not match their environment fail before the first episode.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import policies
from ..envs.faults import FAULT_KWARGS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TOP_KEYS = ("name", "description", "seeds", "episodes", "sources", "filters", "faults", "env", "reference")
ENV_KEYS = ("id", "backend", "kwargs", "episodes", "seeds", "sources", "label")
SOURCE_KEYS = ("source", "params", "label")
FILTER_KEYS = ("filter", "mode", "params", "label")
MODES = ("auto", "task", "joint")
RUNS_PREFIX = "runs:"


class SpecError(ValueError):
    """A spec that cannot run; the message is one line naming the file and the bad value."""


def reset_seed(seed: int, episode: int) -> int:
    """The ``env.reset`` seed of episode ``episode`` of seed ``seed``: independent streams per (seed, episode)."""
    return int(np.random.SeedSequence([int(seed), int(episode)]).generate_state(1)[0])


@dataclass(frozen=True)
class EnvEntry:
    """One ``[[env]]``: the id, backend and keywords of ``gym.make``, its label, seeds and episodes per seed."""

    id: str
    backend: str | None
    kwargs: dict
    label: str
    seeds: tuple[int, ...]
    episodes: int



@dataclass(frozen=True)
class Cell:
    """One cell of the grid: its config (plain JSON) and display labels."""

    env: EnvEntry
    source: dict
    filter: dict
    faults: tuple[str, dict]

    @property
    def labels(self) -> tuple[str, str, str, str]:
        return self.env.label, self.source["label"], self.filter["label"], self.faults[0]

    def config(self) -> dict:
        mode = self.filter["mode"]
        if mode == "auto":
            mode = policies.default_mode(self.source["source"])
        return {
            "env": {"id": self.env.id, "label": self.env.label, "backend": self.env.backend, "kwargs": self.env.kwargs},
            "source": dict(self.source),
            "filter": {"filter": self.filter["filter"], "label": self.filter["label"], "mode": mode,
                       "params": self.filter["params"]},
            "faults": {"label": self.faults[0], "kwargs": self.faults[1]},
        }

    def episodes(self) -> list[dict]:
        """The cell's episode configs, each with its ``key`` (``episode_key``)."""
        base = self.config()
        out = []
        for s in self.env.seeds:
            for e in range(self.env.episodes):
                cfg = {**base, "seed": s, "episode": e, "reset_seed": reset_seed(s, e)}
                cfg["key"] = episode_key(cfg)
                out.append(cfg)
        return out


def make_kwargs(config: dict) -> dict:
    """The ``gym.make`` keywords of an episode or cell config: a trained run's observation keywords (the
    observation it trained on: ``goal_conditioned``, ...), then the env's backend (when given), keywords and
    faults."""
    e, src = config["env"], config.get("source", {})
    shape = policies.observation_kwargs(Path(src["path"])) if src.get("source") == "run" else {}
    return {**shape, **({"backend": e["backend"]} if e["backend"] else {}), **e["kwargs"], **config["faults"]["kwargs"]}


def source_spec(source: dict) -> str:
    """What ``smgym.policies.load`` takes for a cell's source config: ``source:NAME`` or the run folder."""
    return source["path"] if source["source"] == "run" else source["source"]


def episode_key(cfg: dict) -> str:
    """A stable id of an episode config: the SHA-1 of its canonical JSON without labels and local paths (a policy
    counts by its weights' fingerprint), so that relabelling or moving the files keeps finished episodes."""
    def strip(d):
        if isinstance(d, dict):
            return {k: strip(v) for k, v in d.items() if k not in ("label", "path", "key")}
        return d
    return hashlib.sha1(json.dumps(strip(cfg), sort_keys=True).encode()).hexdigest()[:20]


@dataclass
class Spec:
    """A loaded spec (``load``): ``cells`` in grid order, ``reference`` figures per env id."""

    path: Path
    name: str
    description: str
    cells: list[Cell]
    reference: dict = field(default_factory=dict)

    def episodes(self) -> list[dict]:
        """Every episode config of the grid, in order."""
        return [ep for cell in self.cells for ep in cell.episodes()]

    def check(self) -> None:
        """Build every environment (with its faults), source and filter of the grid once: SpecError naming the cell
        for bad keywords or parameters, or a policy whose spaces do not match its environment."""
        import gymnasium as gym

        import smgym  # noqa: F401  (registers the ids)

        from ..wrappers import SafetyFilter

        groups: dict[tuple, list[Cell]] = {}
        for cell in self.cells:  # one environment per env entry and faults
            groups.setdefault((id(cell.env), cell.faults[0]), []).append(cell)
        for cells in groups.values():
            first = cells[0]
            envs: dict[str, Any] = {}  # one per set of keywords (a trained run may shape the observation)
            try:
                loaded = set()
                for cell in cells:
                    cfg = cell.config()
                    kwargs = make_kwargs(cfg)
                    key = json.dumps(kwargs, sort_keys=True, default=str)
                    if key not in envs:
                        envs[key] = gym.make(first.env.id, **kwargs)
                    env = envs[key]
                    where = (f"{self.path}: env {cell.env.id!r}, source {cell.source['label']!r}, "
                             f"filter {cell.filter['label']!r}")
                    try:
                        if cell.source["label"] not in loaded:
                            loaded.add(cell.source["label"])
                            policies.load(source_spec(cfg["source"]), env, **cfg["source"]["params"])
                        if cfg["filter"]["filter"] != "none":
                            f = cfg["filter"]
                            SafetyFilter(env, f["filter"], mode=f["mode"], replace=True, **f["params"])
                    except (TypeError, ValueError) as e:
                        raise SpecError(f"{where}: {str(e).splitlines()[0]}") from None
            except (TypeError, ValueError) as e:
                if isinstance(e, SpecError):
                    raise
                raise SpecError(f"{self.path}: env {first.env.id!r}, faults {first.faults[0]!r}: "
                                f"{str(e).splitlines()[0]}") from None
            finally:
                for env in envs.values():
                    env.close()


def load(path: str | os.PathLike) -> Spec:
    """Read and check a spec's keys and names (``Spec.check`` builds the cells). SpecError for: a missing or
    malformed file, an unknown key, env id, source, filter, mode or fault keyword, a folder that is not a training
    run, and an empty grid."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: no such spec file")
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    _keys(path, raw, TOP_KEYS, "the spec")
    from ..envs import ENV_IDS
    from ..filters import FILTERS

    seeds = _seeds(path, raw.get("seeds", [0]), "seeds")
    episodes = _count(path, raw.get("episodes", 1), "episodes")
    top_sources = _list(path, raw, "sources")
    filters = [_filter(path, f, FILTERS) for f in _list(path, raw, "filters")]
    faults = _faults(path, raw.get("faults", {"healthy": {}}))
    envs = raw.get("env", [])
    if not isinstance(envs, list) or not all(isinstance(e, dict) for e in envs):
        raise SpecError(f"{path}: env must be an array of tables ([[env]]), got {envs!r}")
    cells: list[Cell] = []
    for i, e in enumerate(envs, 1):
        _keys(path, e, ENV_KEYS, f"[[env]] {i}")
        env_id = e.get("id")
        if env_id not in ENV_IDS:
            raise SpecError(f"{path}: [[env]] {i}: unknown env {env_id!r}; valid ids are {sorted(ENV_IDS)}")
        kwargs = e.get("kwargs", {})
        if not isinstance(kwargs, dict):
            raise SpecError(f"{path}: [[env]] {i}: kwargs must be a table, got {kwargs!r}")
        backend = e.get("backend")
        short = env_id.split("/")[-1].removesuffix("-v0")
        label = e.get("label") or short + (f" ({backend})" if backend else "")
        entry = EnvEntry(env_id, backend, dict(kwargs), str(label),
                         _seeds(path, e["seeds"], f"[[env]] {i} seeds") if "seeds" in e else seeds,
                         _count(path, e["episodes"], f"[[env]] {i} episodes") if "episodes" in e else episodes)
        sources = [s for raw_s in top_sources + _list(path, e, "sources", f"[[env]] {i} ")
                   for s in _sources(path, raw_s, env_id)]
        for src in sources:
            for filt in filters:
                for fault in faults.items():
                    cells.append(Cell(entry, src, filt, fault))
    if not cells:
        what = [n for n, v in (("env", envs), ("sources", top_sources or any(e.get("sources") for e in envs)),
                               ("filters", filters)) if not v]
        raise SpecError(f"{path}: the grid is empty (no {', no '.join(what) or 'source matches any env'})")
    labels = [c.labels for c in cells]
    if len(set(labels)) != len(labels):
        dup = next(x for x in labels if labels.count(x) > 1)
        raise SpecError(f"{path}: two cells have the same labels {dup}; give one a label")
    reference = raw.get("reference", {})
    if not isinstance(reference, dict) or any(k not in ENV_IDS for k in reference):
        raise SpecError(f"{path}: reference must be tables named by env id, got {sorted(reference)}")
    return Spec(path, str(raw.get("name", path.stem)), str(raw.get("description", "")), cells, reference)


# ---------------------------------------------------------------------------------------------------- helpers
def _keys(path: Path, table: dict, valid: tuple, where: str) -> None:
    bad = [k for k in table if k not in valid]
    if bad:
        raise SpecError(f"{path}: unknown key {bad[0]!r} in {where}; valid keys are {list(valid)}")


def _list(path: Path, table: dict, key: str, where: str = "") -> list:
    v = table.get(key, [])
    if not isinstance(v, list):
        raise SpecError(f"{path}: {where}{key} must be an array, got {v!r}")
    return v


def _count(path: Path, v: Any, what: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise SpecError(f"{path}: {what} must be a whole number >= 1, got {v!r}")
    return v


def _seeds(path: Path, v: Any, what: str) -> tuple[int, ...]:
    if isinstance(v, int) and not isinstance(v, bool):
        return tuple(range(_count(path, v, what)))
    if (not isinstance(v, list) or not v or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in v)
            or len(set(v)) != len(v)):
        raise SpecError(f"{path}: {what} must be a count >= 1 or a non-empty array of distinct seeds >= 0, got {v!r}")
    return tuple(v)


def _params(path: Path, table: dict, where: str) -> dict:
    p = table.get("params", {})
    if not isinstance(p, dict):
        raise SpecError(f"{path}: {where}: params must be a table, got {p!r}")
    return dict(p)


def _filter(path: Path, f: Any, registry: dict) -> dict:
    f = {"filter": f} if isinstance(f, str) else f
    if not isinstance(f, dict):
        raise SpecError(f"{path}: a filter must be a name or a table, got {f!r}")
    _keys(path, f, FILTER_KEYS, f"filter {f.get('filter')!r}")
    name = f.get("filter")
    if name not in registry:
        raise SpecError(f"{path}: unknown filter {name!r}; valid filters are {sorted(registry)}")
    mode = f.get("mode", "auto")
    if mode not in MODES:
        raise SpecError(f"{path}: filter {name!r}: unknown mode {mode!r}; valid modes are {list(MODES)}")
    params = _params(path, f, f"filter {name!r}")
    if name == "none" and params:
        raise SpecError(f"{path}: the 'none' filter takes no params, got {sorted(params)}")
    label = f.get("label") or name + (f" [{mode}]" if mode != "auto" else "")
    return {"filter": name, "mode": mode, "params": params, "label": str(label)}


def _faults(path: Path, v: Any) -> dict[str, dict]:
    if not isinstance(v, dict) or not v or not all(isinstance(x, dict) for x in v.values()):
        raise SpecError(f"{path}: faults must be a table of label = {{ keyword = value }}, got {v!r}")
    for label, kw in v.items():
        bad = [k for k in kw if k not in FAULT_KWARGS]
        if bad:
            raise SpecError(f"{path}: faults {label!r}: unknown fault {bad[0]!r}; valid faults are "
                            f"{list(FAULT_KWARGS)}")
    return {str(k): dict(x) for k, x in v.items()}


def _sources(path: Path, s: Any, env_id: str) -> list[dict]:
    """The sources an entry gives for ``env_id``: one, or for ``runs:DIR`` every run in DIR trained on it."""
    s = {"source": s} if isinstance(s, str) else s
    if not isinstance(s, dict) or not isinstance(s.get("source"), str):
        raise SpecError(f"{path}: a source must be a string or a table with a source key, got {s!r}")
    _keys(path, s, SOURCE_KEYS, f"source {s['source']!r}")
    spec, params = s["source"], _params(path, s, f"source {s['source']!r}")
    if policies.is_source(spec):
        try:
            name = policies.source_name(spec)
        except ValueError as e:
            raise SpecError(f"{path}: {e}") from None
        return [{"source": spec, "params": params, "label": str(s.get("label") or name)}]
    if spec.startswith(RUNS_PREFIX):
        folder = (path.parent / spec[len(RUNS_PREFIX):]).resolve()
        if not folder.is_dir():
            raise SpecError(f"{path}: {spec}: no such folder {folder}")
        runs = sorted(p.parent for p in folder.glob("*/config.json"))
        return [_run(path, r, params, None) for r in runs
                if json.loads((r / "config.json").read_text()).get("config", {}).get("env") == env_id]
    return [_run(path, (path.parent / spec).resolve(), params, s.get("label"))]


def _run(path: Path, run: Path, params: dict, label: str | None) -> dict:
    try:
        policies.run_config(run)
    except ValueError as e:
        raise SpecError(f"{path}: {e}") from None
    if params:
        raise SpecError(f"{path}: a trained policy takes no params, got {sorted(params)} for {run}")
    return {"source": "run", "params": {}, "label": str(label or run.name), "path": run.as_posix(),
            "weights": policies.fingerprint(run)}
