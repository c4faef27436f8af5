"""Headless rendering of smgym scenes: camera images, constraint drawings, moving shapes, errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from matplotlib.path import Path as Polygon

from smgym.constraints import ConstraintSet, HalfSpace, Motion, Sphere
from smgym.control.paths import FigureEight, ModifiedHelix
from smgym.envs.bullet_arm import BulletArm
from smgym.envs.render import Camera, SceneDrawing, path_polyline
from smgym.scenario import load

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "envs" / "robots"


@pytest.fixture(scope="module")
def puma():
    return load("paper-puma560")


@pytest.fixture(scope="module")
def six_r():
    return load("paper-6r")


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    if p.isConnected(physicsClientId=cid):
        p.disconnect(physicsClientId=cid)


def load_arm(client: int, scenario) -> BulletArm:
    """The scenario's arm at q0, from the generated URDFs in envs/robots."""
    stem = "puma560" if scenario.name == "paper-puma560" else "planar6r"
    arm = BulletArm(client, ROBOTS / f"{stem}.urdf", scenario.robot)
    arm.reset(np.asarray(scenario.q0, dtype=float))
    return arm


def puma_camera(scenario, **kw) -> Camera:
    pts = np.vstack([path_polyline(scenario.reference), [[0.9, 0.4, 0.8], [-0.3, -0.5, -0.6]]])
    return Camera.default_for(pts, **kw)


def six_r_camera(**kw) -> Camera:
    return Camera.default_for(np.array([[3.0, 3.0, 0.0], [-3.0, -3.0, 0.0]]), **kw)


def projected_square(camera: Camera, origin, u, v, half: float) -> Polygon:
    """The image polygon of the square origin +/- half u +/- half v (world units)."""
    origin, u, v = (np.asarray(x, dtype=float) for x in (origin, u, v))
    corners = [origin + half * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return Polygon(camera.project(np.array(corners)))


def pixel_grid(camera: Camera) -> np.ndarray:
    rows, cols = np.mgrid[0:camera.height, 0:camera.width]
    return np.c_[cols.ravel() + 0.5, rows.ravel() + 0.5]


# ---------------------------------------------------------------------------------------------- camera
def test_capture_returns_an_rgb_image_of_the_scene(client, puma):
    load_arm(client, puma)
    for w, h in ((480, 360), (240, 180)):
        img = puma_camera(puma, width=w, height=h).capture(client)
        assert img.shape == (h, w, 3) and img.dtype == np.uint8
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # the arm, shaded, on the background


def test_project_hits_the_body_at_a_point(client):
    camera = Camera((0.2, -0.1, 0.3), 2.0, 30.0, -40.0, width=320, height=240)
    point = np.array([0.5, 0.2, 0.1])
    vs = p.createVisualShape(p.GEOM_SPHERE, radius=0.03, physicsClientId=client)
    body = p.createMultiBody(0, -1, vs, point.tolist(), physicsClientId=client)
    seg = np.reshape(p.getCameraImage(320, 240, camera.view_matrix, camera.projection_matrix,
                                      renderer=p.ER_TINY_RENDERER, physicsClientId=client)[4], (240, 320))
    col, row = camera.project(point[None])[0]
    assert seg[int(row), int(col)] == body
    assert np.isnan(camera.project(np.array([[10.0, -30.0, 20.0]]))).all()  # behind the camera


def test_default_for_frames_every_point(puma, six_r):
    pts = path_polyline(puma.reference)
    camera = Camera.default_for(pts)
    assert camera.pitch == -30.0
    uv = camera.project(pts)
    assert np.all((uv >= 0) & (uv <= [camera.width, camera.height]))
    planar_pts = path_polyline(six_r.reference)
    top = Camera.default_for(planar_pts, width=240, height=180)
    assert top.pitch == pytest.approx(-89.9) and top.yaw == 0.0
    uv = top.project(planar_pts)
    assert np.all((uv >= 0) & (uv <= [240, 180]))
    x_right = top.project(np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]))
    assert x_right[0, 0] > x_right[1, 0] and x_right[2, 1] < x_right[3, 1]  # x to the right, y up
    with pytest.raises(ValueError, match="at least one point"):
        Camera.default_for(np.zeros((0, 3)))


def test_from_config_checks_keys_and_values():
    cam = Camera.from_config({"target": [0, 0, 0.5], "distance": 2, "yaw": 45, "pitch": -30, "width": 64})
    assert cam.target == (0.0, 0.0, 0.5) and cam.width == 64 and cam.height == 360
    with pytest.raises(ValueError, match="unknown keys \\['zoom'\\]") as err:
        Camera.from_config({"target": [0, 0, 0], "distance": 2, "yaw": 0, "pitch": -30, "zoom": 2})
    for key in Camera.keys():
        assert repr(key) in str(err.value)
    with pytest.raises(ValueError, match="missing keys \\['yaw', 'pitch'\\]"):
        Camera.from_config({"target": [0, 0, 0], "distance": 2})
    with pytest.raises(ValueError, match="distance"):
        Camera.from_config({"target": [0, 0, 0], "distance": -2, "yaw": 0, "pitch": -30})
    with pytest.raises(ValueError, match="width"):
        Camera.from_config({"width": 0}, base=cam)
    with pytest.raises(ValueError, match="target"):
        Camera.from_config({"target": [0, 0]}, base=cam)
    with pytest.raises(ValueError, match="far"):
        Camera.from_config({"near": 5.0, "far": 1.0}, base=cam)
    assert Camera.from_config({"yaw": 10}, base=cam).yaw == 10.0


# ---------------------------------------------------------------------------------------------- drawing
def test_puma_planes_change_the_pixels_of_their_squares(client, puma):
    load_arm(client, puma)
    camera = puma_camera(puma)
    before = camera.capture(client).astype(int)
    extent = 0.8
    drawing = SceneDrawing(client, puma.constraints, extent=extent)
    after = camera.capture(client, drawing).astype(int)
    changed = np.abs(after - before).sum(axis=2).ravel() > 6
    pix = pixel_grid(camera)
    x, y, z = np.eye(3)
    planes = [((0.0, 0.05, 0.0), x, z), ((0.0, -0.32, 0.0), x, z), ((0.645, 0.0, 0.0), y, z)]
    inner = np.zeros(len(pix), bool)
    outer = np.zeros(len(pix), bool)
    for origin, u, v in planes:
        inner |= projected_square(camera, origin, u, v, 0.95 * extent).contains_points(pix)
        outer |= projected_square(camera, origin, u, v, 1.05 * extent).contains_points(pix)
    # inside the squares almost every pixel is tinted (the arm hides part of the far plane y = 0.05) ...
    assert changed[inner].mean() > 0.8
    # ... and outside them nothing changes
    assert changed[~outer].mean() < 0.001
    # the near plane y = -0.32 alone: where it is the only square, the tint is the plane's blue over the scene
    only_b = projected_square(camera, *planes[1], 0.95 * extent).contains_points(pix)
    for origin, u, v in (planes[0], planes[2]):
        only_b &= ~projected_square(camera, origin, u, v, 1.05 * extent).contains_points(pix)
    assert only_b.sum() > 500
    tint = (after - before).reshape(-1, 3)[only_b & changed].mean(axis=0)
    assert tint[2] > tint[0] and tint[2] > tint[1]  # blue moves up relative to red and green
    # without the blending pass the planes are opaque: the arm behind the near planes disappears
    opaque = camera.capture(client).astype(int)
    assert np.abs(opaque - after).sum(axis=2).ravel()[inner].mean() > 10


def test_6r_circles_tint_keep_in_green_and_keep_out_red(client, six_r):
    load_arm(client, six_r)
    camera = six_r_camera()
    before = camera.capture(client).astype(int)
    background = before[0, 0]
    drawing = SceneDrawing(client, six_r.constraints, extent=3.0)
    after = camera.capture(client, drawing).astype(int)
    ang = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    ring = np.c_[np.cos(ang), np.sin(ang), np.zeros_like(ang)]
    for radius, kind in ((1.0, "out"), (2.25, "in"), (2.8, "none")):
        uv = camera.project(radius * ring).astype(int)
        free = np.all(before[uv[:, 1], uv[:, 0]] == background, axis=1)  # not covered by the arm
        assert free.sum() > 24
        colour = after[uv[free, 1], uv[free, 0]]
        if kind == "none":
            assert np.all(colour == background)
        elif kind == "out":  # the keep-out disc (r < 2) lies over the keep-in one
            assert np.all(colour[:, 0] > colour[:, 1] + 20)
        else:
            assert np.all(colour[:, 1] > colour[:, 0] + 20)


def test_sphere_colours_by_side(client, puma):
    center_out, center_in = np.array([0.5, -0.2, 0.1]), np.array([-0.4, 0.3, 0.1])
    cons = ConstraintSet(puma.robot, [Sphere(["p6"], center_out, 0.15, inside=False),
                                      Sphere(["p4"], center_in, 0.15, inside=True)])
    camera = Camera((0.0, 0.0, 0.1), 2.5, 30.0, -30.0, width=240, height=180)
    before = camera.capture(client).astype(int)
    drawing = SceneDrawing(client, cons, extent=1.0)
    after = camera.capture(client, drawing).astype(int)
    (c_out, r_out), (c_in, r_in) = camera.project(np.array([center_out, center_in])).astype(int)
    red, green = after[r_out, c_out] - before[r_out, c_out], after[r_in, c_in] - before[r_in, c_in]
    assert red[0] > red[1] + 20 and green[1] > green[0] + 20
    assert np.array_equal(after[0, 0], before[0, 0])


def test_distinct_geometries_make_one_body_each(client, puma, six_r):
    base = p.getNumBodies(physicsClientId=client)
    pts = path_polyline(puma.reference, 50)
    d = SceneDrawing(client, puma.constraints, extent=0.8, path_points=pts, goal=True)  # 18 rows, 3 planes
    assert len(d.constraint_bodies) == 3 and len(d.path_bodies) == 1 and d.goal_body is not None
    assert p.getNumBodies(physicsClientId=client) - base == 3 + 1 + 1 == len(d)
    for b in d.bodies:
        assert p.getCollisionShapeData(b, -1, physicsClientId=client) == ()
        assert p.getDynamicsInfo(b, -1, physicsClientId=client)[0] == 0.0
    d.remove()
    assert p.getNumBodies(physicsClientId=client) == base and d.bodies == []
    d.remove()  # again: nothing to do

    # dots after bodies were removed (PyBullet reuses their ids): one body per point, all of them ours
    d = SceneDrawing(client, six_r.constraints, extent=3.0, path_points=pts, path_style="dots")  # 6 + 1 circles
    assert len(d.constraint_bodies) == 2 and len(d.path_bodies) == len(pts) and d.goal_body is None
    assert p.getNumBodies(physicsClientId=client) - base == 2 + len(pts)
    assert len(set(d.bodies)) == len(d.bodies)
    dots = np.array([p.getBasePositionAndOrientation(b, physicsClientId=client)[0] for b in d.path_bodies])
    assert np.allclose(np.sort(dots, axis=0), np.sort(pts, axis=0))
    d.remove()
    assert p.getNumBodies(physicsClientId=client) == base

    # keep-in and keep-out of one geometry differ; the same plane written twice is drawn once
    cons = ConstraintSet(puma.robot, [
        HalfSpace(["p2", "p3"], (0, 2, 0), 0.1), HalfSpace(["p4"], (0, 1, 0), 0.05, names=["again"]),
        HalfSpace(["p5"], (0, 1, 0), 0.06, names=["other"]),
        Sphere(["p6"], (0.3, 0, 0), 0.2, inside=False), Sphere(["p5"], (0.3, 0, 0), 0.2, inside=True, names=["in"]),
    ])
    d = SceneDrawing(client, cons, extent=1.0)
    assert len(d.constraint_bodies) == 4


def test_plane_square_lies_in_its_plane_about_the_projected_center(client, puma):
    cons = ConstraintSet(puma.robot, [HalfSpace(["p6"], (1.0, 1.0, 0.0), 0.5)])
    d = SceneDrawing(client, cons, extent=0.5, center=(1.0, 0.0, 0.2))
    pos, quat = p.getBasePositionAndOrientation(d.constraint_bodies[0], physicsClientId=client)
    n = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    assert float(n @ pos) == pytest.approx(0.5 / math.sqrt(2))  # on n^T x = offset (offset normalised with n)
    assert np.allclose(pos, np.array([1.0, 0.0, 0.2]) - (n @ [1.0, 0.0, 0.2] - 0.5 / math.sqrt(2)) * n)
    box_z = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)[:, 2]
    assert np.allclose(box_z, n)
    half = p.getVisualShapeData(d.constraint_bodies[0], physicsClientId=client)[0][3]
    assert half[0] == pytest.approx(1.0) and half[1] == pytest.approx(1.0)  # full sides 2 * extent


def test_moving_constraints_follow_update(client, puma):
    sphere_motion = Motion(velocity=(0.1, 0.0, 0.0), amplitude=(0.0, 0.0, 0.05), omega=2.0)
    plane_motion = Motion(velocity=(0.3, 0.2, 0.0))  # only the normal part (y) moves the square
    cons = ConstraintSet(puma.robot, [
        Sphere(["p6"], (0.5, 0.0, 0.0), 0.1, inside=False, motion=sphere_motion),
        HalfSpace(["p6"], (0, 1, 0), 0.05, motion=plane_motion),
        Sphere(["p4"], (0.0, 0.0, 0.0), 1.5, inside=True, names=["still"]),
    ])
    d = SceneDrawing(client, cons, extent=1.0)
    moving_sphere, still, plane = d.constraint_bodies  # the set groups the spheres, then the half-space
    assert d.moving

    def pos(body):
        return np.array(p.getBasePositionAndOrientation(body, physicsClientId=client)[0])

    d.update(2.0)
    assert np.allclose(pos(moving_sphere), [0.5 + 0.2, 0.0, 0.05 * math.sin(4.0)])
    assert np.allclose(pos(plane), [0.0, 0.05 + 0.4, 0.0])
    assert np.allclose(pos(still), 0.0)
    d.update(0.0)
    assert np.allclose(pos(moving_sphere), [0.5, 0.0, 0.0]) and np.allclose(pos(plane), [0.0, 0.05, 0.0])


def test_static_update_does_no_work_and_goal_moves(client, puma):
    d = SceneDrawing(client, puma.constraints, extent=0.8, goal=True)
    assert not d.moving
    d.set_goal((0.6, -0.1, 0.05))
    got = p.getBasePositionAndOrientation(d.goal_body, physicsClientId=client)[0]
    assert np.allclose(got, (0.6, -0.1, 0.05))
    with pytest.raises(ValueError, match="no goal marker"):
        SceneDrawing(client, puma.constraints, extent=0.8).set_goal((0.0, 0.0, 0.0))
    p.disconnect(physicsClientId=client)
    d.update(1.0)  # nothing moves: no PyBullet call, so no error either


def test_dead_client_raises_runtime_error(client, puma):
    cons = ConstraintSet(puma.robot, [Sphere(["p6"], (0.5, 0, 0), 0.1, inside=False, motion=Motion((0.1, 0, 0)))])
    d = SceneDrawing(client, cons, extent=1.0, goal=True)
    camera = Camera((0, 0, 0), 2.0, 0.0, -30.0, width=32, height=24)
    p.disconnect(physicsClientId=client)
    with pytest.raises(RuntimeError, match="not connected"):
        camera.capture(client)
    with pytest.raises(RuntimeError, match="not connected"):
        SceneDrawing(client, cons, extent=1.0)
    with pytest.raises(RuntimeError, match="not connected"):
        d.update(1.0)
    with pytest.raises(RuntimeError, match="not connected"):
        d.set_goal((0, 0, 0))
    with pytest.raises(RuntimeError, match="not connected"):
        d.remove()


def test_bad_arguments_are_named(client, puma):
    with pytest.raises(ValueError, match="extent"):
        SceneDrawing(client, puma.constraints, extent=0.0)
    with pytest.raises(ValueError, match="path_points"):
        SceneDrawing(client, puma.constraints, extent=1.0, path_points=np.zeros((4, 2)))
    with pytest.raises(ValueError, match="path_style"):
        SceneDrawing(client, puma.constraints, extent=1.0, path_style="zigzag")
    with pytest.raises(ValueError, match="alpha"):
        SceneDrawing(client, puma.constraints, extent=1.0, alpha=1.5)
    assert p.getNumBodies(physicsClientId=client) == 0  # nothing was left behind


# ---------------------------------------------------------------------------------------------- paths
def test_path_polyline_samples_the_whole_path():
    eight = FigureEight((0.5, -0.5), 2.0)
    pts = path_polyline(eight, 101)
    assert pts.shape == (101, 3) and np.all(pts[:, 2] == 0.0)
    assert np.allclose(pts[0, :2], eight(0.0)[0]) and np.allclose(pts[-1, :2], eight(eight.lambda_end)[0])
    assert np.allclose(pts[25, :2], eight(eight.lambda_end / 4)[0])
    helix = ModifiedHelix((0.6, -0.15, 0.1), 0.15, 0.0375)
    pts = path_polyline(helix)
    assert pts.shape == (200, 3) and np.allclose(pts[-1], helix(helix.lambda_end)[0])
    with pytest.raises(ValueError, match="count"):
        path_polyline(helix, 1)


def test_planar_scenes_draw_lines_as_flat_strips(client):
    from smgym.robots import planar

    robot = planar(3, 0.5)
    lines = ConstraintSet(robot, [HalfSpace(["p3"], (0.0, -1.0, 0.0), 0.1, names=["floor"]),
                                  HalfSpace(["p3"], (1.0, 0.0, 0.0), 1.2, names=["wall"])])
    for flat in (True, False):
        drawing = SceneDrawing(client, lines, extent=2.0, planar=flat)
        boxes = []  # world-axis sizes of the boxes (visual-only bodies have no AABB)
        for b in drawing.constraint_bodies:
            half = np.asarray(p.getVisualShapeData(b, physicsClientId=client)[0][3])
            R = np.asarray(p.getMatrixFromQuaternion(p.getBasePositionAndOrientation(b, physicsClientId=client)[1]))
            boxes.append(2 * np.abs(R.reshape(3, 3)) @ half)
        heights = [box[2] for box in boxes]
        if flat:  # thin in z, long along its line (x for y = -0.1, y for x = 1.2)
            assert max(heights) < 0.1 and boxes[0][0] > 3.9 and boxes[1][1] > 3.9
        else:  # walls rising 2 m on either side of z = 0
            assert min(heights) > 3.9
        drawing.remove()
