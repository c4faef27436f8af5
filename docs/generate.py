"""The manual's tables that the code holds: written into ``docs/generated/`` when the site builds (``conf.py``), so
that they cannot drift from the software. Each function returns one Markdown table."""

from __future__ import annotations

from pathlib import Path

GENERATED = Path(__file__).resolve().parent / "generated"


def env_table() -> str:
    """Every registered id: its scenario file, joints n, task kind, constraint rows N, obstacles and title."""
    from smgym import scenario
    from smgym.envs import ENV_IDS, task_kind

    rows = ["| id | scenario | n | task | N | obstacles | what it is |", "|---|---|---|---|---|---|---|"]
    for env_id, name in ENV_IDS.items():
        sc = scenario.load(name)
        rows.append(f"| `{env_id}` | `{name}` | {sc.robot.n} | {task_kind(env_id, None)} | "
                    f"{sc.constraints.size} | {len(sc.obstacles)} | {sc.title} |")
    return "\n".join(rows) + "\n"


def info_table() -> str:
    """Every ``info`` key of ``ArmEnv`` and ``ArmVectorEnv`` (``smgym.envs.arms.INFO``): shape, unit, meaning."""
    from smgym.envs.arms import INFO

    rows = ["| key | shape per robot | unit | meaning |", "|---|---|---|---|"]
    rows += [f"| `{key}` | {shape} | {unit} | {meaning} |" for key, (shape, unit, meaning) in INFO.items()]
    return "\n".join(rows) + "\n"


TABLES = {"envs.md": env_table, "info-keys.md": info_table}


def write_all(folder: Path = GENERATED) -> list[Path]:
    """Write every table of ``TABLES`` into ``folder``; returns the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in TABLES.items():
        path = folder / name
        path.write_text(make())
        paths.append(path)
    return paths


#: the key that tells a table's variants apart: constraints by kind, obstacles by shape, robots by model
_VARIANT = {"constraints[]": "kind", "obstacles[]": "shape", "robot": "model", "reference": "path",
            "obstacles[].motion": "kind"}


def _table_of(where: str) -> str:
    """"constraints[3]" -> "constraints[]"; one link's [inertials.<link>] table -> "inertials.<link>"."""
    import re

    where = re.sub(r"\[\d+\]", "[]", where)
    return "inertials.<link>" if where.startswith("inertials.") else where


def _lookup(raw: dict, where: str):
    """The raw table at ``where`` ("constraints[3]", "obstacles[0].motion") of a scenario file's data, or None."""
    import re

    node = raw
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", where):
        if part == "scenario":
            continue
        try:
            node = node[int(part[1:-1])] if part.startswith("[") else node[part]
        except (KeyError, IndexError, TypeError):
            return None
    return node


def scenario_keys() -> dict:
    """Every key the readers read while loading every shipped scenario: {table: {variant: {key: facts}}}, the
    variant "" for keys of every variant of the table. Facts as ``smgym.scenario.reader.watching`` reports them;
    a vector's length or a default that differs between files is "n" or "varies"."""
    from smgym import scenario
    from smgym.scenario.files import available
    from smgym.scenario.reader import watching

    tables: dict = {}
    for name in available():
        reads: list = []
        with watching(lambda where, key, facts, into=reads: into.append((where, key, facts))):
            sc = scenario.load(name)
        for where, key, facts in reads:
            table = _table_of(where)
            variant = ""
            if table in _VARIANT and key != _VARIANT[table]:
                node = _lookup(sc.raw, where)
                variant = str(node.get(_VARIANT[table], "")) if isinstance(node, dict) else ""
            entry = tables.setdefault(table, {}).setdefault(variant, {}).setdefault(key, {})
            if "type" in entry and "type" in facts:  # the key read again, in another file
                if entry.get("length") != facts.get("length"):
                    entry["length"] = "n"  # the robot's joints or the task's coordinates: differs per file
                if "default" in entry and entry["default"] != facts.get("default"):
                    entry["default"] = "varies"  # e.g. name and title: the file's own name
            for fact, value in facts.items():
                entry.setdefault(fact, value)
            if entry.get("optional"):
                entry.pop("required", None)
    for variants in tables.values():  # a key every variant reads is a key of the table
        named = [v for v in variants if v]
        if len(named) > 1:
            common = set.intersection(*(set(variants[v]) for v in named))
            for key in common:
                variants.setdefault("", {})[key] = variants[named[0]][key]
                for v in named:
                    variants[v].pop(key)
    return tables


def scenario_docs() -> dict:
    """What each key means, as the reader modules of ``smgym.scenario`` declare it (their ``KEYS``): {table: {key:
    (unit, meaning)}}."""
    import importlib
    import pkgutil

    import smgym.scenario as package

    docs: dict = {}
    for info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"smgym.scenario.{info.name}")
        for table, keys in getattr(module, "KEYS", {}).items():
            docs.setdefault(table, {}).update(keys)
    return docs


def _facts(facts: dict) -> tuple[str, str, str]:
    kind = facts.get("type", "any") + (f" ({facts['length']})" if "length" in facts else "")
    if facts.get("required"):
        default = "required"
    elif facts.get("default") == "varies":
        default = "depends on the file"
    elif "default" in facts:
        default = f"`{facts['default']!r}`"
    else:
        default = "optional"
    bounds = [f"> {facts['gt']:g}" if "gt" in facts else "", f">= {facts['ge']:g}" if "ge" in facts else "",
              f"<= {facts['le']:g}" if "le" in facts else ""]
    limits = ", ".join(b for b in bounds if b)
    if "choices" in facts:
        limits = ", ".join(f"`{c}`" for c in facts["choices"])
    return kind, default, limits


def scenario_reference() -> str:
    """The scenario file reference: each table, each of its variants, each key with its type, default and range as
    the readers read them, and its unit and meaning as the readers declare them. Keys no shipped file reaches (a
    variant none uses) follow under "also"."""
    docs, read = scenario_docs(), scenario_keys()
    out = []
    for table, variants in read.items():
        title = "the file's top level" if table == "scenario" else f"`[{table}]`"
        out.append(f"# {title}\n")
        told = docs.get(table, {})
        for variant in sorted(variants, key=lambda v: (v != "", v)):
            keys = variants[variant]
            if not keys:
                continue
            if variant:
                out.append(f"With `{_VARIANT[table]} = \"{variant}\"`:\n")
            out.append("| key | type | default | range or values | unit | meaning |")
            out.append("|---|---|---|---|---|---|")
            for key, facts in keys.items():
                kind, default, limits = _facts(facts)
                unit, meaning = told.get(key, ("", ""))
                out.append(f"| `{key}` | {kind} | {default} | {limits} | {unit} | {meaning} |")
            out.append("")
        seen = {key for keys in variants.values() for key in keys}
        also = [key for key in told if key not in seen]
        if also:
            out.append("Also (no shipped file uses them):\n")
            out.append("| key | unit | meaning |")
            out.append("|---|---|---|")
            out += [f"| `{key}` | {told[key][0]} | {told[key][1]} |" for key in also]
            out.append("")
    for table in (t for t in docs if t not in read):
        out.append(f"# `[{table}]`\n\nNo shipped file uses this table.\n")
        out.append("| key | unit | meaning |")
        out.append("|---|---|---|")
        out += [f"| `{key}` | {unit} | {meaning} |" for key, (unit, meaning) in docs[table].items()]
        out.append("")
    return "\n".join(out) + "\n"


TABLES["scenario-keys.md"] = scenario_reference


def results_table() -> str:
    """Every committed results file with what made it (``benchmarks/provenance.toml``) and whether the code it
    measures changed since (``benchmarks/results_check.py``)."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "results_check.py"
    spec = importlib.util.spec_from_file_location("results_check", path)
    checker = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(checker)
    report, _ = checker.check(checker.load())
    return checker.table(report)


TABLES["results.md"] = results_table
