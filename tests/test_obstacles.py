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
    queried) of at least the influence distance: the bound is a lower bound on a separated pair's distance."""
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
            # separated, the bound is below the distance; overlapping (d < 0, the depth may exceed the bounding
            # radius), the pair is kept
            assert bound[i] <= d + 1e-9 if d >= 0 else bound[i] <= 0.0, (a, b, bound[i], d)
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
    assert "shelf_middle/lbr_iiwa_link_7" in env.unwrapped.constraint_names and np.all(np.isfinite(info["sigma"]))
    if backend == "pybullet":
        bodies = env.unwrapped.backend.obstacles[0].bodies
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


def test_a_crossing_path_is_drawn_per_episode_and_moves_as_its_velocity_says():
    """Crossing (the moving ball of Panda-MovingObstacle): the same seed draws the same path, another seed another;
    the path stays in its box at a speed within its range; point_velocity matches central differences of pose
    (h = 1e-6 s) away from the turns, to 1e-9 m/s (measured 3.5e-10, the differences' rounding)."""
    from smgym.geometry.motion import Crossing
    from smgym.robots.transforms import translation

    m = Crossing(translation(0.45, 0.6, 0.35), [0.25, -0.6, 0.15], [0.65, 0.6, 0.6], [0.2, 0.5], along=1, reverse=True)
    paths = []
    for seed in (0, 0, 1):
        m.reseed(np.random.default_rng(seed))
        paths.append((m.a.copy(), m.b.copy(), m.speed))
    assert np.array_equal(paths[0][0], paths[1][0]) and paths[0][2] == paths[1][2]
    assert not np.array_equal(paths[0][0], paths[2][0])
    assert 0.2 <= m.speed <= 0.5 and m.a[1] == 0.6 and m.b[1] == -0.6  # reverse: from the +y face to the -y one
    period = 2 * m.length / m.speed
    for t in np.linspace(0.01, 2 * period, 37):
        if min(t % period, period - t % period, abs(t % period - period / 2)) < 1e-3:
            continue  # a turn
        fd = (m.pose(t + 1e-6)[:3, 3] - m.pose(t - 1e-6)[:3, 3]) / 2e-6
        np.testing.assert_allclose(m.point_velocity(t, [0.0, 0.0, 0.0]), fd, rtol=0, atol=1e-9)
        p = m.origin(t)
        assert np.all(p >= m.low - 1e-12) and np.all(p <= m.high + 1e-12)
    with pytest.raises(ValueError, match=r"crossing speed must be \(min, max\)"):
        Crossing(np.eye(4), [0, 0, 0], [1, 1, 1], [0.5, 0.2])


@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_the_moving_obstacle_environment_observes_the_ball_and_reseeds_its_path(backend):
    env = gym.make("smgym/Panda-MovingObstacle-v0", backend=backend)
    check_env(env.unwrapped, skip_render_check=True)
    base = env.unwrapped
    L = base.observation_layout
    obs, _ = env.reset(seed=5)
    ball = base.scenario.obstacles[0].motion
    for _ in range(3):
        obs, *_, info = env.step(np.zeros(base.n, dtype=np.float32))
    t = base.elapsed_steps * base.dt
    np.testing.assert_allclose(obs[L["obstacle_position"]], ball.origin(t), atol=1e-6)
    np.testing.assert_allclose(obs[L["obstacle_velocity"]], ball.origin_velocity(t), atol=1e-6)
    names = base.constraint_names
    assert info["sigma"].shape == (len(names),) and "ball/panda_hand" in names
    assert any(k.startswith("self/") for k in names)
    first = ball.a.copy()
    env.reset(seed=6)
    assert not np.array_equal(first, ball.a)
    env.close()


@pytest.mark.parametrize("env_id,name", [("smgym/Iiwa-Track-v0", "iiwa-track-capsules"),
                                         ("smgym/Panda-Reach-v0", "panda-reach-self")])
@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_the_collision_variants_pass_check_env_with_the_filter(env_id, name, backend):
    """The keep-out sphere as link segments, and Panda-Reach with self-collision rows: scenario options of the
    registered ids, with the sliding-mode filter in the loop (its info included in the determinism check)."""
    env = gym.make(env_id, backend=backend, scenario=name, filter="sliding-mode")
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    info = env.step(env.action_space.sample())[4]
    rows = [n for n in env.unwrapped.scenario.constraints.names if "/" in n]
    assert rows and set(rows) <= set(env.unwrapped.constraint_names) and info["sigma"].shape == (env.unwrapped.N,)
    if name == "panda-reach-self":
        assert len(rows) == 36 and all(n.startswith("self/") for n in rows)
    else:
        assert rows == ["keepout/link3", "keepout/link4", "keepout/link5"]
    env.close()


def test_based_on_merges_a_scenario_into_its_base():
    """iiwa-track-capsules is iiwa-track with the outside_sphere rows dropped and a sphere obstacle's distance rows
    added; everything else (robot, path, supervisor, q0) is the base's."""
    base, derived = scenario.load("iiwa-track"), scenario.load("iiwa-track-capsules")
    assert [n for n in base.constraints.names if n.startswith("ball_")] and \
        not [n for n in derived.constraints.names if n.startswith("ball_")]
    assert derived.constraints.names[-3:] == ("keepout/link3", "keepout/link4", "keepout/link5")
    assert np.array_equal(base.q0, derived.q0) and base.supervisor.u_plus == derived.supervisor.u_plus
    assert [n for n in base.constraints.names if not n.startswith("ball_")] == list(derived.constraints.names[:-3])


@pytest.mark.parametrize("text,match", [
    ('based_on = "nowhere"\n', r"based_on 'nowhere': no nowhere.toml"),
    ('based_on = "iiwa-track"\ndrop_constraints = ["cube"]\n', r"drop_constraints \['cube'\]"),
    ('drop_constraints = ["half_space"]\n', r"drop_constraints needs based_on"),
])
def test_bad_based_on_is_an_error_naming_it(tmp_path, text, match):
    import shutil

    folder = tmp_path / "scenarios"
    folder.mkdir()
    shutil.copy(scenario.locate("iiwa-track"), folder / "iiwa-track.toml")
    (folder / "bad.toml").write_text(text)
    with pytest.raises(scenario.ScenarioError, match=match):
        scenario.load(folder / "bad.toml")


def test_a_keep_out_zone_is_drawn_but_not_a_pybullet_collision_body():
    """``collide = false`` (iiwa-track-capsules' sphere): a visual body only, so PyBullet never reports a contact
    with it, while its distance rows are as any obstacle's."""
    import pybullet as p

    env = gym.make("smgym/Iiwa-Track-v0", backend="pybullet")
    bodies = env.unwrapped.backend.obstacles[0]
    (zone,) = bodies.bodies
    assert not env.unwrapped.scenario.obstacles[0].collide
    assert p.getCollisionShapeData(zone, -1, physicsClientId=bodies.client) == ()
    assert p.getVisualShapeData(zone, physicsClientId=bodies.client)
    env.close()


@pytest.mark.parametrize("overrides,match", [
    ({"goal.margin_for": {"self/": -0.1}}, r"margin_for.*>= 0"),
    ({"goal.margin_for": 0.1}, r"margin_for: expected a table"),
    ({"robot.link_shapes": "axes", "robot.link_radius": -1.0}, r"link_radius"),
])
def test_bad_goal_margins_and_link_shapes_are_errors_naming_them(overrides, match):
    with pytest.raises(scenario.ScenarioError, match=match):
        scenario.load("panda-reach-self", overrides)


@pytest.mark.parametrize("env_id,source,kind,unfiltered", [
    ("smgym/Iiwa-Shelf-v0", "push", "obstacle_contacts", 494),
    ("smgym/Panda-MovingObstacle-v0", "fold", "self_contacts", 444),
])
def test_on_pybullet_the_filters_keep_the_links_off_obstacles_and_each_other(env_id, source, kind, unfiltered,
                                                                              benchmark_script):
    """Item 5 of issue 11 on PyBullet (benchmarks/collision.py's table, 10,000 periods, joint mode): unfiltered, the
    source collides in hundreds of agent steps (measured: the iiwa pushed into the shelf 494, the Panda folded into
    itself 444, by PyBullet's own contacts between the meshes); under the sliding-mode and the CBF-QP filters in
    none (distance sigma within its bound: measured 0.02 and 0.07)."""
    bench = benchmark_script("collision")
    assert bench.hold(env_id, {}, "pybullet", source, "none", 10_000)[kind] > unfiltered / 3
    for filt in ("sliding-mode", "cbf-qp"):
        r = bench.hold(env_id, {}, "pybullet", source, filt, 10_000)
        assert r["obstacle_contacts"] == 0 and r["self_contacts"] == 0, (filt, r)
        assert r["ratio"] <= 1.0, (filt, r)
