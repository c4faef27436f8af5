"""The environment scenarios (iiwa-track, planar6r-reach, panda-reach) and the tilted figure eight, at core level."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from smgym import casestudy, metrics, scenario
from smgym.control.paths import PATHS, TiltedFigureEight

REACH = ("planar6r-reach", "panda-reach")


# ---------------------------------------------------------------------------------------------- the path
def figure_eight():
    return TiltedFigureEight([0.6, 0.0, 0.35], [0.0, 0.3, 0.0], [-0.15, 0.0, 0.2], 2 * math.pi)


def test_tilted_figure_eight_derivative_matches_finite_differences():
    path = figure_eight()
    h = 1e-6
    for lam in np.linspace(0.0, 2 * math.pi, 37):
        _, dp = path(lam)
        numeric = (path(lam + h)[0] - path(lam - h)[0]) / (2 * h)
        np.testing.assert_allclose(dp, numeric, atol=1e-8)


def test_tilted_figure_eight_is_closed_and_smooth():
    path = figure_eight()
    p0, dp0 = path(0.0)
    p1, dp1 = path(path.lambda_end)
    np.testing.assert_allclose(p0, [0.6, 0.0, 0.35], atol=1e-15)  # starts at the centre
    np.testing.assert_allclose(p1, p0, atol=1e-12)
    np.testing.assert_allclose(dp1, dp0, atol=1e-12)  # the tangent closes too: no corner at the seam
    assert path.m == 3


def test_tilted_figure_eight_shape():
    """Lobes at c +/- a (lambda = pi/2, 3 pi/2), width +/- b/2 (lambda = pi/4); planar in span(a, b)."""
    path = figure_eight()
    c, a, b = path.center, path.axis1, path.axis2
    np.testing.assert_allclose(path(math.pi / 2)[0], c + a, atol=1e-12)
    np.testing.assert_allclose(path(3 * math.pi / 2)[0], c - a, atol=1e-12)
    np.testing.assert_allclose(path(math.pi / 4)[0], c + a * math.sin(math.pi / 4) + b / 2, atol=1e-12)
    normal = np.cross(a, b)
    lam = np.linspace(0.0, 2 * math.pi, 50)
    assert max(abs((path(x)[0] - c) @ normal) for x in lam) < 1e-12


def test_tilted_figure_eight_is_registered_and_checks_its_axes():
    assert PATHS["tilted_figure_eight"] is TiltedFigureEight
    params = inspect.signature(TiltedFigureEight).parameters
    assert set(TiltedFigureEight.params) == set(params)
    with pytest.raises(ValueError, match="not parallel"):
        TiltedFigureEight([0, 0, 0], [0.1, 0, 0], [0.2, 0, 0])
    with pytest.raises(ValueError, match="not parallel"):
        TiltedFigureEight([0, 0, 0], [0, 0, 0], [0.2, 0, 0])
    with pytest.raises(ValueError, match="shape"):
        TiltedFigureEight([0, 0], [0.1, 0, 0], [0, 0.1, 0])


# ---------------------------------------------------------------------------------------------- iiwa-track
@pytest.fixture(scope="module")
def iiwa():
    sc = scenario.load("iiwa-track")
    out = {}
    for filt in ("sliding-mode", "none"):
        tr = casestudy.run(sc, filt)
        out[filt] = (tr, metrics.summary(tr))
    return sc, out


def test_iiwa_track_file():
    sc = scenario.load("iiwa-track")
    assert sc.robot.n == 7 and sc.task.m == 3 and sc.Ts == 0.001
    assert sc.env.frame_skip == 20
    assert isinstance(sc.reference, TiltedFigureEight)
    assert sc.constraints.size <= 30
    sigma0 = sc.constraints.evaluate(sc.robot.forward(sc.q0)).sigma
    assert sigma0.max() < 0.0  # q0 inside every constraint
    assert np.linalg.norm(sc.initial_error()) < 2e-3  # the flange starts at p_ref(0)


def test_iiwa_track_is_finished_inside_every_constraint(iiwa):
    sc, runs = iiwa
    tr, s = runs["sliding-mode"]
    assert s["completed"] and not s["blocked"]
    assert s["unsupervised"] == []
    assert s["exceeds_bound"] == []
    bound = metrics.chattering_bound(tr)
    assert np.all(tr.sigma.max(axis=0) <= bound)
    assert s["tracking_rms"] < 5e-3
    assert {"ceil_elbow", "ball_link5"} <= set(s["ever_active"])  # the supervisor had work to do
    # the joint speeds stay within the [robot] velocity limits
    qdot = np.abs(np.diff(tr.q, axis=0)).max(axis=0) / sc.Ts
    assert np.all(qdot < sc.robot.limits.velocity)


def test_iiwa_track_without_the_supervisor_enters_the_sphere_and_the_ceiling(iiwa):
    sc, runs = iiwa
    tr, s = runs["none"]
    assert s["completed"]
    bound = s["chattering_bound"]
    ball = {n: v for n, v in s["max_sigma"].items() if n.startswith("ball_")}
    assert ball["ball_elbow"] > 10 * bound["ball_elbow"]  # the elbow's natural motion goes into the sphere
    assert max(ball.values()) > 10 * bound["ball_elbow"]
    assert s["max_sigma"]["ceil_elbow"] > 0.03  # m: and 3 cm through the ceiling
    assert s["max_sigma"]["ceil_elbow"] > 4 * bound["ceil_elbow"]
    assert s["tracking_rms"] < 5e-3  # the same path, tracked as well


# ---------------------------------------------------------------------------------------------- reach
def acceptance(sc, count: int, seed: int = 0):
    """Fraction of joint samples in the goal box that are goals, and those goals (k, m)."""
    g = sc.goal
    rng = np.random.default_rng(seed)
    Q = rng.uniform(g.lower, g.upper, (count, sc.robot.n))
    kins = [sc.robot.forward(q) for q in Q]
    ok = np.array([sc.constraints.evaluate(k).sigma.max() <= -g.margin for k in kins])
    goals = np.array([sc.task.position(k) for k, keep in zip(kins, ok) if keep])
    return ok.mean(), goals


@pytest.mark.parametrize("name", REACH)
def test_reach_scenario_loads_with_the_start_inside(name):
    sc = scenario.load(name)
    assert sc.goal is not None and sc.reference is None and sc.controller is None
    assert sc.Ts == 0.001 and sc.env.frame_skip == 20 and sc.env.success_tolerance == 0.02
    assert sc.t_max > 0
    assert np.all(np.isfinite(sc.robot.limits.velocity))  # the environments scale actions by these
    assert np.all(sc.goal.lower < sc.goal.upper)
    sigma0 = sc.constraints.evaluate(sc.robot.forward(sc.q0)).sigma
    assert sigma0.max() < -sc.goal.margin  # inside every constraint, with the goals' margin
    kinds = {g.kind for g in sc.constraints.groups}
    assert kinds == {"half_space", "sphere", "joint_range"}


@pytest.mark.parametrize("name", REACH)
def test_reach_goals_are_accepted_often_and_spread_out(name):
    sc = scenario.load(name)
    rate, goals = acceptance(sc, 3000)
    assert rate > 0.05
    span = goals.max(axis=0) - goals.min(axis=0)
    assert np.all(span > 1.0)  # m, in every task coordinate
    # the keep-out sphere (or disc) lies on the straight way from the start to some of the goals
    ball = next(g for g in sc.constraints.groups if g.kind == "sphere" and g.sign[0] < 0)
    c, R = ball.center[0][: sc.task.m], ball.radius[0]
    p0 = sc.task.position(sc.robot.forward(sc.q0))
    d = goals - p0
    t = np.clip((c - p0) @ d.T / (d * d).sum(axis=1), 0.0, 1.0)
    behind = np.linalg.norm(p0 + t[:, None] * d - c, axis=1) < R
    assert 0.05 < behind.mean() < 0.6


def test_panda_fingertip_is_franka_s_end_effector_frame():
    """In the ready pose Franka's default end-effector frame (0.1034 m beyond the flange) is at
    (0.307, 0, 0.487) m; the fingertip point is it."""
    sc = scenario.load("panda-reach")
    ready = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
    kin = sc.robot.forward(ready)
    tip = kin.points[sc.robot.point_index("fingertip")]
    hand = kin.points[sc.robot.point_index("panda_hand")]
    np.testing.assert_allclose(tip, [0.307, 0.0, 0.487], atol=1e-3)
    assert np.linalg.norm(tip - hand) == pytest.approx(0.1034, abs=1e-9)
    assert sc.fixed_joints == {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}


@pytest.mark.parametrize("name", ["iiwa-track", "panda-reach"])
def test_joint_ranges_are_the_urdf_limits_less_five_degrees(name):
    sc = scenario.load(name)
    lim = sc.robot.limits
    jr = next(g for g in sc.constraints.groups if g.kind == "joint_range")
    assert jr.joints == sc.robot.joint_names
    np.testing.assert_allclose(jr.mid + jr.half_range, lim.upper - math.radians(5), atol=1e-4)
    np.testing.assert_allclose(jr.mid - jr.half_range, lim.lower + math.radians(5), atol=1e-4)
    assert np.all(jr.K == 0.02)


def test_the_keep_out_sphere_against_segments_leaves_no_dip_between_points(benchmark_script):
    """iiwa-track keeps five points of the upper arm and forearm out of its sphere, and the axis between them dips
    in (measured 6.96 mm); iiwa-track-capsules (Iiwa-Track-v0's) keeps the segments out (the deepest axis point
    0.49 mm outside), tracking the same path as well (rms 0.11 mm both). Depths from 201 points per segment of the
    run's trajectory (benchmarks/keepout_segments.py)."""
    bench = benchmark_script("keepout_segments")
    depth = {}
    for name in ("iiwa-track", "iiwa-track-capsules"):
        sc = scenario.load(name)
        tr = casestudy.run(sc)
        assert tr.lam[-1] >= sc.reference.lambda_end - 1e-9
        assert np.sqrt((np.linalg.norm(tr.p - tr.p_ref, axis=1) ** 2).mean()) < 5e-4
        depth[name] = bench.dip(sc, tr.q)
    assert depth["iiwa-track"] > 3e-3 and depth["iiwa-track-capsules"] < 0.0, depth
