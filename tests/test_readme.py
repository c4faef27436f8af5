"""The README's Python example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks, "the README has no python example"
    scope: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), scope)  # noqa: S102
    assert scope["qdot"].shape == (6,)
    assert scope["sup"].info is not None


def test_readme_gymnasium_example_runs():
    blocks = [b for b in re.findall(r"```python\n(.*?)```", README.read_text(), re.S) if "gym.make" in b]
    assert blocks, "the README has no Gymnasium example"
    scope: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), scope)  # noqa: S102
    assert scope["info"]["cost"] >= 0.0
    assert scope["env"].observation_space.contains(scope["obs"])


def test_readme_safety_filter_example_runs():
    blocks = [b for b in re.findall(r"```python\n(.*?)```", README.read_text(), re.S) if "gym.make" in b]
    scope: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), scope)  # noqa: S102  (imports gym and smgym)
    safety = [b for b in blocks if "SafetyFilter" in b]
    assert safety, "the README has no SafetyFilter example"
    exec(compile(safety[0], "README.md", "exec"), scope)  # noqa: S102
    assert scope["info"]["filter"]["applied"].shape == (5,)
