"""Shared fixtures."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

BASELINES = Path(__file__).resolve().parents[1] / "baselines"


@pytest.fixture
def baselines_script():
    """Load a script of ``baselines/`` (not an installed package) as a module: ``baselines_script("train")``."""

    def load(name: str):
        spec = importlib.util.spec_from_file_location(f"smgym_baselines_{name}", BASELINES / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load
