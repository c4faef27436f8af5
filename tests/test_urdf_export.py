"""Tests for smgym.robots.urdf_export (URDF text from a SerialChain) and smgym.envs.bullet_arm (an arm in PyBullet).

Expected values come from the chain's own kinematics (``SerialChain.forward``), from ``from_urdf`` reading the text
back, from PyBullet's URDF parser and simulation, and from the closed-form mass and inertia of solid cylinders.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_robots import random_pose as robot_pose

from smgym.envs.bullet_arm import BulletArm, frames_from_poses, quaternion_xyzw
from smgym.robots import JointLimits, Point, SerialChain, from_urdf, planar, puma560
from smgym.robots.transforms import rpy
from smgym.robots.urdf_export import motor_limits, rpy_of, to_urdf, write_urdf
from smgym.scenario import load

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "envs" / "robots"
REGENERATE = "smgym urdf {scenario} envs/robots/{stem}.urdf"
PAPER = {"planar6r": "paper-6r", "puma560": "paper-puma560"}  # committed file stem -> scenario
DATA = pybullet_data.getDataPath()
IIWA_URDF = os.path.join(DATA, "kuka_iiwa", "model.urdf")
PANDA_URDF = os.path.join(DATA, "franka_panda", "panda.urdf")
PANDA_FINGERS = {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}
DEAD = r"PyBullet client \d+ is not connected \(it died or was disconnected\); create a new environment"


# ---------------------------------------------------------------------------- helpers
def random_pose(rng: np.random.Generator) -> np.ndarray:
    """A random rigid transform, translations within 0.4 m (``test_robots.random_pose``)."""
    return robot_pose(rng, scale=0.4)


def random_chain(seed: int = 11, n: int = 6) -> SerialChain:
    """Random fixed transforms, unnormalised non-z axes (one anti-z), a moved base, points on every link and the
    base, finite limits: revolute joints with position limits on even joints, continuous ones on odd joints."""
    rng = np.random.default_rng(seed)
    fixed = np.stack([random_pose(rng) for _ in range(n)])
    axes = rng.normal(size=(n, 3))
    axes[0] = (0.0, 0.0, -2.0)
    points = [Point(f"a{k}", k, tuple(rng.uniform(-0.3, 0.3, 3))) for k in range(n + 1)]
    lower = np.where(np.arange(n) % 2 == 0, -2.0, -np.inf)
    limits = JointLimits(lower, -lower, rng.uniform(1.0, 3.0, n), rng.uniform(50.0, 200.0, n))
    return SerialChain(fixed, axes, points, base=random_pose(rng), tool=random_pose(rng), limits=limits, name="rnd")


def q_within_limits(chain: SerialChain, rng: np.random.Generator) -> np.ndarray:
    lo = np.where(np.isfinite(chain.limits.lower), chain.limits.lower, -np.pi)
    hi = np.where(np.isfinite(chain.limits.upper), chain.limits.upper, np.pi)
    return rng.uniform(lo, hi)


def iiwa_moved() -> SerialChain:
    """The iiwa with a displaced, tilted base (its base link has an inertial offset: tests the base frame)."""
    base = np.eye(4)
    base[:3, :3] = rpy(0.2, -0.4, 1.0)
    base[:3, 3] = (0.3, -0.2, 0.5)
    return from_urdf(IIWA_URDF, base=base)


@pytest.fixture(scope="module")
def urdf_dir(tmp_path_factory) -> Path:
    """The case-study URDFs and the random chain's URDF, generated into a temporary folder."""
    out = tmp_path_factory.mktemp("urdf")
    for stem, name in PAPER.items():
        write_urdf(load(name).robot, out / f"{stem}.urdf")
    write_urdf(random_chain(), out / "rnd.urdf")
    return out


def arm_case(name: str, urdf_dir: Path) -> tuple[SerialChain, str, dict[str, float] | None]:
    """(chain, URDF path, fixed joints) of a test arm."""
    arms = {stem: load(name).robot for stem, name in PAPER.items()}
    return {
        "planar6r": (arms["planar6r"], str(urdf_dir / "planar6r.urdf"), None),
        "puma560": (arms["puma560"], str(urdf_dir / "puma560.urdf"), None),
        "iiwa": (from_urdf(IIWA_URDF), IIWA_URDF, None),
        "panda": (from_urdf(PANDA_URDF, tip_link="panda_hand"), PANDA_URDF, PANDA_FINGERS),
        "iiwa_moved": (iiwa_moved(), IIWA_URDF, None),
        "random": (random_chain(), str(urdf_dir / "rnd.urdf"), None),
    }[name]


@pytest.fixture
def client():
    """A fresh DIRECT client, always disconnected (or already dead) at the end."""
    cid = pb.connect(pb.DIRECT)
    yield cid
    if pb.isConnected(physicsClientId=cid):
        pb.disconnect(cid)


# ---------------------------------------------------------------------------- URDF text
@pytest.mark.parametrize(
    "chain",
    [
        planar(6, 1.0, limits=motor_limits(6, 10.0, 2000.0)),
        puma560(0.056, 0.094, limits=motor_limits(5, 4.0, 500.0)),
        random_chain(),
        random_chain(seed=3, n=3),
    ],
    ids=["planar6", "puma560", "random6", "random3"],
)
def test_from_urdf_of_the_text_gives_the_chain_back(tmp_path, chain):
    back = from_urdf(write_urdf(chain, tmp_path / "arm.urdf"))
    assert back.joint_names == chain.joint_names
    np.testing.assert_allclose(back.fixed, chain.fixed, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(back.axes, chain.axes, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(back.tool, chain.tool, rtol=0.0, atol=1e-12)
    for field in ("lower", "upper", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(back.limits, field), getattr(chain.limits, field))
    # the base pose is not in the URDF
    np.testing.assert_array_equal(back.base, np.eye(4))


def test_urdf_names_types_and_alternating_colours():
    chain = puma560(0.056, 0.094, limits=motor_limits(5, 4.0, 500.0))
    root = ET.fromstring(to_urdf(chain, name="arm"))
    assert root.get("name") == "arm"
    links = ["base_link"] + [f"link{k}" for k in range(1, 6)] + ["tool"]
    assert [lk.get("name") for lk in root.findall("link")] == links
    joints = root.findall("joint")
    assert [j.get("name") for j in joints] == ["q1", "q2", "q3", "q4", "q5", "tool_joint"]
    assert [j.get("type") for j in joints] == ["continuous"] * 5 + ["fixed"]
    assert joints[0].find("limit").attrib == {"velocity": "4.0", "effort": "500.0"}
    colours = [lk.find("visual/material").get("name") for lk in root.findall("link")[1:6]]
    assert all(a != b for a, b in zip(colours, colours[1:]))
    for lk in root.findall("link")[:6]:
        assert lk.find("visual/geometry") is not None and lk.find("collision/geometry") is not None
    # PUMA joints 1 and 2 share an origin: link 1 has zero length and is a sphere; link 2 is a 0.4318 m cylinder
    assert root.find("link[@name='link1']/collision/geometry/sphere") is not None
    assert float(root.find("link[@name='link2']/collision/geometry/cylinder").get("length")) == 0.4318
    revolute = ET.fromstring(to_urdf(random_chain())).find("joint[@name='q1']")
    assert revolute.get("type") == "revolute"
    assert (float(revolute.find("limit").get("lower")), float(revolute.find("limit").get("upper"))) == (-2.0, 2.0)


def test_link_mass_com_and_inertia_as_pybullet_reads_them(client, urdf_dir):
    """Solid cylinders of density 1000 kg/m^3 and radius 0.04 m (0.1 kg at least), COM at the segment's midpoint."""
    chain, path, _ = arm_case("puma560", urdf_dir)
    body = pb.loadURDF(path, useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    r, rho = 0.04, 1000.0
    for k in range(chain.n):
        mass, _, inertia, com = pb.getDynamicsInfo(body, k, physicsClientId=client)[:4]
        end = chain.link_end(k + 1)
        h = float(np.linalg.norm(end))
        if h < 1e-9:  # a sphere
            m = max(rho * 4.0 / 3.0 * math.pi * r**3, 0.1)
            expected = [0.4 * m * r**2] * 3
        else:
            m = max(rho * math.pi * r**2 * h, 0.1)
            expected = [m * r**2 / 2.0] + [m * (3 * r**2 + h**2) / 12.0] * 2
        assert mass == pytest.approx(m, rel=1e-12)
        np.testing.assert_allclose(sorted(inertia), sorted(expected), rtol=1e-9)
        np.testing.assert_allclose(com, end / 2.0, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    roll=st.floats(-math.pi, math.pi),
    pitch=st.one_of(st.floats(-math.pi / 2, math.pi / 2), st.sampled_from([-math.pi / 2, math.pi / 2])),
    yaw=st.floats(-math.pi, math.pi),
)
def test_rpy_of_inverts_rpy_even_at_gimbal_lock(roll, pitch, yaw):
    R = rpy(roll, pitch, yaw)
    np.testing.assert_allclose(rpy(*rpy_of(R)), R, rtol=0.0, atol=1e-14)


def test_quaternion_conversions_match_pybullet():
    rng = np.random.default_rng(4)
    rotations = [random_pose(rng)[:3, :3] for _ in range(50)]
    rotations += [np.diag(d) for d in ((1.0, -1.0, -1.0), (-1.0, 1.0, -1.0), (-1.0, -1.0, 1.0), (1.0, 1.0, 1.0))]
    for R in rotations:
        quat = quaternion_xyzw(R)
        np.testing.assert_allclose(frames_from_poses(np.zeros((1, 3)), np.array([quat]))[0, :3, :3], R, atol=1e-14)
        np.testing.assert_allclose(np.asarray(pb.getMatrixFromQuaternion(quat)).reshape(3, 3), R, atol=1e-14)


# ---------------------------------------------------------------------------- committed files
@pytest.mark.parametrize("stem", list(PAPER))
def test_committed_urdf_equals_the_generated_text(stem):
    path = COMMITTED / f"{stem}.urdf"
    again = REGENERATE.format(scenario=PAPER[stem], stem=stem)
    assert path.is_file(), f"{path} is missing; regenerate it with `{again}`"
    sc = load(PAPER[stem])
    assert path.read_text(encoding="utf-8") == to_urdf(sc.robot) == sc.urdf_path().read_text(), (
        f"{path} differs from the URDF generated from scenario {PAPER[stem]}; regenerate it with `{again}`"
    )


def test_cli_writes_the_scenario_urdf_with_its_limits(tmp_path):
    from smgym.cli import main

    out = tmp_path / "six.urdf"
    assert main(["urdf", "paper-6r", str(out)]) == 0
    chain = from_urdf(out)
    sc = load("paper-6r")
    np.testing.assert_array_equal(chain.limits.velocity, sc.robot.limits.velocity)
    np.testing.assert_array_equal(chain.limits.effort, sc.robot.limits.effort)
    assert np.all(np.isinf(chain.limits.lower)) and np.all(np.isinf(chain.limits.upper))
    assert from_urdf(tmp_path.joinpath("p.urdf") if main(["urdf", "paper-puma560", str(tmp_path / "p.urdf")]) == 0
                     else None).n == 5


# ---------------------------------------------------------------------------- PyBullet kinematics
FK_ARMS = ["planar6r", "puma560", "iiwa", "panda", "iiwa_moved", "random"]


@pytest.mark.parametrize("name", FK_ARMS)
def test_pybullet_forward_kinematics_match_the_chain(client, urdf_dir, name):
    chain, path, fixed = arm_case(name, urdf_dir)
    arm = BulletArm(client, path, chain, fixed_joints=fixed)
    rng = np.random.default_rng(2025)
    for _ in range(20):
        q = q_within_limits(chain, rng)
        arm.reset(q)
        kin = chain.forward(q)
        np.testing.assert_allclose(arm.world_points(chain), kin.points, rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(arm.link_frames(), chain.link_frames(kin), rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(arm.base_frame(), chain.base, rtol=0.0, atol=1e-9)
        q_read, qdot_read = arm.read()
        np.testing.assert_allclose(q_read, q, rtol=0.0, atol=1e-12)
        np.testing.assert_array_equal(qdot_read, 0.0)


def test_world_points_of_other_points_on_the_same_joints(client, urdf_dir):
    chain, path, _ = arm_case("puma560", urdf_dir)
    arm = BulletArm(client, path, chain)
    other = chain.with_points([chain.point_along("mid2", 2, 0.5), Point("base", 0, (0.1, 0.0, 0.0))])
    q = np.array([0.3, -0.5, 1.2, 0.4, -0.8])
    arm.reset(q)
    np.testing.assert_allclose(arm.world_points(other), other.forward(q).points, atol=1e-9)
    with pytest.raises(ValueError, match=r"chain joints \['q1', 'q2', 'q3'\] differ"):
        arm.world_points(planar(3, limits=motor_limits(3, 1.0, 1.0)))


def test_joint_indices_are_matched_by_name(client):
    chain = from_urdf(PANDA_URDF, tip_link="panda_hand")
    arm = BulletArm(client, PANDA_URDF, chain, fixed_joints=PANDA_FINGERS)
    names = [pb.getJointInfo(arm.body, int(j), physicsClientId=client)[1].decode() for j in arm.joint_indices]
    assert names == list(chain.joint_names)
    fingers = [pb.getJointInfo(arm.body, int(j), physicsClientId=client)[1].decode() for j in arm.fixed_joint_indices]
    assert fingers == list(PANDA_FINGERS)
    np.testing.assert_array_equal(arm.velocity_limit, chain.limits.velocity)
    np.testing.assert_array_equal(arm.effort_limit, chain.limits.effort)
    for j in arm.fixed_joint_indices:
        assert pb.getJointState(arm.body, int(j), physicsClientId=client)[0] == pytest.approx(0.04, abs=1e-12)


# ---------------------------------------------------------------------------- velocity motors
MOTOR_ARMS = ["planar6r", "puma560", "iiwa", "panda"]
STEPS, DT = 200, 1e-3
VELOCITY_TOL = 1e-3  # rad/s, at every step
# q(t) - q(0) - qdot t: the velocity tolerance over t = 0.2 s (semi-implicit Euler integrates the motor's velocity)
POSITION_TOL = VELOCITY_TOL * STEPS * DT


@pytest.mark.parametrize("name", MOTOR_ARMS)
def test_velocity_motors_track_a_constant_command(client, urdf_dir, name):
    """Constant qdot at 20 % of each joint's speed limit, random signs, under gravity, from a state moving at qdot.

    PyBullet's motors are rows of its iterative (Gauss-Seidel) constraint solver. With its defaults (50
    iterations, solverResidualThreshold 1e-7) the largest velocity errors here are 6e-4 (Panda), 9e-4 (iiwa),
    1.0e-3 (PUMA) and 9e-3 rad/s (the 6 m planar arm, whose joints are strongly coupled). Residual threshold 0 and
    1000 iterations give 1.6e-4 rad/s for the planar arm and < 1e-12 for the other three.
    """
    pb.setTimeStep(DT, physicsClientId=client)
    pb.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
    pb.setPhysicsEngineParameter(solverResidualThreshold=0.0, numSolverIterations=1000, physicsClientId=client)
    chain, path, fixed = arm_case(name, urdf_dir)
    arm = BulletArm(client, path, chain, fixed_joints=fixed)
    rng = np.random.default_rng(7)
    lo = np.where(np.isfinite(chain.limits.lower), chain.limits.lower, -np.pi)
    hi = np.where(np.isfinite(chain.limits.upper), chain.limits.upper, np.pi)
    q0 = 0.5 * (lo + hi) + 0.2 * (hi - lo) * rng.uniform(-1.0, 1.0, chain.n)  # stays inside the limits for 0.2 s
    qdot = 0.2 * arm.velocity_limit * rng.choice([-1.0, 1.0], chain.n)
    arm.reset(q0, qdot)
    for _ in range(STEPS):
        arm.command(qdot)
        pb.stepSimulation(physicsClientId=client)
        q, v = arm.read()
        np.testing.assert_allclose(v, qdot, rtol=0.0, atol=VELOCITY_TOL)
    np.testing.assert_allclose(q - q0, qdot * STEPS * DT, rtol=0.0, atol=POSITION_TOL)
    for j, held in zip(arm.fixed_joint_indices, (fixed or {}).values()):
        position, velocity = pb.getJointState(arm.body, int(j), physicsClientId=client)[:2]
        assert abs(velocity) < VELOCITY_TOL
        assert position == pytest.approx(held, abs=1e-4)


def test_reset_sets_velocity_and_re_arms_the_motors(client, urdf_dir):
    pb.setTimeStep(DT, physicsClientId=client)
    chain, path, _ = arm_case("iiwa", urdf_dir)
    arm = BulletArm(client, path, chain)
    qdot = np.linspace(-0.5, 0.5, chain.n)
    arm.reset(np.zeros(chain.n), qdot)
    np.testing.assert_allclose(arm.read()[1], qdot, atol=1e-15)
    arm.reset(np.full(chain.n, 0.1))  # at rest, and the motors hold it there
    for _ in range(10):
        pb.stepSimulation(physicsClientId=client)
    q, v = arm.read()
    np.testing.assert_allclose(q, 0.1, atol=1e-6)
    np.testing.assert_allclose(v, 0.0, atol=1e-4)


# ---------------------------------------------------------------------------- dead client
def test_calls_on_a_disconnected_client_raise_runtime_error(client, urdf_dir):
    chain, path, _ = arm_case("puma560", urdf_dir)
    arm = BulletArm(client, path, chain)
    pb.disconnect(client)
    with pytest.raises(RuntimeError, match=DEAD):
        arm.read()
    with pytest.raises(RuntimeError, match=DEAD):
        arm.command(np.zeros(chain.n))
    with pytest.raises(RuntimeError, match=DEAD):
        arm.reset(np.zeros(chain.n))
    with pytest.raises(RuntimeError, match=DEAD):
        arm.link_frames()
    with pytest.raises(RuntimeError, match=DEAD):
        BulletArm(client, path, chain)


# ---------------------------------------------------------------------------- bad input
def test_to_urdf_needs_finite_velocity_and_effort_limits():
    with pytest.raises(ValueError, match=r"joint 'q1' of chain 'planar3r' has velocity limit inf.*finite"):
        to_urdf(planar(3))
    inf = np.full(3, np.inf)
    limits = JointLimits(-inf, inf, np.ones(3), np.array([1.0, np.inf, 1.0]))
    with pytest.raises(ValueError, match=r"joint 'q2' of chain 'planar3r' has effort limit inf"):
        to_urdf(planar(3, limits=limits))
    limits = JointLimits(np.array([-1.0, -np.inf, -1.0]), inf, np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match=r"joint 'q1' .* position limits \[-1.0, inf\]"):
        to_urdf(planar(3, limits=limits))


def test_to_urdf_rejects_bad_sizes_and_non_rigid_transforms():
    chain = planar(2, limits=motor_limits(2, 1.0, 1.0))
    with pytest.raises(ValueError, match="link_radius must be a positive finite number, got 0"):
        to_urdf(chain, link_radius=0.0)
    with pytest.raises(ValueError, match="density"):
        to_urdf(chain, density=-1.0)
    fixed = chain.fixed.copy()
    fixed[1, :3, :3] *= 2.0
    scaled = SerialChain(fixed, chain.axes, chain.points, tool=chain.tool, limits=chain.limits)
    with pytest.raises(ValueError, match="fixed transform of joint 'q2' is not a finite rigid transform"):
        to_urdf(scaled)


def test_bullet_arm_lists_the_urdf_joints_when_a_chain_joint_is_missing(client, urdf_dir):
    chain, path, _ = arm_case("planar6r", urdf_dir)
    names = ["q1", "q2", "q3", "q4", "q5", "wrist"]
    renamed = SerialChain(
        chain.fixed, chain.axes, chain.points, tool=chain.tool, joint_names=names, limits=chain.limits
    )
    with pytest.raises(ValueError, match=r"no joints \['wrist'\]; its joints are \['q1', .*'q6', 'tool_joint'\]"):
        BulletArm(client, path, renamed)
    assert pb.getNumBodies(physicsClientId=client) == 0  # the half-made body was removed


def test_bullet_arm_input_checks(client, urdf_dir):
    chain, path, _ = arm_case("planar6r", urdf_dir)
    with pytest.raises(ValueError, match=r"fixed_joints must be movable URDF joints outside the chain.*\['q2'\]"):
        BulletArm(client, path, chain, fixed_joints={"q2": 0.0})
    with pytest.raises(ValueError, match=r"joints \['q1', 'q2'\] have effort limits \[inf, inf\]"):
        BulletArm(client, path, planar(2))
    with pytest.raises(ValueError, match="cannot load URDF"):
        BulletArm(client, str(urdf_dir / "nope.urdf"), chain)
    arm = BulletArm(client, path, chain)
    with pytest.raises(ValueError, match=r"qdot must have shape \(6,\), got \(5,\)"):
        arm.command(np.zeros(5))
    with pytest.raises(ValueError, match="qdot must be finite"):
        arm.command(np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"q and qdot must have shape \(6,\)"):
        arm.reset(np.zeros(3))
    with pytest.raises(ValueError, match="q and qdot must be finite"):
        arm.reset(np.full(6, np.inf))
