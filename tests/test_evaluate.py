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


def test_json_holds_every_episode_of_every_policy_and_filter(tmp_path):
    """``--json FILE --seeds A-B``: per policy and filter the episodes (their reset seeds A..B) and the figures the
    table is made of, each the mean of the episodes' (max violation their largest); an episode replayed by hand
    with the same seed gives the same figures."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    from smgym.metrics import play
    from smgym.policies import load
    from smgym.wrappers import SafetyFilter

    out = tmp_path / "scores.json"
    script = Path(__file__).resolve().parents[1] / "baselines" / "evaluate.py"
    subprocess.run([sys.executable, str(script), "--env", "smgym/Planar6R-Reach-v0", "--policy",
                    "source:pseudo-inverse", "--filters", "none", "sliding-mode", "--seeds", "3-5", "--json",
                    str(out)], check=True, capture_output=True)
    doc = json.loads(out.read_text())
    assert doc["seeds"] == [3, 5] and doc["env"] == "smgym/Planar6R-Reach-v0" and "--seeds 3-5" in doc["command"]
    assert [(e["policy"], e["filter"]) for e in doc["results"]] == [("source:pseudo-inverse", "none"),
                                                                    ("source:pseudo-inverse", "sliding-mode")]
    for entry in doc["results"]:
        eps = entry["per_episode"]
        assert [e["seed"] for e in eps] == [3, 4, 5] and entry["episodes"] == 3
        for key in ("success", "cost", "stopped"):
            assert entry[key] == pytest.approx(sum(e[key] for e in eps) / 3)
        assert entry["max_violation"] == max(e["max_violation"] for e in eps)
    env = SafetyFilter(gym.make("smgym/Planar6R-Reach-v0", backend="kinematic"), "sliding-mode", mode="task")
    again = play(env, load("source:pseudo-inverse", env), 4).result()
    recorded = doc["results"][1]["per_episode"][1]
    assert {k: recorded[k] for k in again} == pytest.approx(again)
    assert doc["results"][1]["stopped"] > 0 and doc["results"][0]["stopped"] == 0  # the filter stopped the arm


@pytest.mark.parametrize("text", ["5-3", "a-b", "-3", "1-2-3", ""])
def test_bad_seed_ranges_are_refused_naming_them(text, baselines_script):
    ev = baselines_script("evaluate")
    with pytest.raises(ValueError, match=f"got {text!r}"):
        ev.parse_seeds(text)
    assert list(ev.parse_seeds("7")) == [7] and list(ev.parse_seeds("2-4")) == [2, 3, 4]
