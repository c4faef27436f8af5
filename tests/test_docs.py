"""The manual (docs/): its Python examples run as written, and the tables it generates from the code hold every
id and every ``info`` key the environments really report."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import smgym
from smgym.envs.arms import INFO, INFO_KEYS, OPTIONAL_INFO

DOCS = Path(__file__).resolve().parents[1] / "docs"
BLOCKS = [(page.name, i, block) for page in sorted(DOCS.glob("*.md"))
          for i, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), re.S))]


def _generate():
    spec = importlib.util.spec_from_file_location("docs_generate", DOCS / "generate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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


def test_the_generated_tables_name_every_id_and_key():
    gen = _generate()
    envs, keys = gen.env_table(), gen.info_table()
    assert all(f"`{env_id}`" in envs for env_id in smgym.ENV_IDS)
    assert all(f"| `{key}` |" in keys for key in INFO)
    assert len(envs.splitlines()) == len(smgym.ENV_IDS) + 2 and len(keys.splitlines()) == len(INFO) + 2
