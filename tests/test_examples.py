"""Every script of examples/ runs, and shows what its page says it shows (the manual's gallery runs them too)."""

from __future__ import annotations

import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str) -> dict:
    """The example's namespace (its functions), without running its ``__main__`` part."""
    return runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name="example")


def test_every_example_is_tested_here():
    tested = {"custom_filter", "own_scenario", "sac_safety_filter", "vector_ppo", "moving_obstacle_gif"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_custom_filter_the_damper_keeps_what_no_filter_breaks():
    ex = load("custom_filter")
    free, damped = ex["run"](None), ex["run"](ex["VelocityDamper"])
    assert free["max violation"] > 0.1  # measured 0.47
    assert damped["max violation"] <= 1e-3 and damped["cost"] <= 1e-3 * free["cost"]  # measured 0 and 0
    shipped = ex["run"]("sliding-mode")
    assert shipped["max violation"] < 0.05 * free["max violation"]  # measured 0.0051 (its boundary layer)


def test_own_scenario_reaches_its_goals_on_pybullet(capsys):
    load("own_scenario")["main"](episodes=2)
    out = capsys.readouterr().out
    assert "xArm 6" in out and out.count("reached True") == 2, out  # measured 5 of 5


def test_sac_safety_filter_trains_and_acts_with_and_without_the_filter(capsys):
    load("sac_safety_filter")["main"](steps=600)
    out = capsys.readouterr().out
    assert "with the filter" in out and "without it" in out, out


def test_vector_ppo_trains_on_sixteen_robots(capsys):
    load("vector_ppo")["main"](steps=2048)
    assert "16 robots" in capsys.readouterr().out


def test_moving_obstacle_gif_writes_a_gif(tmp_path, capsys):
    path = load("moving_obstacle_gif")["main"](steps=5, out=str(tmp_path / "ball.gif"))
    assert path.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert "6 frames" in capsys.readouterr().out
