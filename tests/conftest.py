"""Shared fixtures."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(folder: str, name: str):
    """A script of ``folder`` (``baselines/``, ``benchmarks/``: not installed packages) loaded as a module."""
    spec = importlib.util.spec_from_file_location(f"smgym_{folder}_{name}", ROOT / folder / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def baselines_script():
    """Load a script of ``baselines/`` as a module: ``baselines_script("train")``."""
    return lambda name: _script("baselines", name)


@pytest.fixture
def benchmark_script():
    """Load a script of ``benchmarks/`` as a module: ``benchmark_script("collision")``."""
    return lambda name: _script("benchmarks", name)


@pytest.fixture
def docs_generate():
    """``docs/generate.py`` (the manual's generated tables) as a module."""
    return _script("docs", "generate")


#: A gap of issue 11 (open), measured and kept visible: strict, so a fix shows up as an XPASS (a failure) and the
#: entry must go. In task mode the correction lives in the task's null space; a ball crossing at up to 0.5 m/s runs
#: into links 4 and 5 faster than the null space can move them, the arm is stopped (96 % of the periods under push)
#: and the ball's own motion drives sigma to 15 bounds. Joint mode (B = I) holds on both backends.
_MOVING_TASK = ("issue 11: in task mode a crossing ball outruns the null-space correction (max sigma / bound 15 "
                "under push); the task must give way to a moving obstacle")
KNOWN_GAPS = {
    "tests/test_adversarial.py::test_adversaries_in_task_mode_keep_the_bound_or_are_blocked"
    "[smgym/Panda-MovingObstacle-v0-random]": _MOVING_TASK,
    "tests/test_adversarial.py::test_adversaries_in_task_mode_keep_the_bound_or_are_blocked"
    "[smgym/Panda-MovingObstacle-v0-push]": _MOVING_TASK,
    "tests/test_adversarial.py::test_on_pybullet_the_filter_that_knows_the_limits_keeps_its_bound"
    "[smgym/Panda-MovingObstacle-v0-push-task]": _MOVING_TASK,
    "tests/test_yielding.py::test_adversaries_in_task_mode_with_yield_keep_the_promise"
    "[smgym/Panda-MovingObstacle-v0-push]": _MOVING_TASK,
}


def pytest_collection_modifyitems(items):
    for item in items:
        if item.nodeid in KNOWN_GAPS:
            item.add_marker(pytest.mark.xfail(strict=True, reason=KNOWN_GAPS[item.nodeid]))
