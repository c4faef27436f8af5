"""Tests for smgym.constraints: values against the paper's formulas, gradients and time derivatives against finite
differences, and ConstraintSet's merging, ordering, K defaults and input checks.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from smgym.constraints import (
    Constraint,
    ConstraintSet,
    HalfSpace,
    JointRange,
    Motion,
    Sphere,
    inside_circle,
    inside_sphere,
    outside_circle,
    outside_sphere,
)
from smgym.robots import planar, puma560

SETTINGS = settings(max_examples=40, deadline=None)
angles6 = hnp.arrays(np.float64, 6, elements=st.floats(-np.pi, np.pi))
angles5 = hnp.arrays(np.float64, 5, elements=st.floats(-np.pi, np.pi))
vec3 = hnp.arrays(np.float64, 3, elements=st.floats(-1.0, 1.0))
seeds = st.integers(min_value=0, max_value=2**32 - 1)

ARM6 = planar(6, 1.0)
PUMA = puma560(wrist_to_flange=0.056, tool_length=0.094)
PUMA_POINTS = ["p1", "p2", "p3", "p4", "p5", "p6"]


def evaluate(robot, constraints, q, t=0.0, **kw):
    cs = ConstraintSet(robot, constraints, **kw)
    return cs, cs.evaluate(robot.forward(q), t)


def fd_grad(cs, robot, q, t=0.0, h=1e-6):
    cols = []
    for e in np.eye(robot.n):
        plus = cs.evaluate(robot.forward(q + h * e), t).sigma
        minus = cs.evaluate(robot.forward(q - h * e), t).sigma
        cols.append((plus - minus) / (2 * h))
    return np.stack(cols, axis=1)


def fd_time(cs, kin, t, h=1e-6):
    return (cs.evaluate(kin, t + h).sigma - cs.evaluate(kin, t - h).sigma) / (2 * h)


# ---------------------------------------------------------------------------- values against the paper
@SETTINGS
@given(q=angles6, xc=st.floats(-0.5, 0.5), yc=st.floats(-0.5, 0.5), Rc=st.floats(0.5, 4.0))
def test_inside_circle_is_eq55(q, xc, yc, Rc):
    names = [f"p{i}" for i in range(1, 7)]
    cs, ev = evaluate(ARM6, [inside_circle(names, (xc, yc, 0.0), Rc)], q)
    p = ARM6.forward(q).points
    expected = -1.0 + np.hypot(p[:, 0] - xc, p[:, 1] - yc) / Rc  # eq. (55)
    np.testing.assert_allclose(ev.sigma, expected, atol=1e-12)
    assert cs.names == tuple(f"inside_circle[{n}]" for n in names)


@SETTINGS
@given(q=angles6, xc=st.floats(-0.5, 0.5), yc=st.floats(-0.5, 0.5), R3=st.floats(0.5, 3.0))
def test_outside_circle_is_eq56(q, xc, yc, R3):
    _, ev = evaluate(ARM6, [outside_circle(["p3"], (xc, yc, 0.0), R3)], q)
    p3 = ARM6.forward(q).points[2]
    np.testing.assert_allclose(ev.sigma, [1.0 - np.hypot(p3[0] - xc, p3[1] - yc) / R3], atol=1e-12)  # eq. (56)


@SETTINGS
@given(q=angles6, q2max=st.floats(0.2, 2.0), q3max=st.floats(0.2, 2.0))
def test_joint_range_is_eq57_eq58(q, q2max, q3max):
    cons = [JointRange(["q2"], 0.0, q2max), JointRange(["q3"], 0.0, q3max)]
    _, ev = evaluate(ARM6, cons, q)
    np.testing.assert_allclose(ev.sigma, [-1 + abs(q[1]) / q2max, -1 + abs(q[2]) / q3max], atol=1e-12)


@SETTINGS
@given(q=angles5)
def test_half_spaces_are_eq60_to_62_with_paper_values(q):
    ya, yb, xc = 0.05, -0.32, 0.645  # Sec. 6.3.3 xvi)
    cons = [
        HalfSpace(PUMA_POINTS, (0, 1, 0), ya, names=[f"a{i}" for i in range(1, 7)]),  # eq. (60)
        HalfSpace(PUMA_POINTS, (0, -1, 0), -yb, names=[f"b{i}" for i in range(1, 7)]),  # eq. (61)
        HalfSpace(PUMA_POINTS, (1, 0, 0), xc, names=[f"c{i}" for i in range(1, 7)]),  # eq. (62)
    ]
    cs, ev = evaluate(PUMA, cons, q)
    p = PUMA.forward(q).points
    np.testing.assert_allclose(ev.sigma[:6], p[:, 1] - ya, atol=1e-12)
    np.testing.assert_allclose(ev.sigma[6:12], -(p[:, 1] - yb), atol=1e-12)
    np.testing.assert_allclose(ev.sigma[12:], p[:, 0] - xc, atol=1e-12)
    assert cs.names[:2] == ("a1", "a2") and cs.names[-1] == "c6"


@SETTINGS
@given(q=angles5)
def test_joint_range_from_range_is_eq63_with_paper_values(q):
    q_mid = np.array([0, np.pi / 2, -np.pi / 2, np.pi / 6, 0])  # Sec. 6.3.3 xvii)
    dq_max = np.array([5.55, 4.643, 4.957, 4.887, 3.491])
    joints = [f"q{i}" for i in range(1, 6)]
    _, ev = evaluate(PUMA, [JointRange.from_range(joints, q_mid, dq_max)], q)
    q_norm = (q - q_mid) / (dq_max / 2)
    np.testing.assert_allclose(ev.sigma, -1 + np.abs(q_norm), atol=1e-12)  # eq. (63)


@SETTINGS
@given(q=angles5, lo=hnp.arrays(np.float64, 5, elements=st.floats(-3, 0)), width=st.floats(0.1, 3))
def test_joint_range_from_limits_is_zero_at_both_limits(q, lo, width):
    hi = lo + width
    joints = list(PUMA.joint_names)
    cs, ev = evaluate(PUMA, [JointRange.from_limits(joints, lo, hi)], q)
    np.testing.assert_allclose(ev.sigma, np.abs(q - (lo + hi) / 2) / (width / 2) - 1, atol=1e-12)
    for edge in (lo, hi):
        np.testing.assert_allclose(cs.evaluate(PUMA.forward(edge)).sigma, 0.0, atol=1e-12)


@SETTINGS
@given(q=angles5, c=vec3, R=st.floats(0.05, 1.0))
def test_spheres_use_full_3d_distance(q, c, R):
    cons = [inside_sphere(PUMA_POINTS, c, R), outside_sphere(PUMA_POINTS, c, R)]
    _, ev = evaluate(PUMA, cons, q)
    dist = np.linalg.norm(PUMA.forward(q).points - c, axis=1)
    np.testing.assert_allclose(ev.sigma[:6], dist / R - 1, atol=1e-12)
    np.testing.assert_allclose(ev.sigma[6:], 1 - dist / R, atol=1e-12)


@SETTINGS
@given(q=angles5, c=vec3, R=st.floats(0.05, 1.0))
def test_circle_ignores_the_axial_coordinate(q, c, R):
    cons = [inside_circle(PUMA_POINTS, c, R), outside_circle(PUMA_POINTS, c, R)]
    cs, ev = evaluate(PUMA, cons, q)
    p = PUMA.forward(q).points
    radial = np.hypot(p[:, 0] - c[0], p[:, 1] - c[1])  # the z coordinate plays no part
    np.testing.assert_allclose(ev.sigma[:6], radial / R - 1, atol=1e-12)
    np.testing.assert_allclose(ev.sigma[6:], 1 - radial / R, atol=1e-12)
    # moving the centre along the axis changes nothing
    shifted = [inside_circle(PUMA_POINTS, c + (0, 0, 5.0), R), outside_circle(PUMA_POINTS, c - (0, 0, 3.0), R)]
    _, ev2 = evaluate(PUMA, shifted, q)
    np.testing.assert_allclose(ev2.sigma, ev.sigma, atol=1e-12)


@SETTINGS
@given(q=angles5, c=vec3, axis=vec3, R=st.floats(0.05, 1.0))
def test_circle_with_oblique_axis_is_a_cylinder_about_that_axis(q, c, axis, R):
    if np.linalg.norm(axis) < 0.1:
        axis = np.array([0.3, -0.2, 0.9])
    _, ev = evaluate(PUMA, [inside_circle(PUMA_POINTS, c, R, axis=axis)], q)
    p = PUMA.forward(q).points
    u = axis / np.linalg.norm(axis)
    line_distance = np.linalg.norm(np.cross(p - c, u), axis=1)  # distance to the line c + s u
    np.testing.assert_allclose(ev.sigma, line_distance / R - 1, atol=1e-12)


@SETTINGS
@given(q=angles5, normal=vec3, offset=st.floats(-1, 1))
def test_half_space_is_signed_distance_with_normalised_normal(q, normal, offset):
    if np.linalg.norm(normal) < 0.1:
        normal = np.array([0.2, 0.7, -0.4])
    _, ev = evaluate(PUMA, [HalfSpace(PUMA_POINTS, normal, offset)], q)
    p = PUMA.forward(q).points
    # the half-space normal . p <= offset; sigma is the signed distance of p to its plane
    nrm = np.linalg.norm(normal)
    np.testing.assert_allclose(ev.sigma, (p @ normal - offset) / nrm, atol=1e-12)
    scaled = HalfSpace(PUMA_POINTS, 3.0 * normal, 3.0 * offset)  # same half-space, same sigma
    np.testing.assert_allclose(evaluate(PUMA, [scaled], q)[1].sigma, ev.sigma, atol=1e-12)


def test_planar_centre_is_the_xy_plane_centre():
    q = np.array([0.3, -0.4, 0.9, 0.2, -0.5, 1.0])
    p3 = ARM6.forward(q).points[2]
    _, ev = evaluate(ARM6, [inside_circle(["p3"], (0.2, -0.1), 2.0), outside_sphere(["p3"], (0.2, -0.1), 1.5)], q)
    r = np.hypot(p3[0] - 0.2, p3[1] + 0.1)  # a planar (x, y) centre has z = 0; the arm lies in z = 0 too
    np.testing.assert_allclose(ev.sigma, [r / 2.0 - 1, 1 - r / 1.5], atol=1e-12)


def test_point_targets_may_be_indices():
    q = np.array([0.3, -0.4, 0.9, 0.2, -0.5, 1.0])
    by_name = evaluate(ARM6, [inside_circle(["p4"], (0, 0, 0), 2.5)], q)[1]
    by_index = evaluate(ARM6, [inside_circle([3], (0, 0, 0), 2.5)], q)[1]
    np.testing.assert_array_equal(by_index.sigma, by_name.sigma)
    np.testing.assert_array_equal(by_index.grad, by_name.grad)


# ---------------------------------------------------------------------------- gradients against finite differences
def _every_kind(center, R):
    return [
        inside_circle(["p2", "p4", "p6"], center, 2.5),
        outside_circle(["p3"], center, R),
        inside_sphere(["p5"], center, 3.0),
        outside_sphere(["p1"], (0.5, -0.5, 0.2), 0.4),
        HalfSpace(["p6", "p3"], (0.3, -1.0, 0.2), 0.7),
        JointRange(["q2", "q5"], (0.1, -0.2), (1.1, 0.9)),
    ]


@SETTINGS
@given(q=angles6, center=hnp.arrays(np.float64, 3, elements=st.floats(-0.3, 0.3)), R=st.floats(0.5, 2.0))
def test_gradients_match_finite_differences(q, center, R):
    mid = np.array([0.1, -0.2])
    q = q.copy()
    for j, m in zip((1, 4), mid):  # keep the joint-range kink |q - mid| = 0 out of the difference stencil
        if abs(q[j] - m) < 1e-3:
            q[j] = m + 0.1
    cs = ConstraintSet(ARM6, _every_kind(center, R))
    kin = ARM6.forward(q)
    # the gradient is undefined at the centre (|d| = 0): leave such rows out
    radial = np.linalg.norm((kin.points - center)[:, :2], axis=1)
    spatial = np.linalg.norm(kin.points - center, axis=1)
    keep = np.r_[radial[[1, 3, 5, 2]] > 1e-3, spatial[4] > 1e-3, np.ones(5, bool)]
    assert keep.shape == (cs.size,)
    np.testing.assert_allclose(cs.evaluate(kin).grad[keep], fd_grad(cs, ARM6, q)[keep], atol=1e-6)


@SETTINGS
@given(q=angles5, c=vec3, axis=vec3)
def test_gradients_match_finite_differences_on_a_spatial_arm(q, c, axis):
    if np.linalg.norm(axis) < 0.1:
        axis = np.array([0.0, 0.0, 1.0])
    # keep the joint-range kink |q - mid| = 0 (mid = 0.05 for every joint) out of the difference stencil
    q = np.where(np.abs(q - 0.05) < 1e-3, 0.15, q)
    cons = [
        inside_sphere(PUMA_POINTS, c, 1.5),
        outside_circle(PUMA_POINTS, c, 0.3, axis=axis),
        HalfSpace(PUMA_POINTS, axis, 0.1),
        JointRange.from_limits(list(PUMA.joint_names), -np.full(5, 3.5), np.full(5, 3.6)),
    ]
    cs = ConstraintSet(PUMA, cons)
    kin = PUMA.forward(q)
    u = axis / np.linalg.norm(axis)
    radial = np.linalg.norm(np.cross(kin.points - c, u), axis=1)
    dist = np.linalg.norm(kin.points - c, axis=1)
    keep = np.r_[dist > 1e-3, radial > 1e-3, np.ones(6 + 5, bool)]
    fd = fd_grad(cs, PUMA, q)
    np.testing.assert_allclose(cs.evaluate(kin).grad[keep], fd[keep], atol=1e-6)


def test_joint_range_gradient_is_sign_over_half_range_in_its_own_column():
    _, ev = evaluate(ARM6, [JointRange(["q3", "q1"], 0.2, 0.5)], np.array([1.0, 0, -0.3, 0, 0, 0]))
    expected = np.zeros((2, 6))
    expected[0, 2] = -1 / 0.5  # q3 = -0.3 < mid
    expected[1, 0] = 1 / 0.5  # q1 = 1.0 > mid
    np.testing.assert_array_equal(ev.grad, expected)


def test_static_constraints_have_zero_time_derivative():
    _, ev = evaluate(ARM6, _every_kind(np.zeros(3), 1.0), np.linspace(-1, 1, 6), t=3.7)
    np.testing.assert_array_equal(ev.dsdt, 0.0)


# ---------------------------------------------------------------------------- moving constraints (Sec. 4.6)
motion_vec = hnp.arrays(np.float64, 3, elements=st.floats(-0.5, 0.5))


@SETTINGS
@given(v=motion_vec, A=motion_vec, w=st.floats(-5, 5), phi=st.floats(-np.pi, np.pi), t=st.floats(0, 5))
def test_motion_starts_at_zero_and_velocity_is_derivative(v, A, w, phi, t):
    m = Motion(velocity=v, amplitude=A, omega=w, phase=phi)
    d0, _ = m.at(0.0)
    np.testing.assert_allclose(d0, 0.0, atol=1e-15)
    d, vel = m.at(t)
    np.testing.assert_allclose(d[0], v * t + A * (np.sin(w * t + phi) - np.sin(phi)), atol=1e-12)
    h = 1e-6
    fd = (m.at(t + h)[0] - m.at(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(vel, fd, atol=1e-7)


@SETTINGS
@given(
    q=angles5,
    v=motion_vec,
    A=motion_vec,
    w=st.floats(-5, 5),
    phi=st.floats(-np.pi, np.pi),
    t=st.floats(0, 3),
    c=vec3,
)
def test_moving_constraints_dsdt_matches_finite_difference_in_t(q, v, A, w, phi, t, c):
    def mot(k):
        return Motion(velocity=v, amplitude=A, omega=w, phase=phi, count=k)

    cons = [
        HalfSpace(PUMA_POINTS, (0.2, 1.0, -0.3), 0.05, motion=mot(6), names=[f"h{i}" for i in range(6)]),
        inside_sphere(PUMA_POINTS, c, 2.0, motion=mot(6), names=[f"s{i}" for i in range(6)]),
        outside_circle(PUMA_POINTS, c, 0.2, axis=(0.1, 0.2, 1.0), motion=mot(6), names=[f"c{i}" for i in range(6)]),
        HalfSpace(["p6"], (1, 0, 0), 0.6, names=["static"]),  # merged with the moving half-spaces
    ]
    cs = ConstraintSet(PUMA, cons)
    kin = PUMA.forward(q)
    ev = cs.evaluate(kin, t)
    fd = fd_time(cs, kin, t)
    # d sigma / dt is undefined where a point sits on the (moving) centre: leave such rows out
    centre = c + mot(1).at(t)[0][0]
    u = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0])
    spatial = np.linalg.norm(kin.points - centre, axis=1)
    radial = np.linalg.norm(np.cross(kin.points - centre, u), axis=1)
    keep = np.r_[np.ones(7, bool), spatial > 1e-3, radial > 1e-3]
    assert cs.names[7] == "s0" and cs.names[13] == "c0"
    np.testing.assert_allclose(ev.dsdt[keep], fd[keep], atol=1e-6)
    assert ev.dsdt[cs.index("static")] == 0.0
    # d(0) = 0: at t = 0 the moving geometry sits where it was placed
    static = [
        HalfSpace(PUMA_POINTS, (0.2, 1.0, -0.3), 0.05, names=[f"h{i}" for i in range(6)]),
        inside_sphere(PUMA_POINTS, c, 2.0),
        outside_circle(PUMA_POINTS, c, 0.2, axis=(0.1, 0.2, 1.0)),
        HalfSpace(["p6"], (1, 0, 0), 0.6, names=["static"]),
    ]
    np.testing.assert_allclose(cs.evaluate(kin, 0.0).sigma, ConstraintSet(PUMA, static).evaluate(kin).sigma, atol=1e-12)


@SETTINGS
@given(q=angles5, t=st.floats(0, 4), v=motion_vec)
def test_moving_half_space_is_the_translated_plane(q, t, v):
    n = np.array([0.0, 1.0, 0.0])
    _, ev = evaluate(PUMA, [HalfSpace(["p6"], n, 0.05, motion=Motion(velocity=v))], q, t=t)
    p6 = PUMA.forward(q).points[5]
    np.testing.assert_allclose(ev.sigma, [p6[1] - (0.05 + v[1] * t)], atol=1e-12)
    np.testing.assert_allclose(ev.dsdt, [-v[1]], atol=1e-12)


def test_per_row_motion_parameters():
    m = Motion(
        velocity=[[1, 0, 0], [0, 2, 0]], amplitude=[[0, 0, 1], [0, 0, 0]], omega=[2.0, 0.0], phase=[0.5, 0.0], count=2
    )
    cs = ConstraintSet(ARM6, [inside_sphere(["p1", "p2"], (0, 0, 0), 3.0, motion=m)])
    kin = ARM6.forward(np.zeros(6))
    t = 0.8
    expected = [
        np.linalg.norm(kin.points[0] - (t, 0, np.sin(2 * t + 0.5) - np.sin(0.5))) / 3 - 1,
        np.linalg.norm(kin.points[1] - (0, 2 * t, 0)) / 3 - 1,
    ]
    np.testing.assert_allclose(cs.evaluate(kin, t).sigma, expected, atol=1e-12)
    np.testing.assert_allclose(cs.evaluate(kin, t).dsdt, fd_time(cs, kin, t), atol=1e-7)


def test_oscillation_without_frequency_is_static():
    m = Motion(amplitude=(1.0, 1.0, 1.0), omega=0.0, phase=0.3)
    assert not m.moving
    assert Motion(velocity=(0, 0, 1e-3)).moving
    assert Motion(amplitude=(0, 1, 0), omega=1.0).moving
    np.testing.assert_array_equal(m.at(2.0)[0], 0.0)


# ---------------------------------------------------------------------------- ConstraintSet
def test_set_merges_kinds_in_order_of_first_appearance_keeping_names_and_values():
    q = np.array([0.2, 0.9, -0.7, 0.4, 1.3, -0.2])
    cons = [
        HalfSpace(["p6"], (0, 1, 0), 1.0, names=["h1"]),
        JointRange(["q2"], 0.0, 1.12, names=["j2"]),
        inside_circle(["p4"], (0, 0, 0), 2.5, names=["c4"]),
        HalfSpace(["p3", "p5"], (1, 0, 0), 2.0, names=["h3", "h5"]),
        JointRange(["q3"], 0.0, 1.37, names=["j3"]),
        outside_circle(["p3"], (0, 0, 0), 2.0, names=["o3"]),
    ]
    cs, ev = evaluate(ARM6, cons, q)
    assert cs.names == ("h1", "h3", "h5", "j2", "j3", "c4", "o3")
    assert [g.kind for g in cs.groups] == ["half_space", "joint_range", "sphere"]
    assert len(cs) == cs.size == 7
    p = ARM6.forward(q).points
    expected = {
        "h1": p[5, 1] - 1.0,
        "h3": p[2, 0] - 2.0,
        "h5": p[4, 0] - 2.0,
        "j2": abs(q[1]) / 1.12 - 1,
        "j3": abs(q[2]) / 1.37 - 1,
        "c4": np.hypot(*p[3, :2]) / 2.5 - 1,
        "o3": 1 - np.hypot(*p[2, :2]) / 2.0,
    }
    for name, value in expected.items():
        assert ev.sigma[cs.index(name)] == pytest.approx(value, abs=1e-12)
    assert ev.grad.shape == (7, 6) and ev.dsdt.shape == (7,)
    assert "half_spacex3" in repr(cs)


def test_set_does_not_mutate_the_constraints_it_merges():
    a = HalfSpace(["p6"], (0, 1, 0), 1.0, names=["a"])
    b = HalfSpace(["p5"], (1, 0, 0), 2.0, names=["b"])
    ConstraintSet(ARM6, [a, b])
    assert a.names == ("a",) and len(a) == 1
    np.testing.assert_array_equal(a.normal, [[0, 1, 0]])
    cs_a = ConstraintSet(ARM6, [a])
    assert cs_a.names == ("a",)


def test_k_defaults_and_per_constraint_values():
    cons = [
        HalfSpace(["p6"], (0, 1, 0), 1.0, names=["h"]),
        JointRange(["q2", "q3"], 0.0, 1.0, names=["j2", "j3"], K=0.02),
        inside_circle(["p4", "p5"], (0, 0, 0), 2.5, names=["c4", "c5"], K=[0.3, 0.4]),
    ]
    assert ConstraintSet(ARM6, cons).K.tolist() == [0.1, 0.02, 0.02, 0.3, 0.4]  # default K = 0.1 s, Sec. 6.2.3 iv)
    assert ConstraintSet(ARM6, cons, default_K=0.5).K.tolist() == [0.5, 0.02, 0.02, 0.3, 0.4]


def test_empty_set_evaluates_to_empty_arrays():
    cs = ConstraintSet(ARM6, [])
    ev = cs.evaluate(ARM6.forward(np.zeros(6)))
    assert len(cs) == 0 and ev.sigma.shape == (0,) and ev.grad.shape == (0, 6) and ev.dsdt.shape == (0,)


def test_duplicate_names_rejected():
    with pytest.raises(ValueError, match=r"repeated: \['half_space\[p1\]'\]"):
        ConstraintSet(ARM6, [HalfSpace(["p1"], (0, 1, 0), 1), HalfSpace(["p1"], (1, 0, 0), 2)])
    with pytest.raises(ValueError, match=r"repeated: \['x'\]"):
        ConstraintSet(ARM6, [HalfSpace(["p1"], (0, 1, 0), 1, names=["x"]), JointRange(["q1"], 0, 1, names=["x"])])


@pytest.mark.parametrize("K", [0.0, -0.1, float("nan"), float("inf")])
def test_per_constraint_k_must_be_positive(K):
    with pytest.raises(ValueError, match="K of constraint 'h'"):
        HalfSpace(["p1"], (0, 1, 0), 1.0, names=["h"], K=K)
    with pytest.raises(ValueError, match="K of constraint 'j2'"):
        JointRange(["q1", "q2"], 0.0, 1.0, names=["j1", "j2"], K=[0.1, K])


@pytest.mark.parametrize("K", [0.0, -1.0])
def test_default_k_must_be_positive(K):
    with pytest.raises(ValueError, match="default K must be a positive"):
        ConstraintSet(ARM6, [], default_K=K)


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("maker", [inside_circle, outside_circle, inside_sphere, outside_sphere])
@pytest.mark.parametrize("radius", [0.0, -2.0])
def test_non_positive_radius_rejected(maker, radius):
    with pytest.raises(ValueError, match=rf"{maker.__name__} radius must be a positive finite number.*{radius}"):
        maker(["p1"], (0, 0, 0), radius)


def test_zero_normal_and_axis_rejected():
    with pytest.raises(ValueError, match=r"half-space normal must be non-zero, got \(0, 0, 0\)"):
        HalfSpace(["p1"], (0, 0, 0), 1.0)
    with pytest.raises(ValueError, match="inside_circle axis must be non-zero"):
        inside_circle(["p1"], (0, 0, 0), 1.0, axis=(0.0, 0.0, 0.0))


def test_non_positive_half_range_rejected():
    with pytest.raises(ValueError, match="joint half range must be a positive finite number.*0.0"):
        JointRange(["q1"], 0.0, 0.0)
    with pytest.raises(ValueError, match="joint half range.*-0.5"):
        JointRange.from_range(["q1"], 0.0, -1.0)
    with pytest.raises(ValueError, match="joint half range.*-0.5"):
        JointRange.from_limits(["q1"], 1.0, 0.0)


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown point 'tip'; planar6r has points \['p1', .*'p6'\]"):
        ConstraintSet(ARM6, [HalfSpace(["tip"], (0, 1, 0), 1.0)])
    with pytest.raises(ValueError, match=r"unknown joint 'q9'; planar6r has joints \['q1', .*'q6'\]"):
        ConstraintSet(ARM6, [JointRange(["q9"], 0.0, 1.0)])
    cs = ConstraintSet(ARM6, [HalfSpace(["p1"], (0, 1, 0), 1.0, names=["a"])])
    with pytest.raises(ValueError, match=r"unknown constraint 'b'; constraints are \['a'\]"):
        cs.index("b")


def test_shape_and_count_mismatches_rejected():
    with pytest.raises(ValueError, match=r"inside_sphere center must broadcast to shape \(1, 3\), got shape \(4,\)"):
        inside_sphere(["p1"], (0, 0, 0, 0), 1.0)
    with pytest.raises(ValueError, match=r"outside_circle center must broadcast to shape \(2, 3\), got shape \(3, 3\)"):
        outside_circle(["p1", "p2"], np.zeros((3, 3)), 1.0)
    with pytest.raises(ValueError, match="motion has 1 rows for 2 points"):
        HalfSpace(["p1", "p2"], (0, 1, 0), 1.0, motion=Motion(velocity=(1, 0, 0)))
    with pytest.raises(ValueError, match=r"half_space: 2 targets but 1 names \['a'\]"):
        HalfSpace(["p1", "p2"], (0, 1, 0), 1.0, names=["a"])
    with pytest.raises(ValueError, match="half-space offset must be finite"):
        HalfSpace(["p1"], (0, 1, 0), float("nan"))
    with pytest.raises(ValueError, match="motion velocity must broadcast"):
        Motion(velocity=[[1, 0, 0], [0, 1, 0]])


def test_sphere_kind_merges_spheres_and_circles():
    cons = [inside_sphere(["p1"], (0, 0, 0), 3.0), outside_circle(["p2"], (0, 0, 0), 1.0)]
    cs = ConstraintSet(ARM6, cons)
    assert len(cs.groups) == 1 and isinstance(cs.groups[0], Sphere)
    assert cs.names == ("inside_sphere[p1]", "outside_circle[p2]")


# ---------------------------------------------------------------------------- the compiled set
def _moving_mix():
    m = Motion(velocity=(0.1, -0.2, 0.05), amplitude=(0.0, 0.1, 0.2), omega=3.0, phase=0.4, count=2)
    return [
        HalfSpace(["p6", "p3"], (0.3, -1.0, 0.2), 0.7, motion=m),
        JointRange(["q2", "q5"], (0.1, -0.2), (1.1, 0.9)),
        inside_sphere(["p4"], (0.5, -0.5, 0.2), 3.0),
        outside_circle(["p2", "p5"], (0.2, 0.1, 0.0), 0.4, motion=m),
    ]


def test_each_kind_evaluated_alone_writes_its_rows_of_the_set():
    cs = ConstraintSet(PUMA, _moving_mix())
    kin = PUMA.forward(np.array([0.3, 1.2, -2.0, 0.4, -1.0]))
    ev = cs.evaluate(kin, 0.7)
    for g, s in zip(cs.groups, cs.slices):
        sigma, grad, dsdt = np.empty(len(g)), np.empty((len(g), PUMA.n)), np.zeros(len(g))
        g.evaluate(kin, 0.7, sigma, grad, dsdt)
        np.testing.assert_array_equal(sigma, ev.sigma[s])
        np.testing.assert_array_equal(grad, ev.grad[s])
        np.testing.assert_array_equal(dsdt, ev.dsdt[s])


class _Elbow(Constraint):
    """A kind outside the library that only implements evaluate: sigma = z of point p3 - 0.5 (PUMA)."""

    kind = "elbow"

    def evaluate(self, kin, t, sigma, grad, dsdt):
        sigma[:] = kin.points[2, 2] - 0.5
        grad[:] = kin.jacobians[2, 2]
        dsdt[:] = 0.25


def test_kinds_that_only_evaluate_are_evaluated_after_the_compiled_ones():
    q = np.array([0.3, 1.2, -2.0, 0.4, -1.0])
    cons = _moving_mix()
    cs = ConstraintSet(PUMA, cons[:2] + [_Elbow(["elbow"], None)] + cons[2:])
    ev = cs.evaluate(PUMA.forward(q), 0.7)
    ref = ConstraintSet(PUMA, cons).evaluate(PUMA.forward(q), 0.7)
    i = cs.index("elbow")
    kin = PUMA.forward(q)
    assert ev.sigma[i] == kin.points[2, 2] - 0.5 and ev.dsdt[i] == 0.25
    np.testing.assert_array_equal(ev.grad[i], kin.jacobians[2, 2])
    others = np.arange(cs.size) != i
    np.testing.assert_array_equal(ev.sigma[others], ref.sigma)
    np.testing.assert_array_equal(ev.grad[others], ref.grad)
    np.testing.assert_array_equal(ev.dsdt[others], ref.dsdt)

    class Nothing(Constraint):
        kind = "nothing"

    with pytest.raises(NotImplementedError, match="does not implement evaluate"):
        ConstraintSet(PUMA, [Nothing(["x"], None)]).evaluate(kin)


def test_evaluations_are_fresh_and_copied_or_pickled_sets_agree():
    cs = ConstraintSet(PUMA, _moving_mix())
    kin = PUMA.forward(np.array([0.3, 1.2, -2.0, 0.4, -1.0]))
    first = cs.evaluate(kin, 0.7)
    kept = [first.sigma.copy(), first.grad.copy(), first.dsdt.copy()]
    cs.evaluate(PUMA.forward(np.zeros(5)), 2.0)
    for a, b in zip((first.sigma, first.grad, first.dsdt), kept):
        np.testing.assert_array_equal(a, b)
    for other in (copy.deepcopy(cs), pickle.loads(pickle.dumps(cs))):
        ev = other.evaluate(kin, 0.7)
        cs.evaluate(PUMA.forward(np.ones(5)), 1.0)  # the original's scratch is not the copy's
        for a, b in zip((ev.sigma, ev.grad, ev.dsdt), kept):
            np.testing.assert_array_equal(a, b)
