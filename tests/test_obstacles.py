"""Obstacles and distance rows in scenario files and environments (issue 11.1, 11.4, 11.7)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import smgym  # noqa: F401  (registers the ids)
from smgym import scenario
from smgym.geometry import Body, signed_distance

SHELF = "iiwa-shelf"


def test_the_shelf_scenario_has_named_distance_rows_for_every_link_and_obstacle():
    sc = scenario.load(SHELF)
    names = sc.constraints.names
    assert "shelf_top/lbr_iiwa_link_5" in names and "table/lbr_iiwa_link_2" in names
    assert sum("/" in n for n in names) == 6 * 7  # six moving links x (table + six boards and walls)
    assert [o.name for o in sc.obstacles][:2] == ["table", "shelf_bottom"]


def test_the_broad_phase_never_skips_a_pair_within_its_influence_distance():
    """At random configurations, every row the broad phase calls far has a true distance (python-fcl, every pair
    queried) of at least the influence distance: the bound is a lower bound."""
    sc = scenario.load(SHELF)
    rows = next(g for g in sc.constraints.groups if g.kind == "distance")
    rng = np.random.default_rng(2)
    lim = sc.robot.limits
    checked = near = 0
    for _ in range(30):
        kin = sc.robot.forward(rng.uniform(lim.lower, lim.upper))
        bound = rows.broad_phase(kin, 0.0)
        for i, (a, b) in enumerate(rows.pairs):
            link = next(s for s in rows.links if s.name == a)
            ob = next(o for o in rows.obstacles if o.name == b)
            d = signed_distance(Body(link.shape, kin.frames[link.link] @ link.offset),
                                Body(ob.shape, ob.motion.pose(0.0)))[0]
            assert bound[i] <= d + 1e-9, (a, b, bound[i], d)
            checked += 1
            near += bound[i] < rows.influence[i]
    assert checked == 30 * 42 and 0 < near < checked  # the bound is tight enough to skip some and keep some


@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_the_shelf_environment_passes_check_env_and_reports_its_distance_rows(backend):
    env = gym.make("smgym/Iiwa-Shelf-v0", backend=backend)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert "shelf_middle/lbr_iiwa_link_7" in info["sigma"] and np.all(np.isfinite(list(info["sigma"].values())))
    if backend == "pybullet":
        bodies = env.unwrapped.backend.obstacles.bodies
        assert len(bodies) == len(env.unwrapped.scenario.obstacles) == 7
    env.close()


def _with(text: str, tmp_path, name: str = "bad.toml"):
    src = scenario.locate(SHELF).read_text()
    f = tmp_path / name
    f.write_text(src + text)
    return f


OBSTACLE = '\n[[obstacles]]\nname = "{name}"\nshape = "{shape}"\nposition = [0, 0, 1]\n'


@pytest.mark.parametrize("extra, match", [
    (OBSTACLE.format(name="x", shape="cone") + "r = 0.1\n", r"shape: unknown value 'cone'"),
    (OBSTACLE.format(name="x", shape="sphere") + "r = -0.1\n", r"obstacles\[7\]\.r: must be > 0"),
    (OBSTACLE.format(name="x", shape="mesh") + 'file = "nowhere.obj"\n', r"nowhere\.obj"),
    (OBSTACLE.format(name="x", shape="sphere") + 'r = 0.1\n[obstacles.motion]\nkind = "linear"\n'
     'velocity = [0, "inf", 0]\n', r"obstacles\[7\]\.motion: obstacle motion velocity must be finite"),
    (OBSTACLE.format(name="table", shape="sphere") + "r = 0.1\n", r"repeated obstacle name 'table'"),
    ('\n[[constraints]]\nkind = "distance"\nlinks = ["lbr_iiwa_link_9"]\n',
     r"unknown link shapes \['lbr_iiwa_link_9'\]"),
    ('\n[[constraints]]\nkind = "distance"\nobstacles = ["wall"]\n', r"unknown obstacles \['wall'\]"),
])
def test_bad_obstacles_and_distance_rows_are_errors_naming_the_key(tmp_path, extra, match):
    with pytest.raises(scenario.ScenarioError, match=match):
        scenario.load(str(_with(extra, tmp_path)))
