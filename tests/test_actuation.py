"""Actuator limits as data, the velocity interface that honours them, and filters that know them (issue 10.1-2)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest

import smgym  # noqa: F401  (registers the ids)
from smgym import scenario
from smgym.control.actuation import RateLimiter, braking_K
from smgym.envs import ENV_IDS
from smgym.envs.arm_env import ArmEnv
from smgym.envs.backends import connect_arm, effort_check
from smgym.filters import Recording, SlidingModeFilter
from smgym.supervisor import SlidingModeSupervisor, SupervisorParams
from smgym.wrappers import SafetyFilter

FRANKA_QDDOT_MAX = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]  # rad/s^2, frankaemika.github.io control_parameters


def test_rate_limiter_moves_each_joint_by_at_most_a_dt_within_v_max():
    lim = RateLimiter(np.array([1.0, 2.0]), np.array([10.0, 100.0]), 0.01)  # steps of 0.1 and 1 rad/s
    np.testing.assert_allclose(lim.reachable(np.array([5.0, 5.0])), [0.1, 1.0])  # not committed
    np.testing.assert_allclose(lim.apply(np.array([5.0, -5.0])), [0.1, -1.0])
    np.testing.assert_allclose(lim.apply(np.array([5.0, -5.0])), [0.2, -2.0])  # v_max on joint 2
    np.testing.assert_allclose(lim.apply(np.array([5.0, -5.0])), [0.3, -2.0])
    assert lim.limited == 3
    np.testing.assert_allclose(lim.apply(np.array([0.25, -1.5])), [0.25, -1.5])  # within reach: unchanged
    assert lim.limited == 3
    with pytest.raises(ValueError, match=r"acceleration limits must be 2 finite positive numbers.*\[1.0, inf\]"):
        RateLimiter(np.ones(2), np.array([1.0, np.inf]), 0.01)


def test_stopping_distance_is_where_a_braked_joint_comes_to_rest():
    """Brake from random velocities at the limits (share 1) through the limiter and integrate q (Euler, as the
    kinematic backend): each row's sigma change matches stopping_distance for the linear rows sigma = g^T q, within
    one period's worth of motion."""
    rng = np.random.default_rng(0)
    n, dt = 5, 1e-3
    a, v = rng.uniform(2.0, 20.0, n), rng.uniform(1.0, 3.0, n)
    lim = RateLimiter(v, a, dt)
    grad = rng.normal(size=(4, n))
    for _ in range(5):
        qdot = rng.uniform(-v, v)
        lim.reset(qdot)
        predicted = lim.stopping_distance(grad, qdot, 1.0)
        q = np.zeros(n)
        while np.any(lim.last != 0.0):
            q += dt * lim.apply(np.zeros(n))
        err = np.abs(grad @ q - predicted)
        assert np.all(err <= np.abs(grad) @ (np.abs(qdot) * dt) + 1e-12), (err, predicted)
    # braking_K: K where the row is at rest or receding, distance / rate where braking takes longer
    K = np.array([0.1, 0.1, 0.1])
    np.testing.assert_allclose(braking_K(K, np.array([1.0, 1.0, -1.0]), np.array([0.05, 0.3, 0.3])), [0.1, 0.3, 0.1])


def _braking_by_numpy(sigma, grad, dsdt, K, qdot, actual, coef):
    """eq. (39) with room to brake, written out in numpy: sdot, phi, ahead."""
    sdot = grad @ qdot + dsdt
    dist = np.maximum(grad @ (coef * qdot * np.abs(qdot)), grad @ (coef * actual * np.abs(actual)))
    return sdot, sigma + np.maximum(K * sdot, dist), sigma + np.maximum(dist, 0.0)


def test_the_compiled_kernels_match_numpy_and_their_python_source():
    """The rate-limited sample against the same formulas as numpy expressions (to 1e-12): ``toward`` (the change's
    direction kept within a_max dt), the braking-aware phi of eq. (39) (the supervisor's sample, with an inactive
    constraint set so that phi is all it does) and ``task_progress``; their source run as plain Python gives the same
    bits (what runs without numba); NaN inputs reach phi."""
    from smgym.control import kernels

    rng = np.random.default_rng(3)
    n, N = 7, 27
    lim = RateLimiter(rng.uniform(1.0, 3.0, n), rng.uniform(5.0, 50.0, n), 1e-3)
    table = lim.table(0.5)
    params = SupervisorParams(Ts=1e-3, alpha=100.0, u_plus=1.0, initial="reach")
    for _ in range(20):
        lim.reset(rng.uniform(-1.0, 1.0, n))
        qdot = rng.uniform(-4.0, 4.0, n)
        want = lim.last + min(1.0, 1.0 / np.max(np.abs(qdot - lim.last) / lim.step)) * (qdot - lim.last)
        got = qdot.copy()[None]
        s = kernels.toward(got, lim.last[None], 0, table)
        np.testing.assert_allclose(got[0], np.clip(want, -lim.vmax, lim.vmax), rtol=0, atol=1e-12)
        assert np.all(np.abs(got[0] - lim.last) <= lim.step) and s <= 1.0
        if hasattr(kernels.toward, "py_func"):  # compiled: the plain-Python source gives the same bits
            py = qdot.copy()[None]
            assert kernels.toward.py_func(py, lim.last[None], 0, table) == s and np.array_equal(py, got)
        sigma, grad = -rng.uniform(1, 2, N), rng.normal(size=(N, n))
        dsdt, K = rng.normal(size=N), rng.uniform(.01, .1, N)
        sup = SlidingModeSupervisor(K, n, params, limiter=lim, brake_share=0.5)
        lim.reset(got[0])
        lim.measured(rng.uniform(-1.0, 1.0, n))
        cmd = rng.uniform(-1.0, 1.0, n) * 0.01 + lim.last  # within reach: q_dot = q_dot_cmd (nothing active)
        sup.step(sigma, grad, dsdt, None, cmd)
        coef = 1.0 / (2 * 0.5 * lim.acceleration)
        sdot, phi, _ = _braking_by_numpy(sigma, grad, dsdt, K, cmd, lim.actual, coef)
        np.testing.assert_allclose(sup.info.sigma_dot, sdot, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sup.info.phi, phi, rtol=1e-12, atol=1e-12)
        J, cmd = rng.normal(size=(3, n)), rng.normal(size=n)
        v = J @ cmd
        rho = float(np.clip((J @ got[0]) @ v / (v @ v), 0.0, 1.0))
        assert abs(kernels.task_progress(J[None], 0, got, cmd[None], 1.0) - rho) < 1e-12
    grad[2, 4] = np.nan
    with pytest.raises(ValueError, match=r"grad has non-finite entries at \[\[2, 4\]\]"):
        sup.step(sigma, grad, dsdt, None, lim.last.copy())
    assert kernels.task_progress(J[None], 0, got, np.zeros((1, n)), 0.7) == 0.7


def test_scenarios_carry_acceleration_limits_and_the_loader_checks_them():
    assert scenario.load("panda-reach").robot.limits.acceleration.tolist() == FRANKA_QDDOT_MAX
    for name in ("paper-6r", "paper-puma560", "planar6r-reach", "iiwa-track"):
        acc = scenario.load(name).robot.limits.acceleration
        assert np.all(np.isfinite(acc) & (acc > 0)), name
    with pytest.raises(scenario.ScenarioError, match=r"robot\.acceleration.*> 0.*-1"):
        scenario.load("paper-6r", {"robot.acceleration": -1})


@pytest.mark.parametrize("name", ["paper-6r", "paper-puma560", "planar6r-reach", "iiwa-track"])
def test_acceleration_limits_are_within_the_motors_effort(name):
    """PyBullet's dynamics as the independent truth: at sampled configurations at full speed, every joint
    accelerating at its limit together, in the worst direction, needs at most its effort (measured worst ratios
    0.72, 0.63, 0.97, 0.64 at 400 samples: benchmarks/actuator_limits.py)."""
    ratio, _ = effort_check(scenario.load(name), samples=60, seed=1)
    assert 0.3 < ratio.max() <= 1.0, ratio


def test_panda_inertials_replace_the_placeholders(tmp_path):
    """[robot] inertials puts the identified masses into the URDF PyBullet loads (PyBullet's own file has 0.1 kg m^2
    placeholders); a link the URDF lacks is an error naming it."""
    sc = scenario.load("panda-reach")
    client, arm = connect_arm(sc)
    try:
        mass, _, inertia = p.getDynamicsInfo(arm.body, int(arm.joint_indices[6]), physicsClientId=client)[:3]
        assert mass == pytest.approx(0.735522) and max(inertia) < 0.02  # link 7 (the placeholder: 0.2 kg, 0.1)
    finally:
        p.disconnect(client)
    bad = tmp_path / "bad.toml"
    bad.write_text("[panda_link9]\nmass = 1.0\norigin = [0, 0, 0]\ninertia = [1, 1, 1, 0, 0, 0]\n")
    text = scenario.locate("panda-reach").read_text()
    text = text.replace('inertials = "../robots/panda-inertials.toml"', f'inertials = "{bad}"')
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(scenario.ScenarioError, match="robot.inertials.*no link 'panda_link9'"):
        scenario.load(str(tmp_path / "s.toml"))


@pytest.mark.parametrize("backend", ["kinematic", "pybullet"])
def test_limited_actuation_rate_limits_the_commands_and_counts_them(backend):
    """Full-speed commands that reverse every control period: with actuation="limited" each joint's velocity moves
    by at most a_max dt per period (the cut periods counted in info["rate_limited"]); on PyBullet the motors follow
    the limited command (the limits are within their effort), measured within 2e-2 rad/s (measured 4e-3)."""
    env = gym.make("smgym/Planar6R-Reach-v0", backend=backend, frame_skip=1, actuation="limited").unwrapped
    assert env.actuation == "limited"
    env.reset(seed=0)
    step = env.robot.limits.acceleration * env.dt
    prev, limited, lag = np.zeros(env.n), 0, 0.0
    for k in range(400):
        _, _, _, _, info = env.step(np.full(env.n, 1.0 if k % 2 == 0 else -1.0))
        applied = env.last_qdot
        assert np.all(np.abs(applied - prev) <= step * (1 + 1e-9))
        lag = max(lag, float(np.abs(env.joint_state()[1] - applied).max()))
        limited += info["rate_limited"]
        prev = applied
    assert limited == 400
    assert lag < (2e-2 if backend == "pybullet" else 1e-12), lag
    env.close()


def test_actuation_defaults_and_errors(tmp_path):
    assert gym.make("smgym/Iiwa-Track-v0", backend="kinematic").unwrapped.actuation == "ideal"
    env = gym.make("smgym/Iiwa-Track-v0", filter="sliding-mode")  # PyBullet: limited, and the filter told so
    assert env.unwrapped.actuation == "limited" and env.unwrapped.filter.actuation == "limited"
    wrapped = SafetyFilter(gym.make("smgym/Iiwa-Track-v0"), "cbf-qp")
    assert wrapped.filter.limiter is not None
    with pytest.raises(ValueError, match="unknown actuation 'real'"):
        gym.make("smgym/Iiwa-Track-v0", actuation="real")
    text = scenario.locate("iiwa-track").read_text()
    path = tmp_path / "no-acceleration.toml"
    path.write_text(text.replace("\nacceleration = [", "\n# acceleration = ["))
    assert np.isinf(scenario.load(str(path)).robot.limits.acceleration).all()  # a URDF carries none
    with pytest.raises(ValueError, match=r"acceleration limits must be 7 finite positive.*\[robot\] acceleration"):
        ArmEnv(str(path), backend="kinematic", actuation="limited")
    ArmEnv(str(path), backend="kinematic").close()  # Assumption 1 needs none


@pytest.mark.parametrize("filter", ["sliding-mode", "cbf-qp"])
def test_a_filter_that_knows_the_limits_sends_what_the_joints_can_reach(filter):
    """The filters' outputs with actuation="limited" stay within a_max dt of the last velocity sent (the interface's
    reference), so the environment's limiter never has to cut them on the kinematic backend (rate_limited stays
    0), while the same commands unfiltered are cut in every period."""
    env = gym.make("smgym/Panda-Reach-v0", backend="kinematic", actuation="limited")
    env = SafetyFilter(env, filter, mode="joint")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    cut = 0
    for _ in range(100):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 7))
        cut += info["rate_limited"]
        if term or trunc:
            env.reset()
    assert cut == 0
    raw = gym.make("smgym/Panda-Reach-v0", backend="kinematic", actuation="limited")
    raw.reset(seed=0)
    assert sum(raw.step(rng.uniform(-1, 1, 7))[4]["rate_limited"] for _ in range(10)) == 200


def test_braking_aware_filter_brakes_before_a_joint_limit_it_would_overrun():
    """A joint driven at full speed towards its limit on the kinematic backend with limited actuation: the paper's
    supervisor (actuation ideal, its output then cut by the interface) overruns the limit's bound (51) by far
    (measured 15x); the filter that knows the limits brakes in time and stays within it (measured 0.18 of it)."""
    def worst(actuation: str) -> float:
        env = gym.make("smgym/Panda-Reach-v0", backend="kinematic", actuation="limited", frame_skip=1).unwrapped
        sc = env.scenario
        rec = Recording(SlidingModeFilter(sc, "joint", actuation=actuation), env.v_max)
        if actuation == "ideal":
            with pytest.warns(UserWarning, match="assumes ideal joints"):
                env.set_filter(rec)
        else:
            env.set_filter(rec)
        env.reset(seed=0)
        a = np.zeros(7)
        a[6] = 1.0  # q7 (it moves no point but the hand's) towards its upper limit at 2.61 rad/s
        for _ in range(1500):
            env.step(a)
        row = list(sc.constraints.names).index("q7")
        return float(np.array(rec.sigma)[:, row].max() / rec.chattering_bound[row])

    assert worst("ideal") > 5.0
    assert worst("limited") <= 1.0


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_every_env_runs_limited_on_pybullet(env_id):
    env = gym.make(env_id, filter="sliding-mode")
    env.reset(seed=0)
    info = env.step(env.action_space.sample())[4]
    assert info["filter"]["actuation"] == "limited" and info["rate_limited"] >= 0
    env.close()
