"""Tests for smgym.geometry.meshes (mesh files, convex hulls) and smgym.geometry.links (link shapes, self pairs).

Truth: the hull's defining properties (every point inside or on it, every face a supporting plane, a closed
surface of input points) and known polytopes; PyBullet for the link shapes: the scenario's URDF loaded as the
environments load it (``BulletArm``), its collision frames (``getCollisionShapeData``) and its signed distances
to probe spheres (``getClosestPoints``), per link.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from smgym.envs.bullet_arm import BulletArm, frames_from_poses
from smgym.geometry import Body, Sphere, signed_distance
from smgym.geometry.links import LINK_RADIUS, LinkShape, capsules, for_scenario, from_urdf_collisions, poses, self_pairs
from smgym.geometry.meshes import TOLERANCE, convex_hull, load_convex, read_vertices
from smgym.robots import from_urdf, planar
from smgym.robots.transforms import translation
from smgym.robots.urdf_export import to_urdf, write_urdf
from smgym.scenario import ScenarioError, load

# PyBullet's URDF importer gives every mesh hull (and the hulls it makes of URDF cylinders) a collision margin of
# 1 mm (gUrdfDefaultCollisionMargin): its distances are those of the hull grown by 1 mm. Spheres and capsules have
# none.
MARGIN = 0.001
PROBE = 0.03  # m: the probe spheres' radius


# ---------------------------------------------------------------------------------------------- hull helpers
def check_hull(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> None:
    """The defining properties of the convex hull (v, f) of ``points``."""
    scale = float(np.ptp(points, axis=0).max())
    # its vertices are input points
    d = np.linalg.norm(v[:, None] - points[None], axis=2).min(axis=1)
    assert d.max() == 0.0
    # every face's plane has every point on its inner side (outward normals, counter-clockwise from outside)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    area = np.linalg.norm(n, axis=1)
    assert area.min() > 0.0
    n /= area[:, None]
    h = points @ n.T - np.sum(n * a, axis=1)
    assert h.max() <= TOLERANCE * scale
    # a closed surface: every directed edge once, and its reverse on another face; Euler characteristic 2
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    directed = {tuple(e) for e in edges.tolist()}
    assert len(directed) == edges.shape[0]
    assert all((j, i) in directed for i, j in directed)
    assert v.shape[0] - len(directed) // 2 + f.shape[0] == 2
    # every vertex is on a face (none left over)
    assert set(np.unique(f).tolist()) == set(range(v.shape[0]))


def volume(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


CUBE = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])


def test_hull_of_a_cube_with_interior_and_surface_points():
    rng = np.random.default_rng(0)
    face_points = rng.uniform(0, 1, (60, 3))
    face_points[np.arange(60), rng.integers(0, 3, 60)] = rng.integers(0, 2, 60)  # on the cube's faces
    pts = np.concatenate([rng.uniform(0.0, 1.0, (300, 3)), face_points, CUBE, [[0.5, 0.0, 0.0]]])
    v, f = convex_hull(rng.permutation(pts))
    check_hull(pts, v, f)
    assert sorted(map(tuple, v.tolist())) == sorted(map(tuple, CUBE.tolist()))  # only the corners
    assert f.shape == (12, 3)
    assert volume(v, f) == pytest.approx(1.0, abs=1e-12)


def test_hull_of_a_tetrahedron():
    tet = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 4.0]])
    rng = np.random.default_rng(1)
    w = rng.dirichlet(np.ones(4), 200)  # convex combinations: inside
    pts = np.concatenate([w @ tet, tet])
    v, f = convex_hull(pts)
    check_hull(pts, v, f)
    assert sorted(map(tuple, v.tolist())) == sorted(map(tuple, tet.tolist()))
    assert f.shape == (4, 3)
    assert volume(v, f) == pytest.approx(4.0, rel=1e-12)  # 2 * 3 * 4 / 6


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("cloud", ["gaussian", "box", "sphere", "grid", "noisy grid", "slab"])
def test_hull_of_random_point_clouds(cloud, seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(5, 2000))
    if cloud == "gaussian":
        pts = rng.normal(size=(k, 3)) * rng.uniform(0.01, 10.0, 3) + rng.normal(size=3) * 100.0
    elif cloud == "box":
        pts = rng.uniform(-1.0, 1.0, (k, 3))
    elif cloud == "sphere":  # every point is extreme: all are hull vertices
        pts = rng.normal(size=(min(k, 400), 3))
        pts /= np.linalg.norm(pts, axis=1)[:, None]
    elif cloud == "grid":  # many coplanar and collinear points on the boundary
        g = np.linspace(-1.0, 1.0, 2 + seed)
        pts = np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3)
        pts = np.concatenate([pts, pts[:5]])  # duplicates too
    elif cloud == "noisy grid":  # nearly coplanar and collinear (as float32 mesh files): slivers if taken as exact
        g = np.linspace(0.0, 1.0, 4 + seed)
        pts = np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3)
        pts += rng.normal(size=pts.shape) * 10.0 ** rng.uniform(-12, -7)
    else:  # a slab 1e5 times thinner than wide
        pts = rng.uniform(-1.0, 1.0, (500, 3)) * (1.0, 1.0, 1e-5)
    v, f = convex_hull(pts)
    check_hull(pts, v, f)
    if cloud == "sphere":
        assert v.shape[0] == pts.shape[0]
    if cloud == "grid":
        assert v.shape[0] == 8 and volume(v, f) == pytest.approx(8.0, rel=1e-12)


def test_flat_and_tiny_clouds_are_errors():
    square = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 0]], dtype=float)
    with pytest.raises(ValueError, match="plane"):
        convex_hull(square, "my cloud")
    with pytest.raises(ValueError, match="line"):
        convex_hull(np.outer(np.linspace(0, 1, 7), [1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="at least|4 distinct"):
        convex_hull(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0]], dtype=float))
    with pytest.raises(ValueError, match="non-finite"):
        convex_hull(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]]))


# ---------------------------------------------------------------------------------------------- mesh files
def cube_triangles() -> np.ndarray:
    """The unit cube's 12 triangles (12, 3, 3)."""
    v, f = convex_hull(CUBE)
    return v[f]


def write_obj(path: Path, tris: np.ndarray) -> Path:
    v = tris.reshape(-1, 3)
    lines = ["# a cube", "o cube", "mtllib cube.mtl"] + [f"v {x} {y} {z}" for x, y, z in v] + ["vn 0 0 1"]
    lines += [f"f {3 * i + 1}//1 {3 * i + 2}//1 {3 * i + 3}//1" for i in range(tris.shape[0])]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ascii_stl(path: Path, tris: np.ndarray) -> Path:
    lines = ["solid cube"]
    for t in tris:
        lines += ["  facet normal 0 0 0", "    outer loop"] + [f"      vertex {x:e} {y:e} {z:e}" for x, y, z in t]
        lines += ["    endloop", "  endfacet"]
    path.write_text("\n".join(lines + ["endsolid cube"]) + "\n")
    return path


def write_binary_stl(path: Path, tris: np.ndarray, header: bytes = b"binary cube") -> Path:
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *t.ravel(), 0) for t in tris)
    path.write_bytes(header.ljust(80, b" ") + struct.pack("<I", tris.shape[0]) + body)
    return path


@pytest.mark.parametrize("writer", [write_obj, write_ascii_stl, write_binary_stl,
                                    lambda p, t: write_binary_stl(p, t, b"solid but binary")])
def test_mesh_files_give_the_scaled_hull(tmp_path, writer):
    suffix = ".obj" if writer is write_obj else ".stl"
    path = writer(tmp_path / f"cube{suffix}", cube_triangles())
    v = read_vertices(path)
    assert v.shape == (36, 3)
    assert sorted(set(map(tuple, v.tolist()))) == sorted(map(tuple, CUBE.tolist()))
    shape = load_convex(path, (0.1, 0.2, -0.3))  # a negative scale mirrors: still outward faces
    check_hull(CUBE * (0.1, 0.2, -0.3), shape.vertices, shape.faces)
    assert volume(shape.vertices, shape.faces) == pytest.approx(0.006, rel=1e-6)  # float32 corners in binary STL


def test_mesh_file_errors_name_the_file(tmp_path):
    with pytest.raises(ValueError, match="nowhere.obj.*does not exist"):
        load_convex(tmp_path / "nowhere.obj")
    with pytest.raises(ValueError, match=r"cube\.dae.*unknown format"):
        (tmp_path / "cube.dae").write_text("<COLLADA/>")
        load_convex(tmp_path / "cube.dae")
    flat = cube_triangles().copy()
    flat[..., 2] = 0.0
    with pytest.raises(ValueError, match=r"flat\.obj.*degenerate.*plane"):
        load_convex(write_obj(tmp_path / "flat.obj", flat))
    (tmp_path / "empty.obj").write_text("# nothing\nf 1 2 3\n")
    with pytest.raises(ValueError, match=r"empty\.obj has no vertices"):
        load_convex(tmp_path / "empty.obj")
    (tmp_path / "bad.obj").write_text("v 0 0 zero\n")
    with pytest.raises(ValueError, match=r"bad\.obj, line 1"):
        load_convex(tmp_path / "bad.obj")
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01" * 100)
    with pytest.raises(ValueError, match=r"junk\.stl: neither a binary STL"):
        load_convex(tmp_path / "junk.stl")
    with pytest.raises(ValueError, match="scale"):
        load_convex(write_obj(tmp_path / "cube.obj", cube_triangles()), (1.0, 0.0, 1.0))


# ---------------------------------------------------------------------------------------------- PyBullet
@pytest.fixture
def client():
    cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(cid)


def link_indices(cid: int, body: int) -> dict[str, int]:
    """URDF link name -> PyBullet link index (-1 for the base)."""
    out = {pb.getBodyInfo(body, physicsClientId=cid)[0].decode(): -1}
    for j in range(pb.getNumJoints(body, physicsClientId=cid)):
        out[pb.getJointInfo(body, j, physicsClientId=cid)[12].decode()] = j
    return out


def random_q(chain, rng: np.random.Generator) -> np.ndarray:
    lo = np.where(np.isfinite(chain.limits.lower), chain.limits.lower, -np.pi)
    hi = np.where(np.isfinite(chain.limits.upper), chain.limits.upper, np.pi)
    return rng.uniform(lo, hi)


def point_triangles(x: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distances (f,) from the point x (3,) to the triangles (a, b, c), (f, 3) each (Ericson's Voronoi regions)."""
    ab, ac, ap, bp, cp = b - a, c - a, x - a, x - b, x - c
    d1, d2, d3, d4 = (ab * ap).sum(1), (ac * ap).sum(1), (ab * bp).sum(1), (ac * bp).sum(1)
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        den = 1.0 / (va + vb + vc)
        p = a + ab * (vb * den)[:, None] + ac * (vc * den)[:, None]  # the face's interior
        regions = [  # later ones win: edges, then vertices
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + (d1 / (d1 - d3))[:, None] * ab),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + (d2 / (d2 - d6))[:, None] * ac),
            ((va <= 0) & (d4 >= d3) & (d5 >= d6), b + ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None] * (c - b)),
            ((d1 <= 0) & (d2 <= 0), a), ((d3 >= 0) & (d4 <= d3), b), ((d6 >= 0) & (d5 <= d6), c),
        ]
        for where, q in regions:
            p = np.where(where[:, None], q, p)
    return np.linalg.norm(x - p, axis=1)


def exact_distance(s: LinkShape, T: np.ndarray, x: np.ndarray) -> float:
    """The signed distance (m) from shape ``s`` placed at ``T`` (4, 4) to the probe sphere at ``x`` (3,), in closed
    form (no python-fcl): a hull by its triangles (inside: the nearest face plane), a capsule by its segment."""
    xl = np.linalg.solve(T, np.append(x, 1.0))[:3]
    if s.shape.kind == "capsule":
        h = 0.5 * s.shape.length
        return float(np.linalg.norm(xl - (0.0, 0.0, np.clip(xl[2], -h, h)))) - s.shape.r - PROBE
    v, f = s.shape.vertices, s.shape.faces
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    height = ((xl - a) * (n / np.linalg.norm(n, axis=1)[:, None])).sum(1).max()
    return float(height if height <= 0.0 else point_triangles(xl, a, b, c).min()) - PROBE


def distances(cid, arm, sc, shapes, urdf_links, rng, configs=4, probes=12, spread=0.12) -> dict[str, np.ndarray]:
    """Per URDF link, rows (signed_distance's, PyBullet's, the closed form's, the probe in the link's first shape's
    frame (3,)) of the distances (m) from the link's shapes to probe spheres scattered about them, at random
    configurations."""
    probe = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_SPHERE, radius=PROBE, physicsClientId=cid),
                               basePosition=[9.0, 9.0, 9.0], physicsClientId=cid)
    ball = Body(Sphere(PROBE))
    bodies = [Body(s.shape) for s in shapes]
    rows: dict[str, list] = {}
    for _ in range(configs):
        q = random_q(sc.robot, rng)
        arm.reset(q)
        P = poses(shapes, sc.robot.forward(q).frames)
        for b, T in zip(bodies, P):
            b.place(T)
        for name, index in urdf_links.items():
            mine = [i for i, s in enumerate(shapes) if s.link_name == name]
            for _ in range(probes):
                x = P[mine[0]][:3, 3] + rng.normal(size=3) * spread
                pb.resetBasePositionAndOrientation(probe, x.tolist(), [0, 0, 0, 1], physicsClientId=cid)
                got = pb.getClosestPoints(arm.body, probe, 10.0, linkIndexA=index, physicsClientId=cid)
                ball.place(translation(*x))
                d = min(signed_distance(bodies[i], ball)[0] for i in mine)
                exact = min(exact_distance(shapes[i], P[i], x) for i in mine)
                local = np.linalg.solve(P[mine[0]], np.append(x, 1.0))[:3]
                rows.setdefault(name, []).append((d, min(c[8] for c in got), exact, *local))
    return {k: np.array(v) for k, v in rows.items()}


def bullet_arm(cid, sc, urdf=None) -> tuple[BulletArm, dict[str, int]]:
    arm = BulletArm(cid, urdf or sc.urdf_path(), sc.robot, fixed_joints=sc.fixed_joints)
    return arm, link_indices(cid, arm.body)


def check_fcl(ours: np.ndarray, truth: np.ndarray, typical: float, worst: float) -> None:
    """python-fcl's signed distances against the truth: 99 % of them within ``typical`` (m), all within ``worst``.
    Its GJK/EPA (libccd) errs now and then, most against flat faces with many coplanar vertices (a convex hull's):
    measured with these probes at 5 seeds, 3 of 4560 mesh distances beyond 0.15 mm (0.3 mm, 0.6 mm and 22 mm: the
    iiwa's base seen from below, seed 12) and capsule distances up to 0.39 mm off, where the closed forms agree
    with PyBullet to 0.04 mm (meshes) and 1e-9 m (capsules). ``worst`` bounds the seed used here, not fcl."""
    err = np.abs(ours - truth)
    assert np.mean(err <= typical) >= 0.99, np.sort(err)[-5:]
    assert err.max() <= worst, err.max()


@pytest.mark.parametrize("name", ["iiwa-track", "panda-reach"])
def test_mesh_robots_match_pybullet(client, name):
    """The URDF meshes' hulls at the chain's frames against PyBullet's (its own hulls of the same vertices, grown by
    its 1 mm margin). Measured worst |closed form - (PyBullet + 1 mm)| over 5 seeds: iiwa 0.031 mm, Panda 0.037 mm
    (median 0.011, 0.007: PyBullet's GJK), asserted within 0.1 mm; python-fcl's signed_distance as check_fcl."""
    sc = load(name)
    shapes = for_scenario(sc)
    assert {s.shape.kind for s in shapes} == {"convex"}
    arm, index = bullet_arm(client, sc)
    with_collision = {lk: i for lk, i in index.items()
                      if pb.getCollisionShapeData(arm.body, i, physicsClientId=client)}
    assert {s.link_name for s in shapes} == set(with_collision)  # the fingers too (held open), not the grasp target
    rows = distances(client, arm, sc, shapes, with_collision, np.random.default_rng(3))
    for lk, r in rows.items():
        err = np.abs(r[:, 2] - (r[:, 1] + MARGIN))
        assert err.max() < 1e-4, (lk, err.max())
    allrows = np.concatenate(list(rows.values()))
    assert (allrows[:, 1] < 0).sum() > 30 and (allrows[:, 1] > 0).sum() > 30  # both overlapping and apart
    check_fcl(allrows[:, 0], allrows[:, 1] + MARGIN, 1.5e-4, 1e-3)


@pytest.mark.parametrize("name", ["iiwa-track", "panda-reach", "paper-puma560", "planar6r-reach"])
def test_shape_frames_are_pybullets_collision_frames(client, name):
    """The collision <origin>s composed into the chain frames, against the frames PyBullet puts them at."""
    sc = load(name)
    shapes = for_scenario(sc)
    arm, index = bullet_arm(client, sc)
    rng = np.random.default_rng(5)
    for _ in range(3):
        q = random_q(sc.robot, rng)
        arm.reset(q)
        P = poses(shapes, sc.robot.forward(q).frames)
        for s, T in zip(shapes, P):
            i = index[s.link_name]
            data = pb.getCollisionShapeData(arm.body, i, physicsClientId=client)
            k = int(s.name.split("#")[1]) - 1 if "#" in s.name else 0
            if i >= 0:  # the link's inertial frame in the world, and the collision frame in it
                state = pb.getLinkState(arm.body, i, computeForwardKinematics=True, physicsClientId=client)
                com = frames_from_poses(np.array([state[0]]), np.array([state[1]]))[0]
            else:
                pos, orn = pb.getBasePositionAndOrientation(arm.body, physicsClientId=client)
                com = frames_from_poses(np.array([pos]), np.array([orn]))[0]
            local = frames_from_poses(np.array([data[k][5]]), np.array([data[k][6]]))[0]
            np.testing.assert_allclose(T, com @ local, atol=1e-12, err_msg=s.name)


@pytest.mark.parametrize("name", ["paper-puma560", "planar6r-reach"])
def test_capsules_match_pybullet_capsules(client, tmp_path, name):
    """The capsules against PyBullet's own: the scenario's generated URDF with its collision cylinders written as
    <capsule>s (to_urdf(collision="capsule")), whose distances PyBullet computes exactly (no margin). The closed
    form within 1e-9 m; python-fcl's signed_distance (worst measured 0.39 mm) as check_fcl."""
    sc = load(name)
    shapes = for_scenario(sc)
    assert all(s.shape.kind == "capsule" and s.shape.r == LINK_RADIUS for s in shapes)
    urdf = write_urdf(sc.robot, tmp_path / "capsules.urdf", collision="capsule")
    arm, index = bullet_arm(client, sc, urdf)
    rows = distances(client, arm, sc, shapes, {s.name: index[s.name] for s in shapes}, np.random.default_rng(4))
    allrows = np.concatenate(list(rows.values()))
    np.testing.assert_allclose(allrows[:, 2], allrows[:, 1], rtol=0.0, atol=1e-9)
    check_fcl(allrows[:, 0], allrows[:, 1], 1e-4, 1.2e-3)


@pytest.mark.parametrize("name", ["paper-puma560", "planar6r-reach"])
def test_capsules_hold_the_environments_cylinders(client, name):
    """Against the URDF the environment loads (cylinders, which PyBullet makes faceted hulls with a 1 mm margin):
    a capsule holds its cylinder (its distance is at most the cylinder's), and beside the cylinder's side (the
    probe's nearest point on it) they are the same distance, to the facets' sagitta (measured 0.2 mm)."""
    sc = load(name)
    shapes = for_scenario(sc)
    arm, index = bullet_arm(client, sc)
    rows = distances(client, arm, sc, shapes, {s.name: index[s.name] for s in shapes}, np.random.default_rng(6))
    for s in shapes:
        r = rows[s.name]
        ours, theirs = r[:, 2], r[:, 1] + MARGIN
        assert np.all(ours <= theirs + 1e-5), s.name
        side = (np.abs(r[:, 5]) < 0.5 * s.shape.length) & (np.hypot(r[:, 3], r[:, 4]) > s.shape.r)
        assert s.shape.length == 0.0 or side.sum() > 3
        assert np.all(theirs[side] - ours[side] < 0.25e-3), s.name
        assert np.all(theirs - ours <= s.shape.r + 1e-5), s.name  # at most the end cap's reach beyond the cylinder


# ---------------------------------------------------------------------------------------------- shapes
def test_capsules_run_between_joint_origins():
    """Each capsule's axis runs from its link's joint origin to the next one (world positions from forward)."""
    for chain in (planar(4, 0.5), load("paper-puma560").robot):
        q = np.random.default_rng(0).uniform(-np.pi, np.pi, chain.n)
        kin = chain.forward(q)
        P = poses(capsules(chain, 0.05), kin.frames)
        origins = np.concatenate([kin.frames[1:, :3, 3], (kin.frames[-1] @ chain.tool)[None, :3, 3]])
        starts = np.concatenate([kin.frames[:1, :3, 3], origins[:-1]])
        for k, (s, T) in enumerate(zip(capsules(chain, 0.05), P)):
            assert s.link == k and s.shape.r == 0.05
            h = 0.5 * s.shape.length * T[:3, 2]
            a, b = T[:3, 3] - h, T[:3, 3] + h
            np.testing.assert_allclose(a, starts[k], atol=1e-12)
            np.testing.assert_allclose(b, origins[k], atol=1e-12)


def test_link_radius_from_the_scenario():
    sc = load("planar6r-reach", {"robot.link_radius": 0.06})
    assert {s.shape.r for s in for_scenario(sc)} == {0.06}
    assert 'radius="0.06"' in sc.urdf_path().read_text()
    assert {s.shape.r for s in for_scenario(sc, radius=0.02)} == {0.02}
    with pytest.raises(ScenarioError, match="link_radius"):
        load("planar6r-reach", {"robot.link_radius": -1})
    with pytest.raises(ScenarioError, match="link_radius"):  # a URDF robot has its own collision shapes
        load("iiwa-track", {"robot.link_radius": 0.05})


def test_to_urdf_collision_option():
    chain = load("planar6r-reach").robot
    text = to_urdf(chain, collision="capsule")
    assert "<capsule " in text and text.count("<cylinder ") == chain.n  # the visuals stay cylinders
    with pytest.raises(ValueError, match="collision must be"):
        to_urdf(chain, collision="mesh")


def test_fingers_are_held_or_left_out():
    sc = load("panda-reach")
    spec = sc.raw["robot"]
    held = {s.name: s for s in for_scenario(sc)}
    free = {s.name for s in from_urdf_collisions(sc.robot, sc.urdf, spec.get("base_link"), spec.get("tip_link"))}
    assert set(held) - free == {"panda_leftfinger", "panda_rightfinger"}
    assert held["panda_hand"].link == held["panda_leftfinger"].link == 7
    # open by 0.04 m each: 0.08 m apart along the hand's y axis (the fingers' joint axes)
    gap = held["panda_leftfinger"].offset[:3, 3] - held["panda_rightfinger"].offset[:3, 3]
    hand_y = held["panda_hand"].offset[:3, 1]
    np.testing.assert_allclose(gap, 0.08 * hand_y, atol=1e-12)


URDF_TEMPLATE = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"><collision><geometry>{base}</geometry></collision></link>
  <link name="a">
    <collision><origin xyz="0 0 0.1" rpy="0.3 0 0"/><geometry><box size="0.1 0.2 0.3"/></geometry></collision>
    <collision><geometry><capsule radius="0.05" length="0.2"/></geometry></collision>
  </link>
  <link name="b"><collision><geometry><sphere radius="0.04"/></geometry></collision></link>
  <link name="c"><collision><geometry><cylinder radius="0.03" length="0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/>
    <origin xyz="0 0 0.2"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/>
    <origin xyz="0 0 0.3"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <joint name="tool" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0.1 0 0" rpy="0 1.0 0"/></joint>
</robot>
"""


def small_urdf(tmp_path: Path, base: str = '<sphere radius="0.1"/>') -> Path:
    path = tmp_path / "urdf" / "two.urdf"
    path.parent.mkdir(exist_ok=True)
    path.write_text(URDF_TEMPLATE.format(base=base))
    return path


def test_every_collision_of_a_small_urdf(client, tmp_path):
    """Box, two shapes on one link (a capsule as PyBullet's extension), a sphere, and a fixed link past the tip."""
    urdf = small_urdf(tmp_path)
    chain = from_urdf(urdf)
    shapes = from_urdf_collisions(chain, urdf)
    assert [(s.name, s.link, s.shape.kind) for s in shapes] == [
        ("base", 0, "sphere"), ("a", 1, "box"), ("a#2", 1, "capsule"), ("b", 2, "sphere"), ("c", 2, "cylinder")]
    body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client)
    q = np.array([0.7, -0.4])
    for j, v in enumerate(q):
        pb.resetJointState(body, j, v, physicsClientId=client)
    index = link_indices(client, body)
    P = poses(shapes, chain.forward(q).frames)
    for s, T in zip(shapes, P):
        i = index[s.link_name]
        k = 1 if s.name.endswith("#2") else 0
        data = pb.getCollisionShapeData(body, i, physicsClientId=client)[k]
        if i >= 0:
            st = pb.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=client)
            com = frames_from_poses(np.array([st[0]]), np.array([st[1]]))[0]
        else:
            com = np.eye(4)
        local = frames_from_poses(np.array([data[5]]), np.array([data[6]]))[0]
        np.testing.assert_allclose(T, com @ local, atol=1e-12, err_msg=s.name)


def test_urdf_errors_name_the_culprit(tmp_path):
    chain = from_urdf(small_urdf(tmp_path))
    with pytest.raises(ValueError, match=r"link 'base'.*mesh file 'meshes/gone\.stl' not found"):
        from_urdf_collisions(chain, small_urdf(tmp_path, '<mesh filename="meshes/gone.stl"/>'))
    with pytest.raises(ValueError, match=r"mesh file 'package://robot/meshes/gone\.obj' not found"):
        from_urdf_collisions(chain, small_urdf(tmp_path, '<mesh filename="package://robot/meshes/gone.obj"/>'))
    with pytest.raises(ValueError, match=r"unknown geometry <cone>"):
        from_urdf_collisions(chain, small_urdf(tmp_path, '<cone radius="1"/>'))
    with pytest.raises(ValueError, match=r"link 'base'.*radius"):
        from_urdf_collisions(chain, small_urdf(tmp_path, '<sphere radius="-1"/>'))
    urdf = small_urdf(tmp_path)
    with pytest.raises(ValueError, match=r"no joints \['finger'\] \(held\)"):
        from_urdf_collisions(chain, urdf, held={"finger": 0.01})
    with pytest.raises(ValueError, match=r"no link 'nose'"):
        from_urdf_collisions(chain, urdf, tip_link="nose")
    with pytest.raises(ValueError, match=r"no joints \['q1', 'q2'\]"):  # a chain from elsewhere
        from_urdf_collisions(planar(2), urdf)
    # a mesh found as package:// relative to the URDF's folder, as PyBullet's data write them
    (tmp_path / "urdf" / "meshes").mkdir()
    write_obj(tmp_path / "urdf" / "meshes" / "cube.obj", cube_triangles())
    shapes = from_urdf_collisions(chain, small_urdf(tmp_path, '<mesh filename="package://meshes/cube.obj" '
                                                               'scale="2 2 2"/>'))
    assert volume(shapes[0].shape.vertices, shapes[0].shape.faces) == pytest.approx(8.0)


# ---------------------------------------------------------------------------------------------- self pairs
def test_self_pairs_of_the_panda():
    sc = load("panda-reach")
    shapes = for_scenario(sc)
    rng = np.random.default_rng(0)
    lo, hi = sc.robot.limits.lower, sc.robot.limits.upper
    q = np.concatenate([sc.q0[None], rng.uniform(lo, hi, (30, sc.robot.n))])
    pairs = self_pairs(sc.robot, shapes, q)
    assert pairs and all(abs(shapes[i].link - shapes[j].link) > 1 and i < j for i, j in pairs)
    names = {(shapes[i].name, shapes[j].name) for i, j in pairs}
    assert ("panda_link1", "panda_hand") in names  # the hand can swing onto the shoulder
    fewer = self_pairs(sc.robot, shapes, q, ignore=[("panda_hand", "panda_link1"), ("panda_link0", "panda_link7")])
    assert set(pairs) - set(fewer) == {p for p in pairs if {shapes[p[0]].name, shapes[p[1]].name} in
                                       ({"panda_hand", "panda_link1"}, {"panda_link0", "panda_link7"})}
    assert ("panda_link1", "panda_hand") not in {(shapes[i].name, shapes[j].name) for i, j in fewer}
    with pytest.raises(ValueError, match=r"\['panda_nose', 'tail'\]"):
        self_pairs(sc.robot, shapes, q, ignore=[("panda_nose", "panda_hand"), ("tail", "panda_link1")])


def test_self_pairs_drop_always_and_initially_overlapping_pairs():
    """On a planar 4R arm with links of 1 m, balls whose overlaps are known at three configurations."""
    chain = planar(4, 1.0)
    ball = Sphere(0.2)
    shapes = (
        LinkShape("base", 0, Sphere(0.5), np.eye(4)),  # about joint 1, at the origin
        LinkShape("near_base", 2, ball, np.eye(4)),  # on joint 2, always 1 m from the origin: never on "base"
        LinkShape("on_joint3", 3, ball, np.eye(4)),
        LinkShape("hub", 0, Sphere(5.0), np.eye(4)),  # holds the whole 4 m arm: always overlapping
        LinkShape("tip", 4, ball, translation(x=1.0)),  # the end of link 4
    )
    rest = np.zeros(4)  # joints at x = 0, 1, 2, 3, the tip at 4: only the hub overlaps anything
    back = np.array([0.0, np.pi, 0.0, 0.0])  # link 2 folded back: joint 3 on the origin, inside "base"
    curl = np.array([0.0, 0.0, 2 * np.pi / 3, 2 * np.pi / 3])  # links 3 and 4 curl back: the tip on joint 2

    def names(q, ignore=()):
        return {(shapes[i].name, shapes[j].name) for i, j in self_pairs(chain, shapes, np.stack(q), ignore)}

    pairs = names([rest, back, curl])
    assert pairs == {("base", "near_base"), ("base", "on_joint3"), ("base", "tip"), ("near_base", "tip")}
    # not: the hub (always overlapping), adjacent links (near_base - on_joint3, on_joint3 - tip), the same link
    assert names([curl, rest, back]) == pairs - {("near_base", "tip")}  # overlapping at the rest pose (the first)
    assert ("near_base", "tip") not in names([rest] + [curl] * 19)  # 19 of 20: 95 %
    assert ("near_base", "tip") in names([rest] + [curl] * 18 + [back])  # 18 of 20: 90 %
    assert names([rest, back, curl], [("tip", "base"), ("on_joint3", "base")]) == {("base", "near_base"),
                                                                                 ("near_base", "tip")}
    with pytest.raises(ValueError, match="q_samples"):
        self_pairs(chain, shapes, np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"ignore names \['nobody'\]"):
        self_pairs(chain, shapes, rest[None], ignore=[("nobody", "tip")])


def test_sphere_pairs_in_closed_form_even_when_concentric(client):
    """python-fcl's sphere-sphere signed distance never returns for coincident centres (self_pairs meets them:
    balls on joint origins): signed_distance computes spheres itself. Against PyBullet's sphere-sphere distance."""
    ra, rb = 0.5, 0.2
    a = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_SPHERE, radius=ra, physicsClientId=client),
                           physicsClientId=client)
    b = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_SPHERE, radius=rb, physicsClientId=client),
                           physicsClientId=client)
    A, B = Body(Sphere(ra)), Body(Sphere(rb))
    rng = np.random.default_rng(2)
    for x in [np.zeros(3), np.full(3, 1e-12), *rng.normal(size=(20, 3)) * 0.5]:
        pb.resetBasePositionAndOrientation(b, x.tolist(), [0, 0, 0, 1], physicsClientId=client)
        B.place(translation(*x))
        d, pa, pb_ = signed_distance(A, B)
        (c,) = pb.getClosestPoints(a, b, 10.0, physicsClientId=client)
        assert d == pytest.approx(c[8], abs=1e-12)
        if np.linalg.norm(x) > 1e-6:  # PyBullet's witnesses, on A and on B
            np.testing.assert_allclose(pa, c[5], atol=1e-9)
            np.testing.assert_allclose(pb_, c[6], atol=1e-9)


@pytest.mark.parametrize("name", ["iiwa-shelf", "panda-reach-self"])
def test_link_capsules_hold_their_collision_meshes(name):
    """``[robot] link_shapes = "capsules"``: each link's capsule (smgym.geometry.fit) holds every vertex of the
    convex hull it stands for (to 1e-9 m), is on the same link, and is not loose: its volume is at most 2x the
    hull's principal-axis box (measured 0.83-1.53x)."""
    from smgym.geometry.links import as_capsules

    sc = load(name)
    meshes = from_urdf_collisions(sc.robot, sc.urdf, sc.raw["robot"].get("base_link"),
                                  sc.raw["robot"].get("tip_link"), held=sc.fixed_joints)
    caps = for_scenario(sc)
    assert [c.name for c in caps] == [m.name for m in meshes]
    assert all(np.array_equal(c.offset, a.offset) for c, a in zip(caps, as_capsules(meshes)))
    ratios = []
    for m, c in zip(meshes, caps):
        assert c.link == m.link and c.shape.kind == "capsule"
        V = m.shape.vertices @ m.offset[:3, :3].T + m.offset[:3, 3]  # the hull in the link's chain frame
        L = (V - c.offset[:3, 3]) @ c.offset[:3, :3]  # ... in the capsule's frame
        z = np.clip(L[:, 2], -0.5 * c.shape.length, 0.5 * c.shape.length)
        gap = np.sqrt(L[:, 0] ** 2 + L[:, 1] ** 2 + (L[:, 2] - z) ** 2) - c.shape.r
        assert gap.max() <= 1e-9 and gap.max() > -1e-3  # inside, and touched by the hull
        X = m.shape.vertices - m.shape.vertices.mean(axis=0)
        box = np.ptp(X @ np.linalg.eigh(X.T @ X)[1], axis=0).prod()
        r, h = c.shape.r, c.shape.length
        ratios.append((np.pi * r * r * h + 4 / 3 * np.pi * r**3) / box)
    assert max(ratios) <= 2.0, ratios
    with pytest.raises(ScenarioError, match="link_shapes"):
        load(name, {"robot.link_shapes": "spheres"})
