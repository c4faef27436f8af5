"""The CBF-QP filter: the QP's solution in closed-form cases, the task forms, the fallback, and the iiwa under
random actions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import smgym  # noqa: F401
from smgym.filters import ArmState
from smgym.filters.cbf_qp import CBFQPFilter, rate_bound
from smgym.scenario import load

SOLVERS = ["daqp"]
try:
    import quadprog  # noqa: F401

    SOLVERS.append("quadprog")
except ImportError:  # pragma: no cover
    pass


@pytest.fixture(scope="module")
def sc():
    return load("iiwa-track")


def hand_state(sc, seed=0):
    """Every constraint far inside (sigma = -10), random gradients and task Jacobian."""
    rng = np.random.default_rng(seed)
    n, N = sc.robot.n, sc.constraints.size
    return ArmState(np.zeros(n), np.zeros(n), 0.0, None, rng.normal(size=(3, n)), np.full(N, -10.0),
                    rng.normal(size=(N, n)), np.zeros(N))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("task", ["equality", "penalty", "none"])
def test_no_active_constraint_leaves_the_command(sc, task, solver):
    f = CBFQPFilter(sc, task=task, solver=solver)
    st = hand_state(sc)
    cmd = 0.01 * np.ones(sc.robot.n)
    qdot, scale = f(st, cmd)
    np.testing.assert_allclose(qdot, cmd, rtol=0, atol=1e-9)
    assert scale == 1.0 and f.interventions == 0 and f.diagnostics()["active"] == []


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("task", ["none", "penalty", "equality"])
def test_one_pushed_constraint_gives_the_projection_onto_its_half_space(sc, task, solver):
    f = CBFQPFilter(sc, task=task, solver=solver)
    st = hand_state(sc)
    i = 5
    K = sc.constraints.K[i]
    g = st.grad[i]
    st.sigma[i], st.dsdt[i] = -0.001, 0.02
    cmd = 0.3 * g / np.linalg.norm(g)  # pushes hard: g^T cmd = 0.3 |g| >> -sigma/K - dsdt
    b = -st.sigma[i] / K - st.dsdt[i]
    assert g @ cmd > b + 0.1
    qdot, scale = f(st, cmd)
    assert g @ qdot + st.dsdt[i] <= -st.sigma[i] / K + 1e-9
    assert scale == 1.0 and f.interventions == 1
    assert f.diagnostics()["active"] == [sc.constraints.names[i]]
    if task == "none":  # the closed form: the projection onto {g^T x <= b}, here inside the speed limits
        expected = cmd - (g @ cmd - b) / (g @ g) * g
        assert np.all(np.abs(expected) < sc.robot.limits.velocity)
        np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-9)
    elif task == "equality":  # min |x - cmd|^2 with J x = J cmd, g^T x <= b: cmd - t P g, P the null projector
        J = st.J
        P = np.eye(sc.robot.n) - np.linalg.pinv(J) @ J
        Pg = P @ g
        expected = cmd - (g @ cmd - b) / (g @ Pg) * Pg
        np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-8)
        np.testing.assert_allclose(J @ qdot, J @ cmd, rtol=0, atol=1e-9)
    else:  # weighted projection: H = I + w J^T J, x = cmd - t H^-1 g
        H = np.eye(sc.robot.n) + f.task_weight * st.J.T @ st.J
        Hg = np.linalg.solve(H, g)
        expected = cmd - (g @ cmd - b) / (g @ Hg) * Hg
        np.testing.assert_allclose(qdot, expected, rtol=0, atol=1e-8)


@pytest.mark.parametrize("solver", SOLVERS)
def test_equality_keeps_the_task_and_falls_back_when_infeasible(sc, solver):
    st = hand_state(sc, seed=1)
    n = sc.robot.n
    K = sc.constraints.K
    # feasible: two pushed rows, the task velocity kept exactly
    cmd = 0.2 * st.J[0] / np.linalg.norm(st.J[0])
    for i in (3, 17):
        st.grad[i] = np.random.default_rng(i).normal(size=n)
        st.sigma[i] = -1e-4
        cmd = cmd + 0.05 * st.grad[i] / np.linalg.norm(st.grad[i])
    f = CBFQPFilter(sc, task="equality", fallback="stop", solver=solver)
    qdot, scale = f(st, cmd)
    assert scale == 1.0 and f.infeasible == 0 and f.status == "optimal"
    np.testing.assert_allclose(st.J @ qdot, st.J @ cmd, rtol=0, atol=1e-9)
    assert np.all(st.grad @ qdot + st.dsdt <= -st.sigma / K + 1e-9)
    assert not np.allclose(qdot, cmd)
    # infeasible: a row that is a task row itself (grad = J[0]) asks J[0] qdot < J[0] cmd
    st.grad[8] = st.J[0]
    st.sigma[8] = 0.0
    cmd = 0.2 * st.J[0] / np.linalg.norm(st.J[0])
    assert st.J[0] @ cmd > 0.1
    qdot, scale = f(st, cmd)
    assert scale == 0.0 and np.all(qdot == 0.0)
    d = f.diagnostics()
    assert d["infeasible"] == 1 and d["stops"] == 1 and "infeasible" in d["status"] and d["interventions"] == 2
    soft = CBFQPFilter(sc, task="equality", fallback="soft-task", solver=solver)
    qdot, scale = soft(st, cmd)
    assert scale == 1.0 and soft.infeasible == 1 and soft.stops == 0
    assert soft.status.startswith("infeasible") and soft.status.endswith("soft-task optimal")
    assert np.all(st.grad @ qdot + st.dsdt <= -st.sigma / K + 1e-9)
    assert sc.constraints.names[8] in soft.diagnostics()["active"]
    soft.reset()
    assert soft.infeasible == 0 and soft.interventions == 0


def test_the_chattering_bound_covers_every_sampled_rate(sc):
    """rate_bound is a bound on |grad| . v_max over configurations, checked on random ones."""
    rb = rate_bound(sc)
    lim = sc.robot.limits
    rng = np.random.default_rng(0)
    worst = np.zeros(sc.constraints.size)
    for _ in range(500):
        ev = sc.constraints.evaluate(sc.robot.forward(rng.uniform(lim.lower, lim.upper)))
        worst = np.maximum(worst, np.abs(ev.grad) @ lim.velocity)
    assert np.all(worst <= rb * (1 + 1e-12))
    assert np.all(worst > 0.3 * rb)  # and not uselessly loose


def test_the_chattering_bound_covers_one_period_of_any_motion(sc):
    """The QP's stated bound is the most one control period at any |q_dot| <= v_max can add to a sigma: checked with
    the true kinematics, sigma(q + Ts q_dot) - sigma(q), at random configurations and box vertices of q_dot."""
    bound = CBFQPFilter(sc).chattering_bound
    lim = sc.robot.limits
    rng = np.random.default_rng(1)
    worst = np.zeros(sc.constraints.size)
    for _ in range(300):
        q = rng.uniform(lim.lower, lim.upper)
        before = sc.constraints.evaluate(sc.robot.forward(q)).sigma
        for _ in range(8):
            qdot = np.sign(rng.uniform(-1, 1, sc.robot.n)) * lim.velocity
            after = sc.constraints.evaluate(sc.robot.forward(q + sc.Ts * qdot)).sigma
            worst = np.maximum(worst, after - before)
    assert np.all(worst <= bound * (1 + 1e-9)), dict(zip(sc.constraints.names, worst / bound))  # joint rows: equal
    assert np.median(worst / bound) > 0.2, worst / bound  # and not uselessly loose: measured median 0.40


def test_iiwa_random_actions_stay_within_the_chattering_bound():
    """5,000 control periods of random actions (a new one every 20 periods), reset on end, checked every period:
    with the joint-space filter every non-task-point constraint stays within its bound; the same actions without a
    filter violate by more than 10 bounds."""
    worst = {}
    for filt in (None, "cbf"):
        env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", frame_skip=1).unwrapped
        if filt:
            f = env.set_filter(CBFQPFilter(env.scenario, task="none"))
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        top = np.full(env.N, -np.inf)
        for period in range(5000):
            if period % 20 == 0:
                action = rng.uniform(-1, 1, env.n)
            _, _, terminated, truncated, _ = env.step(action)
            top = np.maximum(top, env.evaluation.sigma)
            if terminated or truncated:
                env.reset()
        worst[filt] = top
    names = env.constraints.names
    rows = [i for i, name in enumerate(names) if not name.endswith("_flange")]
    bound = f.chattering_bound
    assert np.all(worst["cbf"][rows] <= bound[rows]), dict(zip(names, worst["cbf"] - bound))
    assert f.interventions > 100 and f.stops == 0
    assert np.max(worst[None][rows] / bound[rows]) > 10, dict(zip(names, worst[None] / bound))


def test_bad_parameters_list_the_valid_choices(sc):
    with pytest.raises(ValueError, match=r"'both'.*valid task forms are \['equality', 'penalty', 'none'\]"):
        CBFQPFilter(sc, task="both")
    with pytest.raises(ValueError, match=r"'osqp'.*valid solvers are \['daqp', 'quadprog'\]"):
        CBFQPFilter(sc, solver="osqp")
    with pytest.raises(ValueError, match=r"'soft'.*valid fallbacks are \['stop', 'soft-task'\]"):
        CBFQPFilter(sc, fallback="soft")
    for w in (0.0, -1.0, float("nan"), "heavy"):
        with pytest.raises(ValueError, match="task_weight must be a positive"):
            CBFQPFilter(sc, task_weight=w)
    with pytest.raises(TypeError):
        CBFQPFilter(sc, "equality")  # keyword-only


@pytest.mark.parametrize("task", ["equality", "penalty", "none"])
def test_limited_infeasible_takes_the_least_violation_within_reach(sc, task):
    """Two rows that no velocity keeps together (sigma = 0 on both: row a is pushed out at 1/s, d sigma_a/dt = 1, and
    asks q_dot_0 <= -1; row b = -row a asks q_dot_0 >= 0): with limits the filter takes the velocity within reach
    that violates the rows least, sum of squared slacks (q_dot_0 + 1)^2 + q_dot_0^2, minimised at q_dot_0 = -0.5 (here
    inside the box around the last velocity -0.5), not the brake of one row, which would run the other one over."""
    n = sc.robot.n
    st = hand_state(sc, seed=3)
    st.grad[0], st.grad[1] = 0.0, 0.0
    st.grad[0, 0], st.grad[1, 0] = 1.0, -1.0
    st.sigma[:2] = 0.0
    st.dsdt[0] = 1.0
    f = CBFQPFilter(sc, task=task, actuation="limited")
    last = np.full(n, -0.5)
    f.limiter.commit(last)
    st.qdot[:] = last
    cmd = np.full(n, -0.5)
    qdot, scale = f(st, cmd)
    lo, hi = f.limiter.box()
    assert f.stops == 1 and "least-violation soft-optimal" in f.status, f.status
    assert 0.0 <= scale <= 1.0 and np.all(qdot >= lo - 1e-12) and np.all(qdot <= hi + 1e-12)
    assert qdot[0] == pytest.approx(-0.5, abs=1e-6)  # the brake of row a would give lo[0] = -0.5 - a_max dt
    assert lo[0] < -0.5 - 1e-3
    np.testing.assert_allclose(qdot[1:], cmd[1:], atol=1e-6)  # the other joints keep the command
