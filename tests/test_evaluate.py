"""The evaluation script: policies and sources, raw and under both filters, and its errors."""

from __future__ import annotations

import gymnasium as gym
import pytest

import smgym  # noqa: F401


def test_sources_under_each_filter_report_the_table_columns(baselines_script):
    ev = baselines_script("evaluate")
    rows = {f: ev.evaluate("smgym/Planar6R-Reach-v0", "source:pseudo-inverse", f, 1, 0, {"backend": "kinematic"})
            for f in ("none", "sliding-mode", "cbf-qp")}
    from smgym.metrics import EPISODE_METRICS

    for r in rows.values():
        assert set(r) == set(EPISODE_METRICS) | {"filter_us"}
        assert r["cost"] >= 0 and r["max_violation"] >= 0
    assert rows["none"]["filter_us"] == 0.0 and rows["cbf-qp"]["filter_us"] > 0.0


def test_bad_policies_are_refused_before_the_first_step(tmp_path, baselines_script):
    ev = baselines_script("evaluate")
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic")
    with pytest.raises(ValueError, match="valid sources are"):
        ev.load_policy("source:oracle", env)
    with pytest.raises(ValueError, match="not a training run"):
        ev.load_policy(str(tmp_path), env)
    (tmp_path / "config.json").write_text('{"config": {"env": "smgym/Planar6R-Reach-v0", "algo": "ppo"}}')
    (tmp_path / "policy.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="cannot be loaded"):
        ev.load_policy(str(tmp_path), env)
    from smgym.sources import PseudoInverse

    other = PseudoInverse(gym.make("smgym/Panda-Reach-v0", backend="kinematic"))
    with pytest.raises(ValueError, match="does not match the environment's"):
        ev.check_spaces(other, env)
