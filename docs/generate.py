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
