"""Finding and reading scenario files: a name is looked up as ``NAME.toml`` in $SMGYM_SCENARIOS, the installed data
(``smgym/_data/envs/scenarios``) and the source tree (``envs/scenarios``); a file may be ``based_on`` another.

Files a scenario names (URDFs, meshes, inertials) are relative to the scenario file, or ``pybullet_data:PATH``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .errors import ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def scenario_dirs() -> list[Path]:
    """Where scenario names are looked up: $SMGYM_SCENARIOS, the installed data, the source tree."""
    dirs = []
    if os.environ.get("SMGYM_SCENARIOS"):
        dirs.append(Path(os.environ["SMGYM_SCENARIOS"]))
    here = Path(__file__).resolve().parents[1]  # the smgym package
    dirs += [here / "_data" / "envs" / "scenarios", here.parent / "envs" / "scenarios"]
    return [d for d in dirs if d.is_dir()]


def available() -> list[str]:
    """Names of the scenarios that can be loaded by name."""
    return sorted({p.stem for d in scenario_dirs() for p in d.glob("*.toml")})


def locate(name_or_path: str | os.PathLike) -> Path:
    """The file of a scenario given by name or path."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario file {p} does not exist")
        return p
    for d in scenario_dirs():
        f = d / f"{name_or_path}.toml"
        if f.is_file():
            return f
    raise ScenarioError(f"unknown scenario {str(name_or_path)!r}; available scenarios are {available()}")


def read(file: Path, depth: int = 0) -> dict:
    """A scenario file's tables, its ``based_on`` scenario merged in (``_based``)."""
    try:
        with open(file, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{file}: not valid TOML: {e}") from None
    return _based(raw, file, depth)


def _based(raw: dict, file: Path, depth: int = 0) -> dict:
    """A file with ``based_on = "NAME"`` is that scenario (from the same folder, so that relative paths mean the
    same) with this file's tables merged in key by key, its arrays of tables (``[[constraints]]``,
    ``[[obstacles]]``, ``[[robot.points]]``) appended, its other values replacing the base's, and the base's
    constraints of the kinds in ``drop_constraints`` left out."""
    if "based_on" not in raw:
        if "drop_constraints" in raw:
            raise ScenarioError(f"{file}: drop_constraints needs based_on")
        return raw
    name, drop = raw.pop("based_on"), raw.pop("drop_constraints", [])
    if not isinstance(name, str) or depth > 8:
        raise ScenarioError(f"{file}: based_on must name a scenario (at most 8 deep), got {name!r}")
    base_file = file.parent / f"{name}.toml"
    if not base_file.is_file():
        raise ScenarioError(f"{file}: based_on {name!r}: no {base_file.name} beside it")
    base = read(base_file, depth + 1)
    kinds = {e.get("kind") for e in base.get("constraints", []) if isinstance(e, dict)}
    if not isinstance(drop, list) or not set(drop) <= kinds:
        raise ScenarioError(f"{file}: drop_constraints {drop!r}: the base {name!r} has constraint kinds "
                            f"{sorted(k for k in kinds if k)}")
    base["constraints"] = [e for e in base.get("constraints", []) if e.get("kind") not in drop]

    def merge(into: dict, new: dict) -> dict:
        for k, v in new.items():
            if isinstance(v, dict) and isinstance(into.get(k), dict):
                merge(into[k], v)
            elif isinstance(v, list) and v and all(isinstance(e, dict) for e in v) and isinstance(into.get(k), list):
                into[k] = into[k] + v
            else:
                into[k] = v
        return into

    return merge(base, raw)


def data_path(text: str, file: Path) -> Path:
    """A file named in a scenario: relative to the scenario ``file``, or ``pybullet_data:PATH`` inside PyBullet's
    data."""
    if text.startswith("pybullet_data:"):
        import pybullet_data

        return Path(pybullet_data.getDataPath()) / text.split(":", 1)[1]
    return (file.parent / text).resolve()
