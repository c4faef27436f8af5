"""The sliding-mode supervisor against the paper's own statements: eqs. (36)/(35)/(25), (37)/(34), (40), (45)-(49),
(50)/(51), Sec. 4.3 (auto-regulation), Sec. 4.4 (blocking), footnote 4 (initial state outside Phi)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from smgym.constraints import ConstraintSet, HalfSpace, JointRange
from smgym.resolution import Resolver
from smgym.robots import planar
from smgym.supervisor import InitialStateError, MinNormQP, SlidingModeSupervisor, SupervisorParams

TS, ALPHA, K = 5e-4, 100.0, 0.1


def params(**kw) -> SupervisorParams:
    base = dict(Ts=TS, alpha=ALPHA, u_plus=1.0)
    base.update(kw)
    return SupervisorParams(**base)


def joint_space_run(qdot_cmd, constraints, q0, steps, robot=None, **kw):
    """Supervise a joint-velocity command with B = I (every joint free); return sigma, phi, info per step."""
    robot = robot or planar(3, 1.0)
    cset = ConstraintSet(robot, constraints, default_K=K)
    sup = SlidingModeSupervisor(cset.K, robot.n, params(**kw))
    q = np.array(q0, dtype=float)
    eye = np.eye(robot.n)
    sig, phi, infos = [], [], []
    for k in range(steps):
        ev = cset.evaluate(robot.forward(q), k * TS)
        cmd = qdot_cmd(k) if callable(qdot_cmd) else np.asarray(qdot_cmd, dtype=float)
        qdot = sup.step(ev.sigma, ev.grad, ev.dsdt, eye, cmd)
        sig.append(ev.sigma)
        phi.append(sup.info.phi)
        infos.append(sup.info)
        q = q + TS * qdot
    return np.array(sig), np.array(phi), infos, sup


# ---------------------------------------------------------------------------------------------- one constraint
def test_single_constraint_slides_within_the_chattering_bound():
    """A joint driven into its limit at 0.5 rad/s: phi reaches 0 and then chatters around it (eq. 18),
    sigma stays below eq. (51), Ts alpha K u_plus, and the limit is reached smoothly (Sec. 5.1.1)."""
    limit = JointRange(["q1"], 0.0, 1.0)
    sig, phi, infos, sup = joint_space_run([0.5, 0.0, 0.0], [limit], [0.5, 0, 0], 8000)
    bound = TS * ALPHA * K * 1.0
    assert sig[:, 0].max() <= bound
    assert sig[-1, 0] > -2 * bound  # it does get to the boundary, not stuck far from it
    late = phi[4000:, 0]
    assert (late > 0).any() and (late <= 0).any()
    flips = np.count_nonzero(np.diff(np.sign(late)) != 0)
    assert flips > 100  # a sliding regime: high-frequency switching
    assert max(abs(late)) <= TS * ALPHA * K * 1.0 * 1.5  # eq. (50) with ||grad^T B|| = 1/half_range = 1


def test_without_supervision_the_same_push_violates():
    limit = JointRange(["q1"], 0.0, 1.0)
    robot = planar(3, 1.0)
    q = np.array([0.5, 0, 0])
    q_end = q + 8000 * TS * np.array([0.5, 0, 0])
    cset = ConstraintSet(robot, [limit])
    assert cset.evaluate(robot.forward(q_end)).sigma[0] > 0.9  # so the test above can fail


def test_b_sm_settles_on_the_equivalent_control():
    """Sec. 3.2.1 / 4.2: in the sliding regime b_SM auto-regulates to the equivalent control, here the
    command's component into the limit (-3 rad/s on joint 1), without being told it. An amplitude below that
    (u_plus = 2.5 < 3, no auto-regulation) cannot hold the limit."""
    limit = JointRange(["q1"], 0.0, 1.0)
    cmd = [3.0, 0.5, 0.0]
    sig, _, infos, sup = joint_space_run(cmd, [limit], [0.8, 0, 0], 4000, u_plus=5.0)
    assert sig[:, 0].max() <= TS * ALPHA * K * 5.0
    np.testing.assert_allclose(sup.b_sm, [-3.0, 0.0, 0.0], atol=0.3)
    sig_lo, _, _, _ = joint_space_run(cmd, [limit], [0.8, 0, 0], 4000, u_plus=2.5, block_time=100.0)
    assert sig_lo[:, 0].max() > 0.1


def test_lower_bound_tells_the_sign_of_phi_dot():
    """eqs. (23)/(37): at an active sample, u_plus above the reported bound u^phi makes phi decrease, below
    it phi increases (the bound is instantaneous: it depends on the state b_SM)."""
    limit = JointRange(["q1"], 0.0, 1.0)
    _, phi, infos, _ = joint_space_run([3.0, 0.0, 0.0], [limit], [0.8, 0, 0], 3000, u_plus=1.0, block_time=100.0)
    lower = np.array([i.u_lower if i.active[0] else np.nan for i in infos[:-1]])
    dphi = np.diff(phi[:, 0])
    below = lower < 0.9
    above = lower > 1.1
    assert below.sum() > 10 and above.sum() > 100
    assert np.all(dphi[below] < 0)
    assert np.all(dphi[above] > 0)


def test_lower_bound_matches_the_drift_measured_by_finite_differences():
    """u^phi for one active constraint is max(L_f phi, 0) / ||L_g phi|| (eq. 23 normalised). L_f phi is the
    drift of phi with u = 0: measure it by one Euler step with u = 0 and compare."""
    robot = planar(3, 1.0)
    limit = JointRange(["q1"], 0.0, 1.0)
    cset = ConstraintSet(robot, [limit], default_K=K)
    sup = SlidingModeSupervisor(cset.K, 3, params(alpha_ar=None, block_time=10.0))
    eye = np.eye(3)
    q = np.array([0.9, 0.2, 0.0])
    cmd = np.array([0.8, 0.1, 0.0])
    for _ in range(400):  # get into the sliding regime first
        ev = cset.evaluate(robot.forward(q))
        qdot = sup.step(ev.sigma, ev.grad, ev.dsdt, eye, cmd)
        q = q + TS * qdot
    checked = 0
    for _ in range(50):
        ev = cset.evaluate(robot.forward(q))
        b = sup.b_sm.copy()
        qdot = sup.step(ev.sigma, ev.grad, ev.dsdt, eye, cmd)
        info = sup.info
        if info.active[0]:
            # drift: next phi if u were 0 (b decays by the filter alone)
            q1 = q + TS * qdot
            b1 = b + TS * ALPHA * (0.0 - b)
            ev1 = cset.evaluate(robot.forward(q1))
            phi1 = ev1.sigma + K * (ev1.grad @ (cmd + b1))
            lf = (phi1[0] - info.phi[0]) / TS
            L = ALPHA * K * np.linalg.norm(ev.grad[0])
            assert info.u_lower == pytest.approx(max(lf, 0.0) / L, rel=0.05, abs=0.02)
            checked += 1
        q = q + TS * qdot
    assert checked > 10


# ---------------------------------------------------------------------------------------------- several constraints
def two_rows():
    rng = np.random.default_rng(3)
    return rng.normal(size=(2, 5))


def two_active_sample(law: str) -> tuple[np.ndarray, np.ndarray]:
    """One joint-space sample (B = I) with both rows of ``two_rows`` active (phi > 0): L = alpha K nabla sigma^T (eq.
    42) and the switching action u_SM the law gives."""
    grad = two_rows()
    sup = SlidingModeSupervisor([K, K], grad.shape[1], params(law=law, initial="reach"))
    sup.step(np.array([0.01, 0.02]), grad, np.zeros(2), None, np.zeros(grad.shape[1]))
    assert sup.info.active.all()
    return ALPHA * K * grad, sup.info.u


def test_transpose_law_is_minus_Lt_ones():
    L, u = two_active_sample("transpose")
    d = -L.T @ np.ones(2)  # eq. (36), at the amplitude u_plus = 1
    np.testing.assert_allclose(u, d / np.linalg.norm(d), atol=1e-12)


def test_pinv_law_decreases_every_active_phi_at_the_same_rate():
    L, u = two_active_sample("pinv")
    d = -np.linalg.pinv(L) @ np.ones(2)  # eq. (35): L d = -1_h
    np.testing.assert_allclose(u, d / np.linalg.norm(d), atol=1e-12)
    Lu = L @ u
    assert Lu[0] < 0 and Lu[0] == pytest.approx(Lu[1], rel=1e-12)


def test_qp_law_is_the_minimum_norm_solution_of_the_inequalities():
    """eq. (25) against brute force: the minimum-norm point of {d : L d <= -1} is the projection of 0 onto
    one of the faces or their intersection; enumerate them."""
    rng = np.random.default_rng(7)
    qp = MinNormQP()
    for _ in range(20):
        L = rng.normal(size=(3, 6))
        d = qp(L)
        assert d is not None and np.all(L @ d <= -1 + 1e-7)
        best = None
        for mask in range(1, 8):
            rows = [i for i in range(3) if mask >> i & 1]
            A = L[rows]
            cand = -np.linalg.pinv(A) @ np.ones(len(rows))
            if np.all(L @ cand <= -1 + 1e-9) and (best is None or cand @ cand < best @ best):
                best = cand
        np.testing.assert_allclose(d, best, atol=1e-6)


def test_the_qp_law_reports_its_fallbacks():
    """Two ranges on one joint that no q satisfies together: (25) is infeasible, the law falls back to (35), and
    the supervisor says so every such sample (issue 9.13); the other laws never fall back."""
    apart = [JointRange(["q1"], 0.0, 0.1, names=["low"]), JointRange(["q1"], 1.0, 0.1, names=["high"])]
    _, _, infos, sup = joint_space_run([0.0, 0.0, 0.0], apart, [0.5, 0.0, 0.0], 50, law="qp", initial="reach")
    fell = [i.fallback for i in infos]
    assert all(i.active.all() for i in infos) and all(fell) and sup.law_fallbacks == len(infos) == 50
    sup.reset()
    assert sup.law_fallbacks == 0
    _, _, infos, sup = joint_space_run([0.0, 0.0, 0.0], apart, [0.5, 0.0, 0.0], 50, law="pinv", initial="reach")
    assert not any(i.fallback for i in infos) and sup.law_fallbacks == 0


@pytest.mark.parametrize("law", ["transpose", "pinv", "qp"])
def test_every_law_keeps_two_joint_limits(law):
    """Two joints driven into their limits at once: both held within eq. (51)."""
    limits = JointRange(["q1", "q2"], 0.0, [1.0, 0.8])
    sig, _, infos, _ = joint_space_run([0.4, -0.3, 0.1], [limits], [0.7, -0.5, 0.0], 6000, law=law)
    assert sig.max() <= TS * ALPHA * K * 1.0
    assert max(i.active.sum() for i in infos) == 2


# ---------------------------------------------------------------------------------------------- the paper's 3R example
def three_r():
    """Sec. 4.4, Fig. 6: a 3R planar arm, L = 1, at q = [2 pi/3, 7 pi/6, 0]."""
    robot = planar(3, 1.0)
    q = np.array([2 * np.pi / 3, 7 * np.pi / 6, 0.0])
    return robot, q


def test_three_r_jacobian_and_null_space_are_eqs_45_46():
    robot, q = three_r()
    kin = robot.forward(q)
    J = kin.jacobians[2, :2, :]
    r3 = math.sqrt(3)
    np.testing.assert_allclose(J, [[-r3 / 2 + 1, 1, 0.5], [-0.5 + r3, r3, r3 / 2]], atol=1e-12)  # eq. (45)
    B = Resolver(3)(J).B
    v = np.array([0.0, -1.0, 2.0]) / math.sqrt(5)  # eq. (46)
    np.testing.assert_allclose(B, np.outer(v, v), atol=1e-12)


def blocking_setup(direction_angle: float, transversality_tol: float = 0.01):
    """Constraint 1 of Fig. 6 on p1 with gradient [-sqrt(2)/2, 0, 0] (eq. 47), reference velocity at the
    given angle; returns sigma history and infos."""
    robot, q = three_r()
    kin = robot.forward(q)
    n = np.array([math.cos(np.radians(75)), math.sin(np.radians(75))])  # n^T dp1/dq1 = -sqrt(2)/2
    normal = np.array([n[0], n[1], 0.0])
    plane = HalfSpace(["p1"], normal, float(normal @ kin.points[0]), names=["c1"])
    cset = ConstraintSet(robot, [plane], default_K=0.01)
    ev = cset.evaluate(kin)
    np.testing.assert_allclose(ev.grad[0], [-math.sqrt(2) / 2, 0, 0], atol=1e-12)  # eq. (47)
    sup = SlidingModeSupervisor(cset.K, 3, params(alpha_ar=100.0, transversality_tol=transversality_tol))
    resolve = Resolver(3)
    pdot = 0.2 * np.array([math.cos(direction_angle), math.sin(direction_angle)])
    sig, infos = [], []
    for _ in range(400):
        kin = robot.forward(q)
        ev = cset.evaluate(kin)
        res = resolve(kin.jacobians[2, :2, :])
        qdot = sup.step(ev.sigma, ev.grad, ev.dsdt, res.B, res.pinv @ pdot)
        sig.append(ev.sigma[0])
        infos.append(sup.info)
        q = q + TS * qdot
    return np.array(sig), infos, sup


@pytest.mark.parametrize("angle", [np.pi / 3 - 0.4, 4 * np.pi / 3 + 0.4, 0.0])
def test_three_r_blocks_outside_the_interval_of_eq_49(angle):
    """eq. (49): a reference velocity outside [pi/3, 4 pi/3] drives the non-transversal constraint out:
    the supervisor reports it unsupervised, then blocking, and stops the arm at the chattering bound."""
    sig, infos, sup = blocking_setup(angle)
    assert any(i.unsupervised.size for i in infos)
    assert any(i.blocked == "non-transversal" for i in infos)
    assert sig.max() <= sup.chattering_bound[0] + np.diff(sig).max()  # stopped one sample past it at most
    assert infos[-1].time_scale == 0.0


def test_three_r_nearly_non_transversal_is_blocked_by_auto_regulation():
    """With a tiny transversality threshold the constraint counts as supervised once the arm leaves the exact
    configuration, but grad^T B is so small that no amplitude holds it: f_AR self-regulates to zero
    (Sec. 4.4) and blocking stops the task."""
    sig, infos, sup = blocking_setup(0.0, transversality_tol=1e-6)
    assert min(i.f_ar for i in infos) < 1e-3
    assert any(i.blocked == "repeated" for i in infos)
    assert sig.max() < 10 * sup.chattering_bound[0]


@pytest.mark.parametrize("angle", [np.pi / 3 + 0.4, np.pi / 2, 4 * np.pi / 3 - 0.4])
def test_three_r_moves_freely_inside_the_interval_of_eq_49(angle):
    sig, infos, _ = blocking_setup(angle)
    assert not any(i.blocked for i in infos)
    assert sig.max() <= 1e-9


def test_repeated_unfulfilment_stops_the_task_and_keeps_the_constraint_bounded():
    """Sec. 4.4: u_plus far too small, no auto-regulation: the limit is repeatedly violated, blocking stops
    the task, and the violation stays bounded. With blocking pushed beyond the run, it keeps growing."""
    limit = JointRange(["q1"], 0.0, 1.0)
    cmd = [2.0, 0.0, 0.0]
    sig_b, _, infos, _ = joint_space_run(cmd, [limit], [0.9, 0, 0], 4000, u_plus=0.2, block_time=0.05)
    assert any(i.blocked == "repeated" for i in infos)
    assert all(i.time_scale == 0.0 for i in infos if i.blocked)
    sig_free, _, _, _ = joint_space_run(cmd, [limit], [0.9, 0, 0], 4000, u_plus=0.2, block_time=100.0)
    assert sig_free[:, 0].max() > 3 * sig_b[:, 0].max()


def test_the_guard_stops_the_task_while_a_constraint_is_beyond_its_bound():
    """block_violation (beyond the paper): u_plus far too small, repeated blocking out of reach (block_time
    100 s). Without the guard the limit is overrun by far more than (51); with it, sigma exceeds (51) only at
    samples reported as blocked (the command dropped, q_dot = b_SM), and the task runs again once sigma is
    back."""
    limit = JointRange(["q1"], 0.0, 1.0)
    cmd, u_plus = [2.0, 0.0, 0.0], 0.2
    bound = TS * ALPHA * K * u_plus  # eq. (51)
    sig, _, infos, _ = joint_space_run(cmd, [limit], [0.9, 0, 0], 4000, u_plus=u_plus, block_time=100.0,
                                       block_violation=1.0)
    over = sig[:, 0] > bound
    assert over.any() and all(infos[k].blocked == "violation" for k in np.flatnonzero(over))
    assert sig[:, 0].max() < 2 * bound  # one sample of overshoot at most
    resumed = [i.time_scale for i in infos[np.flatnonzero(over)[0]:]]
    assert 0.0 in resumed and max(resumed) > 0.0  # stopped, then running again
    sig_free, _, _, _ = joint_space_run(cmd, [limit], [0.9, 0, 0], 4000, u_plus=u_plus, block_time=100.0)
    assert sig_free[:, 0].max() > 10 * bound
    with pytest.raises(ValueError, match="block_violation"):
        params(block_violation=0.0)


# ---------------------------------------------------------------------------------------------- auto-regulation
def test_auto_regulation_slows_the_task_until_the_constraint_holds():
    """Sec. 4.3: too small an amplitude, auto-regulation on: f_AR drops below 1 and the violation stays far
    smaller than without it."""
    limit = JointRange(["q1"], 0.0, 1.0)
    cmd = [3.0, 0.0, 0.0]
    sig_ar, _, infos, _ = joint_space_run(cmd, [limit], [0.8, 0, 0], 4000, u_plus=0.5, alpha_ar=100.0,
                                          block_time=100.0)
    f = np.array([i.f_ar for i in infos])
    assert f.min() < 0.5
    sig_no, _, _, _ = joint_space_run(cmd, [limit], [0.8, 0, 0], 4000, u_plus=0.5, block_time=100.0)
    assert sig_ar[:, 0].max() < 0.1 * sig_no[:, 0].max()
    # Fig. 5: u_AR = 0 exactly when a constraint is unfulfilled twice in a row
    act = np.array([i.active[0] for i in infos])
    rep = act[1:] & act[:-1]
    df = np.diff(f)
    assert np.all(df[1:][rep[:-1]] <= 0) and np.all(df[1:][~rep[:-1]] >= 0)


def test_auto_regulation_stays_at_one_when_nothing_is_active():
    limit = JointRange(["q1"], 0.0, 1.0)
    _, _, infos, _ = joint_space_run([0.1, 0, 0], [limit], [0.0, 0, 0], 200, alpha_ar=100.0)
    assert all(i.f_ar == 1.0 for i in infos)


# ---------------------------------------------------------------------------------------------- b_SM filter
def test_filter_is_the_euler_discretisation_of_eq_40():
    limit = JointRange(["q1"], 0.0, 1.0)
    robot = planar(3, 1.0)
    cset = ConstraintSet(robot, [limit], default_K=K)
    sup = SlidingModeSupervisor(cset.K, 3, params())
    q = np.array([0.99, 0, 0])
    eye = np.eye(3)
    for _ in range(30):
        ev = cset.evaluate(robot.forward(q))
        b = sup.b_sm.copy()
        qdot = sup.step(ev.sigma, ev.grad, ev.dsdt, eye, np.array([1.0, 0, 0]))
        np.testing.assert_allclose(sup.b_sm, b + TS * ALPHA * (sup.info.u - b))
        assert np.linalg.norm(sup.info.u) in (0.0, pytest.approx(1.0))  # ||u_SM|| = u_plus, (v)
        q = q + TS * qdot


# ---------------------------------------------------------------------------------------------- initial state
def test_initial_state_outside_is_refused_by_default():
    limit = JointRange(["q1"], 0.0, 1.0, names=["lim"])
    with pytest.raises(InitialStateError, match="outside the allowed set"):
        joint_space_run([0.0, 0, 0], [limit], [1.2, 0, 0], 2)


def test_initial_state_outside_is_driven_in_with_reach():
    """Footnote 4: from outside, the switching law drives the state into Phi in finite time."""
    limit = JointRange(["q1"], 0.0, 1.0)
    sig, _, infos, _ = joint_space_run([0.0, 0, 0], [limit], [1.1, 0, 0], 6000, initial="reach")
    assert infos[0].reaching
    first_in = int(np.argmax(sig[:, 0] <= TS * ALPHA * K))
    assert 0 < first_in < 6000 and not infos[-1].reaching
    assert sig[first_in:, 0].max() <= TS * ALPHA * K
    assert not any(i.blocked for i in infos)


# ---------------------------------------------------------------------------------------------- bad input
def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="u_plus"):
        params(u_plus=0.0)
    with pytest.raises(ValueError, match="alpha"):
        params(alpha=-1.0)
    with pytest.raises(ValueError, match="Ts"):
        params(Ts=float("nan"))
    with pytest.raises(ValueError, match="unknown law 'lsq'"):
        params(law="lsq")
    with pytest.raises(ValueError, match="K of constraint 1"):
        SlidingModeSupervisor([0.1, 0.0], 3, params())


def test_ts_alpha_too_large_for_the_filter():
    with pytest.raises(ValueError, match=r"Ts \* alpha = .* >= 1"):
        params(Ts=0.02, alpha=100.0)
    with pytest.raises(ValueError, match=r"Ts \* alpha_ar"):
        params(alpha_ar=5000.0)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        params(Ts=0.005, alpha=100.0)
    assert any("pi / 10" in str(x.message) for x in w)


def test_bad_step_inputs_are_named():
    sup = SlidingModeSupervisor([0.1, 0.1], 3, params())
    s, g, d, B, c = np.zeros(2) - 1, np.zeros((2, 3)), np.zeros(2), np.eye(3), np.zeros(3)
    with pytest.raises(ValueError, match=r"qdot_cmd must have shape \(3,\)"):
        sup.step(s, g, d, B, np.zeros(4))
    with pytest.raises(ValueError, match=r"grad must have shape \(2, 3\)"):
        sup.step(s, np.zeros((3, 3)), d, B, c)
    with pytest.raises(ValueError, match="qdot_cmd has non-finite"):
        sup.step(s, np.ones((2, 3)), d, B, np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="sigma has non-finite"):
        sup.step(np.array([np.inf, -1.0]), g, d, B, c)


# ---------------------------------------------------------------------------------------------- moving constraints
def moving_obstacle_run(use_dsdt: bool):
    """Sec. 4.6: a keep-out sphere moves at 0.3 m/s into p2 of a planar 3R arm that holds its end point still.
    The supervisor must keep p2 out, using d sigma/dt in phi (eq. 39) and in L_f phi."""
    from smgym.constraints import Motion, outside_sphere

    robot = planar(3, 1.0)
    q = np.array([0.3, 0.9, 0.9])
    kin = robot.forward(q)
    p2 = kin.points[1]
    start = p2 + np.array([0.5, 0.2, 0.0])
    direction = (p2 - start) / np.linalg.norm(p2 - start)
    ball = outside_sphere(["p2"], start, 0.3, names=["ball"], motion=Motion(velocity=0.3 * direction))
    cset = ConstraintSet(robot, [ball], default_K=K)
    sup = SlidingModeSupervisor(cset.K, 3, params(u_plus=2.0, alpha_ar=100.0))
    resolve = Resolver(3)
    sig = []
    for k in range(4000):
        kin = robot.forward(q)
        ev = cset.evaluate(kin, k * TS)
        res = resolve(kin.jacobians[2, :2, :])
        dsdt = ev.dsdt if use_dsdt else np.zeros_like(ev.dsdt)
        qdot = sup.step(ev.sigma, ev.grad, dsdt, res.B, np.zeros(3))
        sig.append(ev.sigma[0])
        q = q + TS * qdot
    return np.array(sig), sup


def test_a_moving_obstacle_is_kept_out_thanks_to_its_time_derivative():
    sig, sup = moving_obstacle_run(use_dsdt=True)
    assert sig[0] < -0.5 and sig.max() <= sup.chattering_bound[0]
    assert sig[-1] > -0.05  # the ball did reach p2 and pushed it along
    sig_blind, _ = moving_obstacle_run(use_dsdt=False)
    assert sig_blind.max() > 2 * sup.chattering_bound[0]  # without d sigma/dt the supervisor reacts late
