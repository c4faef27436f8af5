"""Tests for smgym.robots: serial-chain kinematics and its builders (planar, DH, PUMA-560, URDF).

Every expected value comes from an independent source: the closed form of eq. (54), a hand-written standard-DH
product, a Rodrigues-formula product of the chain's own fixed transforms, central finite differences, the
values printed by Corke's Robotics Toolbox, or PyBullet's own URDF parser and kinematics.
"""

from __future__ import annotations

import copy
import os
import pickle

import numpy as np
import pybullet as pb
import pybullet_data
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from smgym.robots import (
    CORKE_PUMA560,
    DHRow,
    KinState,
    Point,
    SerialChain,
    Task,
    from_dh,
    from_urdf,
    planar,
    puma560,
)

SETTINGS = settings(max_examples=30, deadline=None)
DATA = pybullet_data.getDataPath()
IIWA_URDF = os.path.join(DATA, "kuka_iiwa", "model.urdf")
PANDA_URDF = os.path.join(DATA, "franka_panda", "panda.urdf")

seeds = st.integers(min_value=0, max_value=2**32 - 1)
angles = st.floats(min_value=-np.pi, max_value=np.pi, allow_nan=False)


# ---------------------------------------------------------------------------- independent helpers
def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha), written out element by element."""
    ct, st_, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st_ * ca, st_ * sa, a * ct],
            [st_, ct * ca, -ct * sa, a * st_],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_frames(rows, q, base=None) -> list[np.ndarray]:
    """DH frames 0..n (world) for rows of (d, a, alpha, theta) at joint positions q."""
    T = np.eye(4) if base is None else np.asarray(base, dtype=float)
    out = [T]
    for (d, a, alpha, theta), qk in zip(rows, q):
        T = T @ dh_matrix(theta + qk, d, a, alpha)
        out.append(T)
    return out


def rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    """4x4 rotation by ``angle`` about the (not necessarily unit) ``axis``."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K
    return T


def random_pose(rng: np.random.Generator, scale: float = 0.5) -> np.ndarray:
    """A random rigid transform (rotation from the QR of a Gaussian matrix, det +1)."""
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    T = np.eye(4)
    T[:3, :3] = Q
    T[:3, 3] = rng.uniform(-scale, scale, 3)
    return T


def random_chain(rng: np.random.Generator, n: int) -> SerialChain:
    """A chain with random fixed transforms, random (unnormalised, some anti-z) axes, a base, points on every link."""
    fixed = np.stack([random_pose(rng) for _ in range(n)])
    axes = rng.normal(size=(n, 3))
    axes[0] = (0.0, 0.0, -2.0)  # exercises the anti-parallel branch of the z alignment
    if n > 1:
        axes[1] = (0.0, 0.0, 0.5)
    points = [Point(f"a{k}", k, tuple(rng.uniform(-0.5, 0.5, 3))) for k in range(n + 1)]
    return SerialChain(fixed, axes, points, base=random_pose(rng))


def central_difference(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """d f / d q by central differences; f returns an array, the result has a trailing axis of len(q)."""
    cols = [(f(q + h * e) - f(q - h * e)) / (2.0 * h) for e in np.eye(q.shape[0])]
    return np.stack(cols, axis=-1)


# ---------------------------------------------------------------------------- planar chain, eq. (54)
@SETTINGS
@given(n=st.integers(1, 7), L=st.floats(0.1, 3.0), seed=seeds)
def test_planar_points_follow_closed_form_eq54(n, L, seed):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, n)
    kin = planar(n, L).forward(q)
    cum = np.cumsum(q)
    expected_x = L * np.cumsum(np.cos(cum))  # x_i = L sum_{j<=i} cos(q_1 + ... + q_j)
    expected_y = L * np.cumsum(np.sin(cum))
    np.testing.assert_allclose(kin.points[:, 0], expected_x, atol=1e-12)
    np.testing.assert_allclose(kin.points[:, 1], expected_y, atol=1e-12)
    np.testing.assert_allclose(kin.points[:, 2], 0.0, atol=1e-12)


@SETTINGS
@given(n=st.integers(1, 7), L=st.floats(0.1, 3.0), seed=seeds)
def test_planar_jacobian_is_derivative_of_eq54(n, L, seed):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, n)
    kin = planar(n, L).forward(q)
    cum = np.cumsum(q)
    J = np.zeros((n, 3, n))
    for i in range(n):  # d x_i / d q_k = -L sum_{j=k..i} sin(q_1..q_j), d y_i / d q_k = L sum cos(...), k <= i
        for k in range(i + 1):
            J[i, 0, k] = -L * np.sum(np.sin(cum[k : i + 1]))
            J[i, 1, k] = L * np.sum(np.cos(cum[k : i + 1]))
    np.testing.assert_allclose(kin.jacobians, J, atol=1e-12)


def test_planar_point_names_and_end_effector():
    ch = planar(6, 1.0)
    assert ch.point_names == ("p1", "p2", "p3", "p4", "p5", "p6")
    assert ch.n == 6
    kin = ch.forward(np.zeros(6))
    np.testing.assert_allclose(kin.points[ch.point_index("p6")], (6.0, 0.0, 0.0), atol=1e-12)


# ---------------------------------------------------------------------------- generic chain
@SETTINGS
@given(n=st.integers(1, 7), seed=seeds)
def test_point_jacobians_match_finite_differences(n, seed):
    rng = np.random.default_rng(seed)
    ch = random_chain(rng, n)
    q = rng.uniform(-np.pi, np.pi, n)
    fd = central_difference(lambda x: ch.forward(x).points, q)
    np.testing.assert_allclose(ch.forward(q).jacobians, fd, atol=1e-7)


@SETTINGS
@given(n=st.integers(1, 7), seed=seeds)
def test_forward_matches_product_of_fixed_transforms_and_axis_rotations(n, seed):
    """The builder's link frames are base F_1 R(a_1, q_1) ... F_k R(a_k, q_k) (Rodrigues about the raw axes)."""
    rng = np.random.default_rng(seed)
    ch = random_chain(rng, n)
    q = rng.uniform(-np.pi, np.pi, n)
    kin = ch.forward(q)
    T = ch.base.copy()
    frames = [T]
    for k in range(n):
        T = T @ ch.fixed[k] @ rodrigues(ch.axes[k], q[k])
        frames.append(T)
    np.testing.assert_allclose(ch.link_frames(kin), np.stack(frames[1:]), atol=1e-12)
    np.testing.assert_allclose(kin.frames[0], ch.base, atol=1e-15)
    for i, p in enumerate(ch.points):
        expected = frames[p.link] @ np.r_[p.offset, 1.0]
        np.testing.assert_allclose(kin.points[i], expected[:3], atol=1e-12)
    # frame k's z axis is joint k's axis (in world), and its origin is the builder frame's origin
    for k in range(n):
        world_axis = frames[k + 1][:3, :3] @ ch.axes[k]
        np.testing.assert_allclose(kin.frames[k + 1][:3, 2], world_axis, atol=1e-12)
        np.testing.assert_allclose(kin.frames[k + 1][:3, 3], frames[k + 1][:3, 3], atol=1e-12)


def test_points_on_the_base_do_not_move_and_have_zero_jacobian():
    rng = np.random.default_rng(7)
    ch = random_chain(rng, 4)
    i0 = ch.point_index("a0")
    p_ref = ch.base @ np.r_[ch.points[i0].offset, 1.0]
    for _ in range(5):
        kin = ch.forward(rng.uniform(-3, 3, 4))
        np.testing.assert_allclose(kin.points[i0], p_ref[:3], atol=1e-12)
        np.testing.assert_array_equal(kin.jacobians[i0], 0.0)


@SETTINGS
@given(n=st.integers(1, 6), seed=seeds)
def test_jacobian_at_matches_finite_differences_of_rigidly_attached_points(n, seed):
    rng = np.random.default_rng(seed)
    ch = random_chain(rng, n)
    q = rng.uniform(-np.pi, np.pi, n)
    link = int(rng.integers(0, n + 1))
    kin = ch.forward(q)
    world = rng.uniform(-1, 1, (4, 3))
    local = (np.linalg.inv(kin.frames[link]) @ np.c_[world, np.ones(4)].T).T  # fixed in that link's frame

    def positions(x):
        return (ch.forward(x).frames[link] @ local.T).T[:, :3]

    np.testing.assert_allclose(positions(q), world, atol=1e-12)
    np.testing.assert_allclose(kin.jacobian_at(link, world), central_difference(positions, q), atol=1e-7)


def test_jacobian_at_agrees_with_point_jacobians_and_accepts_one_point():
    ch = planar(4, 0.7)
    kin = ch.forward(np.array([0.3, -0.2, 1.1, 0.4]))
    for i, p in enumerate(ch.points):
        np.testing.assert_allclose(kin.jacobian_at(p.link, kin.points[i])[0], kin.jacobians[i], atol=1e-12)
    assert kin.jacobian_at(2, kin.points[1]).shape == (1, 3, 4)
    np.testing.assert_array_equal(kin.jacobian_at(0, np.ones((2, 3))), 0.0)


def test_batched_positions_agree_with_forward():
    rng = np.random.default_rng(5)
    ch = random_chain(rng, 4)
    Q = rng.uniform(-np.pi, np.pi, (3, 2, 4))
    frames, points = ch.positions(Q)
    assert frames.shape == (3, 2, 5, 4, 4) and points.shape == (3, 2, 5, 3)
    for idx in np.ndindex(3, 2):
        kin = ch.forward(Q[idx])
        np.testing.assert_allclose(frames[idx], kin.frames, atol=1e-12)
        np.testing.assert_allclose(points[idx], kin.points, atol=1e-12)
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\), got \(2, 3\)"):
        ch.positions(np.zeros((2, 3)))


@pytest.mark.parametrize("n", [8, 9, 12, 16])
def test_long_chains_agree_with_batched_positions_and_finite_differences(n):
    """Chains longer than the scenarios' need more prefix-product levels (and identity pads) in forward."""
    rng = np.random.default_rng(n)
    ch = random_chain(rng, n)
    q = rng.uniform(-np.pi, np.pi, n)
    kin = ch.forward(q)
    frames, points = ch.positions(q[None])
    np.testing.assert_allclose(kin.frames, frames[0], atol=1e-12)
    np.testing.assert_allclose(kin.points, points[0], atol=1e-12)
    fd = central_difference(lambda x: ch.forward(x).points, q)
    np.testing.assert_allclose(kin.jacobians, fd, atol=1e-7)


def test_forward_returns_fresh_arrays_that_later_calls_leave_alone():
    ch = random_chain(np.random.default_rng(2), 5)
    first = ch.forward(np.full(5, 0.3))
    kept = [a.copy() for a in (first.frames, first.points, first.jacobians)]
    second = ch.forward(np.full(5, -1.1))
    for a, b in zip((first.frames, first.points, first.jacobians), kept):
        np.testing.assert_array_equal(a, b)
    for a, b in zip((first.frames, first.points, first.jacobians), (second.frames, second.points, second.jacobians)):
        assert not np.shares_memory(a, b)


def test_copied_and_pickled_chains_compute_the_same_kinematics():
    """forward works in scratch views built per chain: copies and pickles rebuild theirs."""
    ch = random_chain(np.random.default_rng(4), 6)
    q = np.linspace(-1.0, 1.0, 6)
    expected = ch.forward(q)
    for other in (copy.deepcopy(ch), pickle.loads(pickle.dumps(ch))):
        kin = other.forward(q)
        for f in ("frames", "points", "jacobians"):
            np.testing.assert_array_equal(getattr(kin, f), getattr(expected, f))
        ch.forward(-q)  # the original's scratch is not the copy's
        np.testing.assert_array_equal(other.forward(q).jacobians, expected.jacobians)


def test_chain_without_points_has_empty_points_and_jacobians():
    ch = planar(3)
    kin = SerialChain(ch.fixed, ch.axes, []).forward(np.array([0.1, 0.2, 0.3]))
    assert kin.points.shape == (0, 3) and kin.jacobians.shape == (0, 3, 3)
    np.testing.assert_allclose(kin.frames, ch.forward(np.array([0.1, 0.2, 0.3])).frames, atol=1e-15)


def test_kinstate_shapes():
    ch = random_chain(np.random.default_rng(3), 5)
    kin = ch.forward(np.zeros(5))
    assert isinstance(kin, KinState)
    assert kin.frames.shape == (6, 4, 4)
    assert kin.points.shape == (6, 3)
    assert kin.jacobians.shape == (6, 3, 5)


def test_forward_accepts_integer_arrays():
    ch = planar(3)
    np.testing.assert_allclose(ch.forward(np.zeros(3, dtype=int)).points[:, 0], (1.0, 2.0, 3.0))


# ---------------------------------------------------------------------------- look-ups, Task, helpers
def test_point_along_and_link_end_on_planar_arm():
    ch = planar(3, 2.0)
    np.testing.assert_allclose(ch.link_end(2), (2.0, 0.0, 0.0))
    np.testing.assert_allclose(ch.link_end(3), (2.0, 0.0, 0.0))  # the tool for the last link
    mid = ch.point_along("mid2", 2, 0.5)
    ch2 = ch.with_points(list(ch.points) + [mid])
    assert ch2.point_names == ("p1", "p2", "p3", "mid2")
    q = np.array([0.4, -1.0, 0.3])
    kin = ch2.forward(q)
    # halfway along link 2: the midpoint of joint 2 (= p1) and joint 3 (= p2) by eq. (54)
    np.testing.assert_allclose(kin.points[3], 0.5 * (kin.points[0] + kin.points[1]), atol=1e-12)
    np.testing.assert_allclose(kin.points[:3], ch.forward(q).points, atol=1e-15)


def test_task_selects_point_coordinates_and_jacobian_rows():
    ch = random_chain(np.random.default_rng(11), 4)
    kin = ch.forward(np.array([0.1, 0.2, -0.3, 0.4]))
    task = Task.of(ch, "a3", ["z", "x"])
    assert task.m == 2
    assert task.point == ch.point_index("a3")
    np.testing.assert_array_equal(task.position(kin), kin.points[3, [2, 0]])
    np.testing.assert_array_equal(task.jacobian(kin), kin.jacobians[3][[2, 0], :])
    assert Task.of(ch, 2, [0, 1, 2]).axes == (0, 1, 2)


def test_joint_and_point_index_lookups():
    ch = planar(3)
    assert ch.joint_names == ("q1", "q2", "q3")
    assert ch.joint_index("q2") == 1
    assert ch.joint_index(2) == 2
    assert ch.point_index("p3") == 2
    assert ch.point_index(0) == 0


# ---------------------------------------------------------------------------- DH and PUMA-560
@SETTINGS
@given(n=st.integers(1, 6), seed=seeds)
def test_from_dh_matches_standard_dh_product(n, seed):
    rng = np.random.default_rng(seed)
    table = [
        (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi))
        for _ in range(n)
    ]
    base, tool = random_pose(rng), random_pose(rng)
    ch = from_dh([DHRow(d=d, a=a, alpha=al, theta=th) for d, a, al, th in table], base=base, tool=tool)
    q = rng.uniform(-np.pi, np.pi, n)
    kin = ch.forward(q)
    F = dh_frames(table, q, base)
    # default points: DH frame origins 1..n-1, then the tool origin
    for k in range(n - 1):
        np.testing.assert_allclose(kin.points[k], F[k + 1][:3, 3], atol=1e-12)
    np.testing.assert_allclose(kin.points[n - 1], (F[n] @ tool)[:3, 3], atol=1e-12)
    # chain frame k sits on joint k: DH frame k-1 turned by theta_k + q_k (dh.py docstring)
    for k in range(n):
        Rz = rodrigues((0.0, 0.0, 1.0), table[k][3] + q[k])
        np.testing.assert_allclose(kin.frames[k + 1], F[k] @ Rz, atol=1e-12)
    np.testing.assert_allclose(kin.frames[n] @ ch.tool, F[n] @ tool, atol=1e-12)


# Corke, Robotics Toolbox for MATLAB (and robotics-toolbox-python models.DH.Puma560), standard DH:
# d = [0, 0, 0.15005, 0.4318, 0, 0], a = [0, 0.4318, 0.0203, 0, 0, 0], alpha = [pi/2, 0, -pi/2, pi/2, -pi/2, 0].
CORKE_TABLE = [
    (0.0, 0.0, np.pi / 2, 0.0),
    (0.0, 0.4318, 0.0, 0.0),
    (0.15005, 0.0203, -np.pi / 2, 0.0),
    (0.4318, 0.0, np.pi / 2, 0.0),
    (0.0, 0.0, -np.pi / 2, 0.0),
    (0.0, 0.0, 0.0, 0.0),
]


def test_corke_puma560_table_is_the_published_one():
    got = [(r.d, r.a, r.alpha, r.theta) for r in CORKE_PUMA560]
    np.testing.assert_allclose(got, CORKE_TABLE, atol=1e-15)


def test_puma560_tool_point_at_qz_matches_corke():
    # Independent published value: Corke's Robotics Toolbox (mdl_puma560; P. Corke, "Robotics, Vision and Control")
    # prints p560.fkine(qz) with translation (0.4521, -0.1500, 0.4318), i.e. (a2 + a3, -d3, d4) with d3 = 0.15005.
    # The rotation is the identity: every Rz is I at q = 0 and the DH twists sum to zero.
    ch = puma560()
    kin = ch.forward(np.zeros(5))
    np.testing.assert_allclose(kin.points[ch.point_index("p6")], (0.4521, -0.15005, 0.4318), atol=1e-12)
    np.testing.assert_allclose((kin.frames[5] @ ch.tool)[:3, :3], np.eye(3), atol=1e-12)


def test_puma560_ready_pose_points_straight_up():
    # qr = (0, pi/2, -pi/2, 0, 0): upper arm (a2) and forearm (d4) both vertical, so by hand the wrist centre is at
    # x = a3, y = -d3, z = a2 + d4.
    ch = puma560()
    kin = ch.forward(np.array([0.0, np.pi / 2, -np.pi / 2, 0.0, 0.0]))
    np.testing.assert_allclose(kin.points[ch.point_index("p6")], (0.0203, -0.15005, 0.8636), atol=1e-12)


@SETTINGS
@given(q=hnp.arrays(np.float64, 5, elements=angles), flange=st.floats(0.0, 0.2), tool=st.floats(0.0, 0.2))
def test_puma560_points_match_independent_dh(q, flange, tool):
    ch = puma560(wrist_to_flange=flange, tool_length=tool)
    kin = ch.forward(q)
    F = dh_frames(CORKE_TABLE, np.r_[q, 0.0])
    for k in range(4):  # p1..p4 = DH frame origins 1..4 (p4 the wrist centre)
        np.testing.assert_allclose(kin.points[k], F[k + 1][:3, 3], atol=1e-12)
    z6 = F[5][:3, 2]  # joint 6's axis
    np.testing.assert_allclose(kin.points[4], F[5][:3, 3] + flange * z6, atol=1e-12)
    np.testing.assert_allclose(kin.points[5], F[5][:3, 3] + (flange + tool) * z6, atol=1e-12)
    fd = central_difference(lambda x: ch.forward(x).points, q)
    np.testing.assert_allclose(kin.jacobians, fd, atol=1e-7)


@SETTINGS
@given(q=hnp.arrays(np.float64, 5, elements=angles))
def test_puma560_p1_is_static_footnote8(q):
    ch = puma560(0.056, 0.094)
    kin = ch.forward(q)
    np.testing.assert_allclose(kin.points[ch.point_index("p1")], 0.0, atol=1e-12)
    np.testing.assert_allclose(kin.jacobians[ch.point_index("p1")], 0.0, atol=1e-12)


@SETTINGS
@given(q=hnp.arrays(np.float64, 5, elements=angles), flange=st.floats(0.01, 0.2), tool=st.floats(0.01, 0.2))
def test_puma560_p5_on_segment_p4_p6_footnote8(q, flange, tool):
    ch = puma560(wrist_to_flange=flange, tool_length=tool)
    p = ch.forward(q).points
    p4, p5, p6 = p[3], p[4], p[5]
    seg = p6 - p4
    np.testing.assert_allclose(np.linalg.norm(seg), flange + tool, rtol=1e-12)
    t = float((p5 - p4) @ seg / (seg @ seg))
    assert 0.0 < t < 1.0
    np.testing.assert_allclose(p5, p4 + t * seg, atol=1e-12)  # on the line, between the ends
    np.testing.assert_allclose(t, flange / (flange + tool), rtol=1e-9)


def test_puma560_paper_tool_puts_tip_150mm_from_wrist():
    # Sec. 6.3.3 xv): tool length 94 mm and 150 mm from the wrist centre to the end effector.
    ch = puma560(wrist_to_flange=0.056, tool_length=0.094)
    kin = ch.forward(np.array([-0.168, 1.084, -2.935, 0.0, -1.29]))
    np.testing.assert_allclose(np.linalg.norm(kin.points[5] - kin.points[3]), 0.150, atol=1e-12)


# ---------------------------------------------------------------------------- URDF against PyBullet
class BulletBody:
    """A body loaded in a PyBullet client with joint and link look-ups by name."""

    def __init__(self, client: int, path: str, **kw):
        self.client = client
        self.body = pb.loadURDF(path, useFixedBase=True, physicsClientId=client, **kw)
        infos = [pb.getJointInfo(self.body, j, physicsClientId=client) for j in range(self.num_joints)]
        self.joint = {i[1].decode(): i[0] for i in infos}
        self.link = {i[12].decode(): i[0] for i in infos}
        self.info = {i[1].decode(): i for i in infos}
        self.movable = [i[0] for i in infos if i[2] != pb.JOINT_FIXED]

    @property
    def num_joints(self) -> int:
        return pb.getNumJoints(self.body, physicsClientId=self.client)

    def set(self, chain: SerialChain, q: np.ndarray) -> None:
        for name, qk in zip(chain.joint_names, q):
            pb.resetJointState(self.body, self.joint[name], float(qk), physicsClientId=self.client)

    def link_state(self, link_name: str):
        return pb.getLinkState(self.body, self.link[link_name], computeForwardKinematics=1, physicsClientId=self.client)

    def jacobian(self, chain: SerialChain, link_name: str, local=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Linear Jacobian (3, n) of a point fixed on ``link_name`` (local coordinates), columns of the chain."""
        q_all = [pb.getJointState(self.body, j, physicsClientId=self.client)[0] for j in self.movable]
        zeros = [0.0] * len(self.movable)
        lin, _ = pb.calculateJacobian(
            self.body, self.link[link_name], list(local), q_all, zeros, zeros, physicsClientId=self.client
        )
        cols = [self.movable.index(self.joint[name]) for name in chain.joint_names]
        return np.asarray(lin)[:, cols]


def _link(name: str) -> str:
    return (
        f'<link name="{name}"><inertial><origin xyz="0.01 -0.02 0.03"/><mass value="1"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )


def odd_axes_urdf() -> str:
    """A 6-joint URDF with x, y, -z, oblique and unnormalised axes, a continuous joint and fixed joints."""
    rng = np.random.default_rng(2024)
    specs = [
        ("revolute", "1 0 0"),
        ("continuous", "0 1 0"),
        ("revolute", "0 0 -1"),
        ("fixed", None),
        ("revolute", "1 1 0"),
        ("revolute", "0 -2 0.5"),
        ("revolute", "-0.3 0.4 0.8"),
    ]
    parts = ['<robot name="odd">', _link("base")]
    parent = "base"
    for k, (kind, axis) in enumerate(specs):
        xyz = " ".join(f"{v:.5f}" for v in rng.uniform(-0.3, 0.3, 3))
        rpy = " ".join(f"{v:.5f}" for v in rng.uniform(-np.pi, np.pi, 3))
        ax = f'<axis xyz="{axis}"/>' if axis else ""
        lim = '<limit lower="-2" upper="2" effort="5" velocity="1.5"/>' if kind == "revolute" else ""
        parts.append(_link(f"l{k}"))
        parts.append(
            f'<joint name="j{k}" type="{kind}"><parent link="{parent}"/><child link="l{k}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/>{ax}{lim}</joint>'
        )
        parent = f"l{k}"
    parts.append(_link("tip"))
    parts.append(
        f'<joint name="jt" type="fixed"><parent link="{parent}"/><child link="tip"/>'
        '<origin xyz="0.1 0 0.2" rpy="0.3 0.2 0.1"/></joint>'
    )
    parts.append("</robot>")
    return "\n".join(parts)


BASE_POS = (0.3, -0.2, 0.5)
BASE_ORN = pb.getQuaternionFromEuler((0.2, -0.4, 1.0))


@pytest.fixture(scope="module")
def bullet(tmp_path_factory):
    """One DIRECT client with the iiwa, the Panda, a displaced iiwa and the odd-axes robot; always disconnected."""
    odd_path = tmp_path_factory.mktemp("urdf") / "odd.urdf"
    odd_path.write_text(odd_axes_urdf())
    client = pb.connect(pb.DIRECT)
    try:
        base = np.eye(4)
        base[:3, :3] = np.asarray(pb.getMatrixFromQuaternion(BASE_ORN)).reshape(3, 3)
        base[:3, 3] = BASE_POS
        robots = {
            "iiwa": (from_urdf(IIWA_URDF), BulletBody(client, IIWA_URDF)),
            "panda": (from_urdf(PANDA_URDF, tip_link="panda_hand"), BulletBody(client, PANDA_URDF)),
            "iiwa_moved": (
                from_urdf(IIWA_URDF, base=base),
                BulletBody(client, IIWA_URDF, basePosition=BASE_POS, baseOrientation=BASE_ORN),
            ),
            "odd": (from_urdf(odd_path), BulletBody(client, str(odd_path))),
        }
        yield robots
    finally:
        pb.disconnect(client)


ROBOTS = ["iiwa", "panda", "iiwa_moved", "odd"]


def _q_within_limits(chain: SerialChain, u: np.ndarray) -> np.ndarray:
    lo = np.where(np.isfinite(chain.limits.lower), chain.limits.lower, -np.pi)
    hi = np.where(np.isfinite(chain.limits.upper), chain.limits.upper, np.pi)
    return lo + (hi - lo) * u[: chain.n]


unit_q = hnp.arrays(np.float64, 7, elements=st.floats(0.0, 1.0))


@pytest.mark.parametrize("robot", ROBOTS)
@SETTINGS
@given(u=unit_q)
def test_urdf_points_match_pybullet_link_frames(bullet, robot, u):
    chain, body = bullet[robot]
    q = _q_within_limits(chain, u)
    body.set(chain, q)
    kin = chain.forward(q)
    for i, p in enumerate(chain.points):  # default points are named after their links
        np.testing.assert_allclose(kin.points[i], body.link_state(p.name)[4], atol=1e-6)


@pytest.mark.parametrize("robot", ROBOTS)
@SETTINGS
@given(u=unit_q)
def test_urdf_link_frame_orientations_match_pybullet(bullet, robot, u):
    chain, body = bullet[robot]
    q = _q_within_limits(chain, u)
    body.set(chain, q)
    frames = chain.link_frames(chain.forward(q))
    moving_links = [p.name for p in chain.points[: chain.n]]
    for k, name in enumerate(moving_links):
        state = body.link_state(name)
        R = np.asarray(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        np.testing.assert_allclose(frames[k][:3, :3], R, atol=1e-6)
        np.testing.assert_allclose(frames[k][:3, 3], state[4], atol=1e-6)


@pytest.mark.parametrize("robot", ROBOTS)
@SETTINGS
@given(u=unit_q)
def test_urdf_point_jacobians_match_pybullet(bullet, robot, u):
    chain, body = bullet[robot]
    q = _q_within_limits(chain, u)
    body.set(chain, q)
    kin = chain.forward(q)
    R0 = chain.base[:3, :3]  # PyBullet expresses a fixed-base body's Jacobian in its base frame
    for i, p in enumerate(chain.points):
        np.testing.assert_allclose(R0.T @ kin.jacobians[i], body.jacobian(chain, p.name), atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
@SETTINGS
@given(u=unit_q, local=hnp.arrays(np.float64, 3, elements=st.floats(-0.3, 0.3)))
def test_jacobian_at_matches_pybullet_for_offset_points(bullet, robot, u, local):
    chain, body = bullet[robot]
    q = _q_within_limits(chain, u)
    body.set(chain, q)
    kin = chain.forward(q)
    frames = chain.link_frames(kin)
    for k in range(chain.n):
        name = chain.points[k].name
        world = frames[k] @ np.r_[local, 1.0]
        expected = chain.base[:3, :3] @ body.jacobian(chain, name, local)  # base frame -> world
        np.testing.assert_allclose(kin.jacobian_at(k + 1, world[:3])[0], expected, atol=1e-9)


@pytest.mark.parametrize("robot", ["iiwa", "panda", "odd"])
def test_urdf_joint_names_and_limits_match_pybullet(bullet, robot):
    chain, body = bullet[robot]
    revolute = [name for name, info in body.info.items() if info[2] == pb.JOINT_REVOLUTE]
    assert list(chain.joint_names) == revolute
    for k, name in enumerate(chain.joint_names):
        lower, upper, effort, velocity = body.info[name][8:12]
        if lower <= upper:
            assert chain.limits.lower[k] == pytest.approx(lower)
            assert chain.limits.upper[k] == pytest.approx(upper)
            assert chain.limits.effort[k] == pytest.approx(effort)
            assert chain.limits.velocity[k] == pytest.approx(velocity)
        else:  # PyBullet's mark of an unlimited (continuous) joint
            assert chain.limits.lower[k] == -np.inf and chain.limits.upper[k] == np.inf


def test_urdf_default_points_follow_the_moving_links():
    iiwa = from_urdf(IIWA_URDF)
    assert iiwa.point_names == tuple(f"lbr_iiwa_link_{k}" for k in range(1, 8))
    panda = from_urdf(PANDA_URDF, tip_link="panda_hand")
    # fingers are prismatic and off the chain; the fixed-joint tip link is appended as a point on link 7
    assert panda.n == 7
    assert panda.point_names == tuple(f"panda_link{k}" for k in range(1, 8)) + ("panda_hand",)
    assert panda.points[-1].link == 7
    # panda_link7 -> panda_link8 (0.107 along z) -> panda_hand (no offset): link 7's end, from the URDF text
    np.testing.assert_allclose(panda.link_end(7), (0.0, 0.0, 0.107), atol=1e-12)


def test_urdf_sub_chain_from_given_base_link():
    full = from_urdf(IIWA_URDF)
    sub = from_urdf(IIWA_URDF, base_link="lbr_iiwa_link_2", tip_link="lbr_iiwa_link_5")
    assert sub.joint_names == ("lbr_iiwa_joint_3", "lbr_iiwa_joint_4", "lbr_iiwa_joint_5")
    q = np.array([0.3, -0.7, 1.1, 0.5, -0.4, 0.9, 0.2])
    kin_full = full.forward(q)
    base = full.link_frames(kin_full)[1]  # world pose of lbr_iiwa_link_2
    kin_sub = from_urdf(IIWA_URDF, base_link="lbr_iiwa_link_2", tip_link="lbr_iiwa_link_5", base=base).forward(q[2:5])
    np.testing.assert_allclose(kin_sub.points, kin_full.points[2:5], atol=1e-12)


# ---------------------------------------------------------------------------- bad input
def test_forward_rejects_wrong_q_shape():
    ch = planar(3)
    with pytest.raises(ValueError, match=r"q must have shape \(3,\), got \(4,\)"):
        ch.forward(np.zeros(4))
    with pytest.raises(ValueError, match=r"got \(3, 1\)"):
        ch.forward(np.zeros((3, 1)))


def test_forward_rejects_wrong_length_list_with_value_error():
    # a plain list (no .shape) gets the same clear ValueError as an array (regression: it raised AttributeError)
    ch = planar(3)
    with pytest.raises(ValueError, match=r"q must have shape \(3,\), got \(4,\)"):
        ch.forward([0.0, 0.0, 0.0, 0.0])


def test_zero_joint_axis_rejected():
    with pytest.raises(ValueError, match="joint axes must be non-zero"):
        SerialChain(np.stack([np.eye(4)] * 2), [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]], [])


def test_chain_shape_and_name_checks():
    with pytest.raises(ValueError, match=r"fixed must be \(n, 4, 4\)"):
        SerialChain(np.zeros((2, 3, 3)), np.zeros((2, 3)), [])
    with pytest.raises(ValueError, match="distinct joint names"):
        SerialChain(np.stack([np.eye(4)] * 2), np.tile([0.0, 0.0, 1.0], (2, 1)), [], joint_names=["a", "a"])
    with pytest.raises(ValueError, match="point names must be distinct.*'a', 'a'"):
        SerialChain(np.stack([np.eye(4)] * 2), np.tile([0.0, 0.0, 1.0], (2, 1)), [Point("a", 1, (0, 0, 0))] * 2)
    with pytest.raises(ValueError, match=r"point links must be in 0\.\.2, got \[3\]"):
        SerialChain(np.stack([np.eye(4)] * 2), np.tile([0.0, 0.0, 1.0], (2, 1)), [Point("a", 3, (0, 0, 0))])


def test_unknown_point_and_joint_names_list_valid_names():
    ch = planar(3)
    with pytest.raises(ValueError, match=r"unknown point 'tip'.*\['p1', 'p2', 'p3'\]"):
        ch.point_index("tip")
    with pytest.raises(ValueError, match=r"unknown joint 'q7'.*\['q1', 'q2', 'q3'\]"):
        ch.joint_index("q7")
    with pytest.raises(ValueError, match=r"point index 3 out of range 0\.\.2"):
        ch.point_index(3)
    with pytest.raises(ValueError, match=r"joint index -1 out of range 0\.\.2"):
        ch.joint_index(-1)
    with pytest.raises(ValueError, match=r"unknown point 'p9'.*\['p1', 'p2', 'p3'\]"):
        Task.of(ch, "p9", ["x"])


def test_task_axes_and_link_checks():
    ch = planar(3)
    with pytest.raises(ValueError, match=r"task axes.*\['x', 'w'\]"):
        Task.of(ch, "p3", ["x", "w"])
    with pytest.raises(ValueError, match=r"task axes.*\['y', 'y'\]"):
        Task.of(ch, "p3", ["y", "y"])
    with pytest.raises(ValueError, match="task axes"):
        Task.of(ch, "p3", [])
    with pytest.raises(ValueError, match=r"link must be in 1\.\.3, got 0"):
        ch.link_end(0)


def test_builder_parameter_checks():
    with pytest.raises(ValueError, match="n must be a positive integer, got 0"):
        planar(0)
    with pytest.raises(ValueError, match="L must be a positive finite number, got -1"):
        planar(2, L=-1.0)
    with pytest.raises(ValueError, match="wrist_to_flange must be a non-negative finite number, got -0.1"):
        puma560(wrist_to_flange=-0.1)
    with pytest.raises(ValueError, match="tool_length"):
        puma560(tool_length=float("nan"))


def test_malformed_urdf_paths_and_files(tmp_path):
    with pytest.raises(ValueError, match="cannot read URDF .*no_such.urdf"):
        from_urdf(tmp_path / "no_such.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(ValueError, match="cannot read URDF .*bad.urdf"):
        from_urdf(bad)
    nums = tmp_path / "nums.urdf"
    nums.write_text(
        '<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/>'
        '<child link="b"/><origin xyz="1 x 0"/><axis xyz="0 0 1"/></joint></robot>'
    )
    with pytest.raises(ValueError, match="joint j origin xyz.*'1 x 0'"):
        from_urdf(nums)


def test_urdf_tip_and_chain_checks():
    with pytest.raises(ValueError, match="several tip links .*panda_leftfinger.*; give tip_link"):
        from_urdf(PANDA_URDF)
    with pytest.raises(ValueError, match="has no link 'nope'; links are .*panda_hand"):
        from_urdf(PANDA_URDF, tip_link="nope")
    with pytest.raises(ValueError, match="'panda_finger_joint1' of type 'prismatic'"):
        from_urdf(PANDA_URDF, tip_link="panda_leftfinger")
    with pytest.raises(ValueError, match="'lbr_iiwa_link_1' is not below 'lbr_iiwa_link_3'"):
        from_urdf(IIWA_URDF, base_link="lbr_iiwa_link_3", tip_link="lbr_iiwa_link_1")


def test_urdf_unknown_base_link_is_named_in_the_error():
    # regression: the tip used to be inferred before base_link was checked, giving "several tip links []"
    with pytest.raises(ValueError, match="nope"):
        from_urdf(IIWA_URDF, base_link="nope")


def test_urdf_continuous_joint_keeps_velocity_and_effort_limits(tmp_path):
    # a continuous joint has no position limits, but its <limit> velocity and effort (which PyBullet reads) count
    path = tmp_path / "cont.urdf"
    path.write_text(
        f'<robot name="c">{_link("a")}{_link("b")}'
        '<joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
        '<limit effort="7" velocity="3"/></joint></robot>'
    )
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
        info = pb.getJointInfo(body, 0, physicsClientId=client)
    finally:
        pb.disconnect(client)
    chain = from_urdf(path)
    assert chain.limits.lower[0] == -np.inf and chain.limits.upper[0] == np.inf
    assert (chain.limits.effort[0], chain.limits.velocity[0]) == (info[10], info[11]) == (7.0, 3.0)
