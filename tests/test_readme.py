"""The README, the front door: short, every Python block runs as written, every local link leads somewhere."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_the_readme_is_short():
    assert len(README.read_text().splitlines()) <= 250


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_every_python_block_of_the_readme_runs(index, capsys):
    scope: dict = {}
    exec(compile(BLOCKS[index], f"README.md#{index}", "exec"), scope)  # noqa: S102
    assert capsys.readouterr().out.strip(), "each quick start prints what it shows"
    if "SafetyFilter" in BLOCKS[index]:
        assert scope["info"]["filter"]["applied"].shape == (7,)
    if "make_vec" in BLOCKS[index]:
        assert scope["obs"].shape[0] == 64 and scope["info"]["cost"].shape == (64,)


def test_the_readme_has_its_quick_starts():
    assert len(BLOCKS) >= 2 and any("SafetyFilter" in b for b in BLOCKS) and any("make_vec" in b for b in BLOCKS)
    assert "smgym bench" in README.read_text()


def test_every_local_link_of_the_readme_exists():
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README.read_text())
    local = [link for link in links if not link.startswith(("http://", "https://"))]
    assert local and all((ROOT / link).exists() for link in local), [x for x in local if not (ROOT / x).exists()]
