"""Tests for smgym.geometry: signed distances against closed forms and PyBullet, the normal against finite
differences, obstacle motions' point velocities against finite differences of their poses, and the input checks.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from smgym.geometry import (
    Body,
    Box,
    Capsule,
    Circular,
    Convex,
    Cylinder,
    Linear,
    Sphere,
    Static,
    Waypoints,
    make,
    make_motion,
    normal,
    signed_distance,
)

# Tolerances (m): separated sphere, capsule and box-sphere pairs go through fcl's closed-form solvers (exact to
# rounding); other separated pairs through libccd's GJK (capsule-box off by up to 5.9e-6 m measured here, exact when
# axis-aligned in the world); overlapping pairs through libccd's EPA (~1e-6 m on d, but its witness points' direction
# off by up to 9.4e-4 rad measured on the overlapping spheres, hence NORMAL_EPA).
EXACT, GJK, EPA, NORMAL_EPA = 1e-9, 2e-5, 1e-5, 3e-3


# ---------------------------------------------------------------------------- independent helpers
def rot(axis, angle: float) -> np.ndarray:
    """Rodrigues: the rotation (3, 3) by ``angle`` rad about ``axis``."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation (3, 3), from a unit quaternion (w, x, y, z)."""
    w, x, y, z = (q := rng.normal(size=4)) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose(position, R=None) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = position
    if R is not None:
        T[:3, :3] = R
    return T


def segment_distance(p1, q1, p2, q2) -> tuple[float, np.ndarray, np.ndarray]:
    """Closest points of segments p1q1 and p2q2 (Ericson, Real-Time Collision Detection 5.1.9): (distance, c1, c2)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    den = a * e - b * b
    s = float(np.clip((b * f - c * e) / den, 0.0, 1.0)) if den > 1e-14 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, float(np.clip(-c / a, 0.0, 1.0))
    elif t > 1.0:
        t, s = 1.0, float(np.clip((b - c) / a, 0.0, 1.0))
    c1, c2 = p1 + s * d1, p2 + t * d2
    return float(np.linalg.norm(c1 - c2)), c1, c2


def point_segment_distance(x, p1, q1) -> float:
    u = q1 - p1
    s = np.clip((x - p1) @ u / (u @ u), 0.0, 1.0)
    return float(np.linalg.norm(x - p1 - s * u))


def axis_segment(body: Body) -> tuple[np.ndarray, np.ndarray]:
    """A capsule body's axis segment (its hemispheres' centres) in the world."""
    half = 0.5 * body.shape.length * body.pose[:3, 2]
    return body.center - half, body.center + half


def box_signed_distance(T: np.ndarray, half: np.ndarray, x: np.ndarray) -> float:
    """Signed distance (m) of the point ``x`` from the box of half sides ``half`` placed at ``T``."""
    q = np.abs(T[:3, :3].T @ (x - T[:3, 3])) - half
    return float(np.linalg.norm(np.maximum(q, 0.0))) if (q > 0).any() else float(q.max())


def on_sphere(c: np.ndarray, r: float):
    """The signed distance (m) of a point from the sphere's surface."""
    return lambda x: float(np.linalg.norm(x - c)) - r


def on_capsule(body: Body):
    a0, a1 = axis_segment(body)
    return lambda x: point_segment_distance(x, a0, a1) - body.shape.r


def on_box(T: np.ndarray, half: np.ndarray):
    return lambda x: box_signed_distance(T, half, x)


def check_pair(a: Body, b: Body, d_true: float, on_a, on_b, tol: float) -> tuple[float, np.ndarray, np.ndarray]:
    """The shared checks: d against the truth, d = +-|p_b - p_a|, each witness on its own surface (``on_x(p)`` is
    the signed distance of p from x's surface), and moving b along ``normal`` by h changes d by h."""
    d, pa, pb = signed_distance(a, b)
    assert d == pytest.approx(d_true, abs=tol)
    assert abs(d) == pytest.approx(np.linalg.norm(pb - pa), abs=tol)
    assert on_a(pa) == pytest.approx(0.0, abs=tol)
    assert on_b(pb) == pytest.approx(0.0, abs=tol)
    n = normal(d, pa, pb, a, b)
    assert np.linalg.norm(n) == pytest.approx(1.0)
    h = 1e-3
    moved = b.pose.copy()
    moved[:3, 3] += h * n
    d_moved = signed_distance(a, Body(b.shape, moved))[0]
    assert d_moved - d == pytest.approx(h, rel=1e-2 if tol > EXACT else 1e-6)
    return d, pa, pb


# ---------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("gap", [0.3, 0.02, -0.05, -0.2])
def test_sphere_sphere_is_centre_distance_minus_radii(gap):
    rng = np.random.default_rng(int(1000 * abs(gap)))
    for _ in range(5):
        ra, rb = rng.uniform(0.05, 0.3, 2)
        ca = rng.uniform(-1, 1, 3)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        cb = ca + (ra + rb + gap) * u
        a = Body(Sphere(ra), pose(ca, random_rotation(rng)))
        b = Body(Sphere(rb), pose(cb, random_rotation(rng)))
        tol = EXACT if gap > 0 else EPA
        d, pa, pb = check_pair(a, b, gap, on_sphere(ca, ra), on_sphere(cb, rb), tol)
        # the normal points from a to b: along the centre line, separated or overlapping
        np.testing.assert_allclose(normal(d, pa, pb, a, b), u, atol=1e-9 if tol == EXACT else NORMAL_EPA)


def test_segment_distance_helper_matches_dense_sampling():
    rng = np.random.default_rng(3)
    s = np.linspace(0.0, 1.0, 801)
    for _ in range(20):
        p1, q1, p2, q2 = rng.uniform(-1, 1, (4, 3))
        A, B = p1 + s[:, None] * (q1 - p1), p2 + s[:, None] * (q2 - p2)
        sampled = np.linalg.norm(A[:, None] - B[None], axis=2).min()
        d, c1, c2 = segment_distance(p1, q1, p2, q2)
        assert d <= sampled + 1e-12
        assert sampled - d < 5e-3
        assert point_segment_distance(c1, p1, q1) < 1e-12 and point_segment_distance(c2, p2, q2) < 1e-12


def capsule_cases():
    """(a, b) capsule bodies: parallel side by side, collinear end to end, crossing axes (overlapping), random skew."""
    z = np.eye(3)
    yield Body(Capsule(0.1, 1.0), pose([0, 0, 0])), Body(Capsule(0.05, 0.6), pose([0.5, 0.0, 0.2]))
    yield Body(Capsule(0.1, 1.0), pose([0, 0, 0])), Body(Capsule(0.05, 0.6), pose([0.0, 0.0, 0.95], z))
    yield Body(Capsule(0.1, 1.0), pose([0, 0, 0])), Body(Capsule(0.05, 0.6), pose([0.1, 0, 0.1], rot([1, 0, 0], 1.5)))
    yield Body(Capsule(0.1, 1.0), pose([0, 0, 0])), Body(Capsule(0.08, 0.6), pose([0.0, 0, 0.2], rot([1, 1, 0], 1.0)))
    rng = np.random.default_rng(5)
    for _ in range(12):
        yield (Body(Capsule(0.08, 0.4), pose(rng.uniform(-0.4, 0.4, 3), random_rotation(rng))),
               Body(Capsule(0.05, 0.3), pose(rng.uniform(-0.4, 0.4, 3), random_rotation(rng))))


@pytest.mark.parametrize("case", range(16))
def test_capsule_capsule_is_segment_distance_minus_radii(case):
    a, b = list(capsule_cases())[case]
    (a0, a1), (b0, b1) = axis_segment(a), axis_segment(b)
    dseg, ca, cb = segment_distance(a0, a1, b0, b1)
    # the Minkowski difference of two segments is flat, so this holds for overlaps too (crossing axes: -(ra + rb))
    d_true = dseg - a.shape.r - b.shape.r
    tol = EXACT if d_true > 0 else EPA
    d, pa, pb = check_pair(a, b, d_true, on_capsule(a), on_capsule(b), tol)
    if dseg > 1e-6:  # from a to b: along the segments' closest points
        assert normal(d, pa, pb, a, b) @ (cb - ca) / dseg == pytest.approx(1.0, abs=1e-9 if tol == EXACT else 1e-5)


HALF = np.array([0.2, 0.3, 0.4])  # the box (0.4, 0.6, 0.8) of the capsule-box and box-sphere cases

# capsule r = 0.1, length 0.4 (hemisphere centres at z = +-0.2 of its frame); (position, rotation, d)
CAPSULE_BOX = [
    ([0.5, 0.1, 0.0], None, 0.5 - 0.2 - 0.1),  # beside the +x face
    ([0.0, 0.1, 0.9], None, 0.9 - 0.2 - 0.4 - 0.1),  # on end above the top
    ([0.4, 0.5, 0.1], None, math.hypot(0.2, 0.2) - 0.1),  # beside the +x+y edge
    ([0.3, -0.4, 0.75], None, math.sqrt(0.1**2 + 0.1**2 + 0.15**2) - 0.1),  # beyond the +x-y+z corner
    ([0.05, 0.0, 0.7], rot([0, 1, 0], math.pi / 2), 0.7 - 0.4 - 0.1),  # lying over the top, along x
    ([0.0, -0.45, 0.0], rot([1, 0, 0], math.pi / 2), 0.45 - 0.2 - 0.3 - 0.1),  # along y, end towards -y
    ([0.25, 0.0, 0.0], None, 0.25 - 0.1 - 0.2),  # sunk 5 cm into the +x face
    ([0.0, 0.0, 0.65], None, 0.65 - 0.2 - 0.1 - 0.4),  # sunk 5 cm into the top
]


@pytest.mark.parametrize("position,R,d_true", CAPSULE_BOX)
def test_capsule_box_axis_aligned_closed_forms(position, R, d_true):
    # the whole scene moved by one rigid transform G: the distance must not change
    G = pose([0.3, -1.0, 0.5], rot([1, 2, 3], 0.8))
    a = Body(Capsule(0.1, 0.4), G @ pose(position, R))
    b = Body(Box(tuple(2 * HALF)), G)
    check_pair(a, b, d_true, on_capsule(a), on_box(G, HALF), GJK if d_true > 0 else EPA)


def test_box_sphere_against_the_clamped_point_distance():
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(40):
        T = pose(rng.uniform(-0.5, 0.5, 3), random_rotation(rng))
        r = rng.uniform(0.03, 0.15)
        c = T[:3, :3] @ rng.uniform(-1.5, 1.5, 3) * HALF + T[:3, 3]
        d_true = box_signed_distance(T, HALF, c) - r  # the centre outside or inside: box (+) ball of r
        seen.add("inside" if box_signed_distance(T, HALF, c) < 0 else "overlap" if d_true < 0 else "separated")
        a, b = Body(Box(tuple(2 * HALF)), T), Body(Sphere(r), pose(c))
        check_pair(a, b, d_true, on_box(T, HALF), on_sphere(c, r), EXACT if d_true > 0 else EPA)
    assert seen == {"inside", "overlap", "separated"}


def test_convex_cube_matches_the_box():
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * HALF
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                      [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    rng = np.random.default_rng(11)
    for _ in range(10):
        T = pose(rng.uniform(-0.5, 0.5, 3), random_rotation(rng))
        c = T[:3, :3] @ (rng.uniform(1.2, 2.0, 3) * rng.choice([-1, 1], 3) * HALF) + T[:3, 3]
        sphere = Body(Sphere(0.05), pose(c))
        d_convex = signed_distance(Body(Convex(corners, faces), T), sphere)[0]
        assert d_convex == pytest.approx(box_signed_distance(T, HALF, c) - 0.05, abs=1e-6)


def test_normal_when_the_witnesses_coincide_is_the_centre_line():
    a, b = Body(Sphere(0.1), pose([0, 0, 0])), Body(Sphere(0.1), pose([0.0, 0.3, 0.0]))
    np.testing.assert_allclose(normal(0.0, np.zeros(3), np.zeros(3), a, b), [0, 1, 0])


def test_a_fresh_result_per_query():
    # a reused python-fcl DistanceResult keeps the earlier minimum: the far pair after the near one must be far
    a = Body(Sphere(0.1), pose([0, 0, 0]))
    assert signed_distance(a, Body(Sphere(0.1), pose([0.25, 0, 0])))[0] == pytest.approx(0.05)
    d, _, pb = signed_distance(a, Body(Sphere(0.1), pose([2.0, 0, 0])))
    assert d == pytest.approx(1.8)
    np.testing.assert_allclose(pb, [1.9, 0, 0], atol=1e-9)


# ---------------------------------------------------------------------------- against PyBullet
def test_signed_distance_agrees_with_pybullet_closest_points():
    """PyBullet's getClosestPoints on the same shapes and poses. Its boxes and cylinders carry a collision margin
    (getDynamicsInfo reports 0.001 m; spheres and capsules report their radius, which is their whole shape) that
    rounds their edges and corners: with it these pairs differed by up to 8.8e-4 m (box-cylinder; box-box 7.4e-4).
    Set to 0, the worst disagreement measured over these 120 pairs is 1.16e-5 m for the separated ones
    (cylinder-cylinder and capsule-cylinder: GJK's tolerance; sphere, capsule, box-sphere and box-box pairs agree to
    ~1e-16) and 1.04e-5 m for the overlapping ones (cylinder-sphere); asserted within 3x of those."""
    shapes = [Sphere(0.12), Box((0.3, 0.2, 0.5)), Capsule(0.08, 0.4), Cylinder(0.1, 0.3)]
    cid = p.connect(p.DIRECT)
    try:
        def create(s, T):
            if s.kind == "box":
                kw = dict(shapeType=p.GEOM_BOX, halfExtents=[0.5 * v for v in s.size])
            else:
                kw = dict(shapeType={"sphere": p.GEOM_SPHERE, "capsule": p.GEOM_CAPSULE, "cylinder": p.GEOM_CYLINDER}
                          [s.kind], radius=s.r, height=getattr(s, "length", 0.0))
            col = p.createCollisionShape(**kw, physicsClientId=cid)
            quat = quaternion(T[:3, :3])
            body = p.createMultiBody(baseMass=0, baseCollisionShapeIndex=col, basePosition=T[:3, 3].tolist(),
                                     baseOrientation=quat, physicsClientId=cid)
            p.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=cid)
            assert p.getDynamicsInfo(body, -1, physicsClientId=cid)[-1] == (s.r if s.kind in ("sphere", "capsule")
                                                                            else 0.0)
            return body

        rng = np.random.default_rng(2024)
        worst = {True: 0.0, False: 0.0}
        kinds = set()
        for i in range(120):
            sa, sb = shapes[i % 4], shapes[(i // 4) % 4]
            Ta = pose(rng.uniform(-0.2, 0.2, 3), random_rotation(rng))
            # mostly separated: b 0.35-0.8 m away, every 10th pair close enough to overlap
            u = rng.normal(size=3)
            Tb = pose(Ta[:3, 3] + u / np.linalg.norm(u) * (rng.uniform(0.0, 0.2) if i % 10 == 0 else
                                                          rng.uniform(0.35, 0.8)), random_rotation(rng))
            ba, bb = create(sa, Ta), create(sb, Tb)
            d_pb = min(c[8] for c in p.getClosestPoints(ba, bb, 10.0, physicsClientId=cid))
            d = signed_distance(Body(sa, Ta), Body(sb, Tb))[0]
            assert (d > 0) == (d_pb > 0), (sa, sb, d, d_pb)
            worst[d > 0] = max(worst[d > 0], abs(d - d_pb))
            kinds.add((sa.kind, sb.kind, d > 0))
            p.removeBody(ba, physicsClientId=cid)
            p.removeBody(bb, physicsClientId=cid)
    finally:
        p.disconnect(cid)
    assert len({k[:2] for k in kinds if k[2]}) == 16 and any(not k[2] for k in kinds)
    assert worst[True] < 3.5e-5, worst
    assert worst[False] < 3.2e-5, worst


def quaternion(R: np.ndarray) -> list[float]:
    """PyBullet's (x, y, z, w) of a rotation matrix (Shepperd)."""
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i], q[j], q[k] = 0.25 * s, (R[j, i] + R[i, j]) / s, (R[k, i] + R[i, k]) / s
    return q


def test_quaternion_helper_round_trips_through_pybullet():
    rng = np.random.default_rng(1)
    for _ in range(20):
        R = random_rotation(rng)
        np.testing.assert_allclose(np.reshape(p.getMatrixFromQuaternion(quaternion(R)), (3, 3)), R, atol=1e-12)


# ---------------------------------------------------------------------------- obstacle motions
START = pose([1.0, 0.0, 0.5], rot([0, 1, 1], 0.7))
# the waypoint path from (1, 0, 0.5): +y 1 m, then -x 2 m; at 0.5 m/s the legs take 2 s and 4 s
POINTS = [[1.0, 1.0, 0.5], [-1.0, 1.0, 0.5]]

MOTION_CASES = {
    "static": ("static", {}),
    "linear": ("linear", {"velocity": [0.1, -0.2, 0.05]}),
    "circular": ("circular", {"center": [0.2, 0.3, 0.0], "axis": [0.3, -0.2, 1.0], "speed": 0.4}),
    "loop": ("waypoints", {"points": POINTS, "speed": 0.5, "loop": True}),
    "pingpong": ("waypoints", {"points": POINTS, "speed": 0.5, "loop": False}),
}
# mid-segment times (the loop's closing leg, length sqrt(5), runs t = 6 .. 6 + 2 sqrt(5); ping-pong's turn is at 6)
TIMES = [0.3, 0.7, 3.1, 5.0, 7.3, 9.5, 11.4, 13.0, 27.3]


@pytest.mark.parametrize("name", list(MOTION_CASES))
def test_point_velocity_matches_finite_differences_of_the_pose(name):
    kind, params = MOTION_CASES[name]
    m = make_motion(kind, START, **params)
    local = np.array([[0.0, 0.0, 0.0, 1.0], [0.3, -0.1, 0.2, 1.0], [-0.5, 0.4, 0.0, 1.0]])  # points on the obstacle
    h = 1e-6
    for t in TIMES:
        if kind == "waypoints":  # central differences across a corner would average two segments' velocities
            s = (m.speed * t) % (m.speed * m.period)  # arc length along one round
            assert np.min(np.abs(s - m.arc)) > 1e-3, t
        world = (m.pose(t) @ local.T).T[:, :3]
        fd = ((m.pose(t + h) @ local.T).T[:, :3] - (m.pose(t - h) @ local.T).T[:, :3]) / (2 * h)
        np.testing.assert_allclose(m.point_velocity(t, world), fd, atol=1e-7)
        for x, v in zip(world, fd):
            np.testing.assert_allclose(m.point_velocity(t, x), v, atol=1e-7)
        np.testing.assert_allclose(m.pose(t)[:3, :3], START[:3, :3], atol=1e-15)  # translation only
        assert np.array_equal(m.pose(t)[3], [0, 0, 0, 1])


@pytest.mark.parametrize("name", list(MOTION_CASES))
def test_every_motion_is_at_its_start_at_time_zero(name):
    kind, params = MOTION_CASES[name]
    np.testing.assert_allclose(make_motion(kind, START, **params).pose(0.0), START, rtol=0, atol=1e-15)


def test_static_and_linear_poses():
    s = Static(START)
    np.testing.assert_array_equal(s.pose(12.5), START)
    np.testing.assert_array_equal(s.point_velocity(3.0, [1, 2, 3]), np.zeros(3))
    v = np.array([0.1, -0.2, 0.05])
    m = Linear(START, v)
    expected = START.copy()
    expected[:3, 3] += 2.5 * v
    np.testing.assert_allclose(m.pose(2.5), expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(m.point_velocity(2.5, [[0, 0, 0], [5, 5, 5]]), [v, v])


def test_circular_motion_keeps_its_radius_plane_and_speed():
    center, axis, speed = np.array([0.2, 0.3, 0.0]), np.array([0.3, -0.2, 1.0]), 0.4
    m = Circular(START, center, axis, speed)
    a = axis / np.linalg.norm(axis)
    p0 = START[:3, 3]
    # the radius: the start position's distance from the axis line
    radius = np.linalg.norm(np.cross(p0 - center, a))
    assert m.radius == pytest.approx(radius)
    period = 2 * math.pi * radius / speed
    for t in np.linspace(0.0, 2 * period, 37):
        o = m.pose(t)[:3, 3]
        v = m.point_velocity(t, o)
        assert np.linalg.norm(o - center) == pytest.approx(np.linalg.norm(p0 - center), abs=1e-12)
        assert (o - p0) @ a == pytest.approx(0.0, abs=1e-12)  # in the plane through the start, square to the axis
        assert np.linalg.norm(v) == pytest.approx(speed, abs=1e-12)
        assert np.cross(o - center, v) @ a > 0.0  # counter-clockwise seen from the axis' tip
    np.testing.assert_allclose(m.pose(period), START, atol=1e-12)
    np.testing.assert_allclose(m.pose(period / 2)[:3, 3], 2 * (center + ((p0 - center) @ a) * a) - p0, atol=1e-12)


def test_waypoints_positions_and_velocities_along_the_path():
    loop = Waypoints(START, POINTS, 0.5, loop=True)
    pong = Waypoints(START, POINTS, 0.5, loop=False)
    close = 2 * math.sqrt(5.0)  # the loop's closing leg takes sqrt(5) m / 0.5 m/s
    assert loop.period == pytest.approx(6.0 + close)
    assert pong.period == pytest.approx(12.0)
    cases = [
        (loop, 1.0, [1.0, 0.5, 0.5], [0, 0.5, 0]),
        (loop, 4.0, [0.0, 1.0, 0.5], [-0.5, 0, 0]),
        (loop, 6.0 + close / 2, [0.0, 0.5, 0.5], 0.5 * np.array([2.0, -1.0, 0.0]) / math.sqrt(5.0)),
        (loop, 6.0 + close + 1.0, [1.0, 0.5, 0.5], [0, 0.5, 0]),  # round again
        (pong, 8.0, [0.0, 1.0, 0.5], [0.5, 0, 0]),  # coming back
        (pong, 11.0, [1.0, 0.5, 0.5], [0, -0.5, 0]),
        (pong, 13.0, [1.0, 0.5, 0.5], [0, 0.5, 0]),  # out again
    ]
    for m, t, position, velocity in cases:
        np.testing.assert_allclose(m.pose(t)[:3, 3], position, atol=1e-12)
        np.testing.assert_allclose(m.point_velocity(t, [9.0, 9.0, 9.0]), velocity, atol=1e-12)
    # continuous through the corners and turns, where the velocity jumps: at the corner itself, the next leg's
    for m, t, after in [(loop, 2.0, [-0.5, 0, 0]), (loop, 6.0, 0.5 * np.array([2.0, -1.0, 0.0]) / math.sqrt(5.0)),
                        (loop, 6.0 + close, [0, 0.5, 0]), (pong, 6.0, [0.5, 0, 0]), (pong, 12.0, [0, 0.5, 0])]:
        np.testing.assert_allclose(m.pose(t + 1e-9)[:3, 3], m.pose(t - 1e-9)[:3, 3], atol=1e-8)
        np.testing.assert_allclose(m.point_velocity(t + 1e-9, np.zeros(3)), after, atol=1e-12)
    np.testing.assert_allclose(loop.point_velocity(2.0, np.zeros(3)), [-0.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pong.point_velocity(6.0, np.zeros(3)), [0.5, 0, 0], atol=1e-12)


def test_waypoints_one_point_and_a_repeated_point():
    one = Waypoints(START, [[1.0, 2.0, 0.5]], 1.0, loop=True)  # out and back along the same line
    np.testing.assert_allclose(one.pose(3.0)[:3, 3], [1.0, 1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(one.point_velocity(3.0, np.zeros(3)), [0, -1, 0], atol=1e-12)
    closed = Waypoints(START, [*POINTS, START[:3, 3]], 0.5, loop=True)  # the start listed again: the same loop
    ref = Waypoints(START, POINTS, 0.5, loop=True)
    for t in (1.0, 4.0, 9.0, 20.0):
        np.testing.assert_allclose(closed.pose(t), ref.pose(t), atol=1e-12)
        np.testing.assert_allclose(closed.point_velocity(t, np.zeros(3)), ref.point_velocity(t, np.zeros(3)))


@pytest.mark.parametrize("name", list(MOTION_CASES))
def test_distance_rate_of_a_moving_obstacle_is_the_normal_dot_its_point_velocity(name):
    # the d sigma / dt of a still link (a capsule) and a moving obstacle (a sphere) is n . point_velocity(t, p_b),
    # against central differences of the distance itself (a closed-form pair, exact to rounding)
    kind, params = MOTION_CASES[name]
    m = make_motion(kind, START, **params)
    link = Body(Capsule(0.05, 0.6), pose([-1.5, -1.5, 0.0], rot([1, 0, 0], 0.4)))
    obstacle = Body(Sphere(0.1))
    h = 1e-6
    for t in TIMES[1:6]:
        obstacle.place(m.pose(t))
        d, pa, pb = signed_distance(link, obstacle)
        assert d > 0.0
        rate = normal(d, pa, pb, link, obstacle) @ m.point_velocity(t, pb)
        obstacle.place(m.pose(t + h))
        plus = signed_distance(link, obstacle)[0]
        obstacle.place(m.pose(t - h))
        minus = signed_distance(link, obstacle)[0]
        assert rate == pytest.approx((plus - minus) / (2 * h), abs=1e-7)


BAD_MOTIONS = [
    ("spiral", {}, "unknown obstacle motion 'spiral'"),
    ("static", {"velocity": [0, 0, 0]}, r"unknown \['velocity'\]"),
    ("linear", {}, r"missing \['velocity'\]"),
    ("linear", {"velocity": [0, 0, 0], "speed": 1.0}, r"unknown \['speed'\]"),
    ("linear", {"velocity": [np.nan, 0, 0]}, "obstacle motion velocity must be finite"),
    ("linear", {"velocity": [0, 0]}, r"obstacle motion velocity must have shape \(3\)"),
    ("linear", {"velocity": "fast"}, "obstacle motion velocity must be finite numbers"),
    ("circular", {"center": [0, 0, 0], "axis": [0, 0, 1]}, r"missing \['speed'\]"),
    ("circular", {"center": [0, 0, 0], "axis": [0, 0, 1], "speed": 0.0}, "obstacle motion speed must be a positive"),
    ("circular", {"center": [0, 0, 0], "axis": [0, 0, 1], "speed": -1.0}, "obstacle motion speed"),
    ("circular", {"center": [0, 0, 0], "axis": [0, 0, 1], "speed": np.inf}, "obstacle motion speed"),
    ("circular", {"center": [0, 0, 0], "axis": [0, 0, 0], "speed": 1.0}, "obstacle motion axis must be a non-zero"),
    ("circular", {"center": [0, 0, np.inf], "axis": [0, 0, 1], "speed": 1.0}, "obstacle motion center must be fin"),
    ("circular", {"center": [1, 0, 0], "axis": [0, 0, 1], "speed": 1.0}, "start position .* on the circle's axis"),
    ("circular", {"center": [1, 0, -3], "axis": [0, 0, 2], "speed": 1.0}, "on the circle's axis"),
    ("waypoints", {"points": np.zeros((0, 3)), "speed": 1.0}, "obstacle motion points must hold at least 1"),
    ("waypoints", {"points": [[0, 0], [1, 1]], "speed": 1.0}, r"obstacle motion points must have shape \(any, 3\)"),
    ("waypoints", {"points": [[1, 0, 0.5]], "speed": 1.0}, "obstacle motion points all coincide with the start"),
    ("waypoints", {"points": POINTS, "speed": 0}, "obstacle motion speed"),
    ("waypoints", {"points": POINTS, "speed": 1.0, "loop": "yes"}, "obstacle motion loop must be True or False"),
    ("waypoints", {"points": POINTS}, r"missing \['speed'\]"),
]


@pytest.mark.parametrize("kind,params,match", BAD_MOTIONS)
def test_bad_motions_raise_naming_the_key(kind, params, match):
    with pytest.raises(ValueError, match=match):
        make_motion(kind, pose([1.0, 0.0, 0.5]), **params)


@pytest.mark.parametrize("start,match", [
    (np.eye(3), r"obstacle motion start must have shape \(4, 4\)"),
    (pose([np.nan, 0, 0]), "obstacle motion start must be finite"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "obstacle motion start must be a rigid transform"),
    (np.diag([-1.0, 1.0, 1.0, 1.0]), "obstacle motion start must be a rigid transform"),
    (np.vstack([np.eye(4)[:3], [0, 0, 1, 1]]), "obstacle motion start must be a rigid transform"),
])
def test_bad_start_poses_raise(start, match):
    for kind, params in MOTION_CASES.values():
        with pytest.raises(ValueError, match=match):
            make_motion(kind, start, **params)


def test_motions_keep_their_own_copies():
    start, v = START.copy(), np.array([0.1, 0.0, 0.0])
    m = Linear(start, v)
    start[0, 3], v[0] = 99.0, 99.0
    np.testing.assert_allclose(m.pose(1.0)[:3, 3], START[:3, 3] + [0.1, 0, 0])
    with pytest.raises(ValueError):
        m.start[0, 3] = 5.0  # read-only


# ---------------------------------------------------------------------------- shapes' input checks
@pytest.mark.parametrize("build,match", [
    (lambda: Sphere(0.0), "sphere radius must be a positive"),
    (lambda: Sphere(-0.1), "sphere radius"),
    (lambda: Sphere(float("nan")), "sphere radius"),
    (lambda: Box((0.1, 0.0, 0.2)), "box size along y must be a positive"),
    (lambda: Box((0.1, 0.2)), r"box size must have shape \(3\)"),
    (lambda: Box((0.1, np.inf, 0.2)), "box size has non-finite entries"),
    (lambda: Cylinder(0.1, 0.0), "cylinder length must be a positive"),
    (lambda: Cylinder(-0.1, 1.0), "cylinder radius"),
    (lambda: Capsule(0.0, 1.0), "capsule radius"),
    (lambda: Capsule(0.1, -1.0), "capsule length must be a finite number >= 0"),
    (lambda: make("cone", r=1.0), "unknown shape 'cone'"),
    (lambda: make("sphere", radius=1.0), r"unknown \['radius'\]"),
    (lambda: make("box"), r"missing \['size'\]"),
    (lambda: make("capsule", r=0.1), r"missing \['length'\]"),
    (lambda: make("cylinder", r=0.1, length=0.0), "cylinder length"),
    (lambda: Convex(np.eye(3), np.array([[0, 1, 2]] * 4)), "convex vertices: a polytope needs at least 4, got 3"),
    (lambda: Convex(np.vstack([np.eye(3), np.zeros(3)]), np.array([[0, 1, 2]] * 3)), "convex faces"),
    (lambda: Convex(np.vstack([np.eye(3), np.zeros(3)]), np.array([[0, 1, 4]] * 4)), "convex faces"),
])
def test_bad_shapes_raise_naming_the_value(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_make_builds_each_kind_with_its_sizes():
    assert make("sphere", r=0.2) == Sphere(0.2)
    assert make("box", size=[0.1, 0.2, 0.3]) == Box((0.1, 0.2, 0.3))
    assert make("cylinder", r=0.1, length=0.5) == Cylinder(0.1, 0.5)
    assert make("capsule", r=0.1, length=0.0) == Capsule(0.1, 0.0)  # a capsule of length 0 is a sphere
