"""The manual (docs/) and the README: every Python block and every shell command runs as written (or says why
not), the tables the manual generates from the code hold every id, ``info`` key and scenario key the software really
has, and every committed result says what made it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import smgym
from smgym.envs.arms import INFO, INFO_KEYS, OPTIONAL_INFO

DOCS = Path(__file__).resolve().parents[1] / "docs"
BLOCKS = [(page.name, i, block) for page in sorted(DOCS.glob("*.md"))
          for i, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), re.S))]


def test_the_pages_have_python_examples():
    assert len(BLOCKS) >= 4, [b[:2] for b in BLOCKS]


@pytest.mark.parametrize("page,index,block", BLOCKS, ids=[f"{p}-{i}" for p, i, _ in BLOCKS])
def test_every_python_block_of_the_manual_runs(page, index, block, capsys):
    exec(compile(block, f"docs/{page}#{index}", "exec"), {})  # noqa: S102
    assert capsys.readouterr().out.strip(), "each example prints what it shows"


def test_the_info_table_is_what_both_environments_report():
    env = gym.make("smgym/Panda-Reach-v0", backend="kinematic", filter="sliding-mode", report_timing=True)
    env.reset(seed=0)
    info = env.step(env.action_space.sample())[-1]
    env.close()
    assert set(info) == set(INFO)
    envs = gym.make_vec("smgym/Iiwa-Track-v0", num_envs=3, filter="sliding-mode")
    envs.reset(seed=0)
    info = envs.step(envs.action_space.sample())[-1]
    envs.close()
    assert {k for k in info if not k.startswith("_")} == set(INFO_KEYS)  # a tracking task, no timing
    assert info["cost"].shape == (3,) and np.all(info["cost"] >= 0.0)
    assert set(OPTIONAL_INFO) < set(INFO)


def test_the_generated_tables_name_every_id_and_key(docs_generate):
    gen = docs_generate
    envs, keys = gen.env_table(), gen.info_table()
    assert all(f"`{env_id}`" in envs for env_id in smgym.ENV_IDS)
    assert all(f"| `{key}` |" in keys for key in INFO)
    assert len(envs.splitlines()) == len(smgym.ENV_IDS) + 2 and len(keys.splitlines()) == len(INFO) + 2


def _keys_of(node, where: str, out: set) -> set:
    """Every (table, key) of a scenario file's data, tables of arrays as "constraints[]"."""
    for key, value in node.items():
        out.add((where, key))
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for v in value:
                _keys_of(v, f"{where}.{key}[]" if where != "scenario" else f"{key}[]", out)
        elif isinstance(value, dict) and key in ("robot", "task", "simulation", "supervisor", "goal", "env",
                                                 "resolution", "reference", "controller", "plot", "motion"):
            _keys_of(value, key if where == "scenario" else f"{where}.{key}", out)
    return out


def test_the_scenario_reference_holds_every_key_of_every_shipped_file(docs_generate):
    """Every key the shipped files give is in the reference, under its table (read by the readers themselves)."""
    from smgym.scenario.files import available, locate, read

    tables = docs_generate.scenario_keys()
    known = {(table, key) for table, variants in tables.items() for keys in variants.values() for key in keys}
    given: set = set()
    for name in available():
        _keys_of(read(locate(name)), "scenario", given)
    missing = {(t, k) for t, k in given if t in tables and (t, k) not in known}
    assert not missing, sorted(missing)
    assert {"constraints[]", "obstacles[]", "supervisor", "simulation", "robot"} <= set(tables)
    kinds = tables["constraints[]"]
    assert {"half_space", "joint_range", "distance"} <= set(kinds)
    assert tables["supervisor"][""]["law"]["choices"] == ("transpose", "pinv", "qp")
    assert tables["simulation"][""]["Ts"] == {"type": "number", "gt": 0, "required": True}


def test_every_key_the_readers_read_says_its_unit_and_meaning(docs_generate):
    gen = docs_generate
    docs, tables = gen.scenario_docs(), gen.scenario_keys()
    undocumented = [(t, k) for t, variants in tables.items() for keys in variants.values() for k in keys
                    if not all(docs.get(t, {}).get(k, ("", "")))]
    assert not undocumented, undocumented
    assert docs["simulation"]["Ts"][0] == "s" and docs["constraints[]"]["d_safe"][0] == "m"
    assert "| `Ts` | number | required | > 0 | s | the control period |" in gen.scenario_reference()


def test_every_committed_result_has_its_provenance(benchmark_script):
    checker = benchmark_script("results_check")
    entries = checker.load()
    report, unlisted = checker.check(entries)
    assert not unlisted, unlisted
    assert all((DOCS.parent / f).exists() for e in entries for f in e["files"])
    assert all((DOCS.parent / p).exists() for e in entries for p in e["measures"]), "a measured path that is gone"
    assert len(report) == len(entries) and "| fresh |" in checker.table([dict(report[0], stale=[])])


def test_a_result_goes_stale_when_the_code_it_measures_changes(tmp_path, benchmark_script):
    checker = benchmark_script("results_check")

    def git(*args):
        return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path,
                              capture_output=True, text=True, check=True).stdout.strip()

    git("init", "-q")
    (tmp_path / "code.py").write_text("x = 1\n")
    (tmp_path / "other.py").write_text("y = 1\n")
    git("add", "-A")
    git("commit", "-qm", "first")
    made = git("rev-parse", "HEAD")
    entry = {"title": "t", "files": [], "command": "c", "measures": ["code.py"], "version": "0", "revision": made,
             "date": "d"}
    (tmp_path / "other.py").write_text("y = 2\n")
    git("commit", "-qam", "an unmeasured change")
    assert checker.check([entry], tmp_path)[0][0]["stale"] == []
    (tmp_path / "code.py").write_text("x = 2\n")
    git("commit", "-qam", "a measured change")
    (stale,) = checker.check([entry], tmp_path)[0][0]["stale"]
    assert stale[2] == ["code.py"]


SHELL = re.compile(r"(<!-- not run: (.+?) -->\n)?```sh\n(.*?)```", re.S)
PAGES = [DOCS.parent / "README.md", *sorted(DOCS.glob("*.md"))]
COMMANDS = [(page.name, line.split("  #")[0].strip()) for page in PAGES
            for marked, _, block in SHELL.findall(page.read_text()) if not marked
            for line in block.splitlines() if line.strip() and not line.lstrip().startswith("#")]


def test_every_shell_block_runs_or_says_why_not():
    for page in PAGES:
        for marked, reason, block in SHELL.findall(page.read_text()):
            assert not marked or len(reason) > 10, (page.name, block)
    assert all(cmd.split()[0] in (".venv/bin/smgym", "smgym") for _, cmd in COMMANDS), COMMANDS
    assert len(COMMANDS) >= 8


@pytest.mark.parametrize("page,command", COMMANDS, ids=[f"{p}-{i}" for i, (p, _) in enumerate(COMMANDS)])
def test_every_unmarked_shell_command_runs(page, command, tmp_path):
    """In a scratch folder, with the repository's paths made absolute (the outputs land in the scratch folder)."""
    exe = Path(sys.executable).parent / "smgym"
    args = [str(DOCS.parent / a) if "/" in a and (DOCS.parent / a).exists() else a for a in command.split()[1:]]
    done = subprocess.run([str(exe), *args], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, (page, command, done.stderr[-2000:])
    assert done.stdout.strip()
