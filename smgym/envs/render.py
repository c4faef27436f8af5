"""Headless pictures of smgym scenes with PyBullet's TinyRenderer (works in a ``p.DIRECT`` client).

``Camera`` holds a view and precomputes PyBullet's view and projection matrices once; ``capture`` returns an RGB
image. ``SceneDrawing`` adds visual-only bodies (no collision shape, mass 0) for a scenario's constraints, its
reference path and a goal marker. ``path_polyline`` samples a reference path for the drawing.

TinyRenderer ignores the alpha of a colour: any alpha in (0, 1] is drawn opaque, and alpha 0 is not drawn at
all. ``Camera.capture(client, drawing)`` therefore makes the constraint shapes translucent itself: it renders the
scene once with those shapes hidden (alpha 0) and once with them, and mixes the two where a shape is the nearest
surface, with the shape's alpha. Without a drawing it is one plain render (the shapes then look opaque).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import MISSING, dataclass, field, fields

import numpy as np
import pybullet as p

from .._checks import finite_array, positive
from ..constraints import ConstraintSet, HalfSpace, Motion, Sphere
from ..control.paths import Path

__all__ = ["Camera", "SceneDrawing", "path_polyline"]

#: colours (r, g, b) of the drawn shapes
PLANE_RGB = (0.25, 0.45, 0.95)
KEEP_IN_RGB = (0.15, 0.75, 0.3)
KEEP_OUT_RGB = (0.9, 0.2, 0.15)
PATH_RGB = (0.1, 0.1, 0.45)
GOAL_RGB = (1.0, 0.6, 0.0)

_PATH_STYLES = ("tube", "dots")
_PLANAR_PITCH = -89.9  # deg: looking straight down (-90 makes the view matrix degenerate)


@contextmanager
def _bullet(client: int, what: str) -> Iterator[None]:
    """Turn a ``pybullet.error`` (typically a disconnected client) into a RuntimeError saying what failed."""
    try:
        yield
    except p.error as e:
        state = "connected" if p.isConnected(physicsClientId=client) else "not connected"
        raise RuntimeError(f"PyBullet client {client} ({state}) failed to {what}: {e}") from None


def _require_connected(client: int, what: str) -> None:
    if not isinstance(client, int) or isinstance(client, bool):
        raise ValueError(f"client must be a PyBullet client id (int), got {client!r}")
    if not p.isConnected(physicsClientId=client):
        raise RuntimeError(f"PyBullet client {client} is not connected; cannot {what}")


# ---------------------------------------------------------------------------------------------- camera
@dataclass(frozen=True)
class Camera:
    """A PyBullet camera orbiting ``target``.

    Attributes:
        target: the point looked at, (3,) m.
        distance: from the camera to ``target``, m.
        yaw: deg about the world z axis; 0 looks along +y (a top-down view then shows x right, y up).
        pitch: deg; negative looks down, -89.9 is straight down.
        width, height: image size in pixels.
        fov: vertical field of view, deg.
        near, far: clipping distances, m.
    """

    target: tuple[float, float, float]
    distance: float
    yaw: float
    pitch: float
    width: int = 480
    height: int = 360
    fov: float = 50.0
    near: float = 0.01
    far: float = 100.0
    view_matrix: tuple[float, ...] = field(init=False, repr=False, compare=False)
    projection_matrix: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _clip: np.ndarray = field(init=False, repr=False, compare=False)  # (4, 4): world -> clip coordinates

    def __post_init__(self) -> None:
        target = tuple(float(x) for x in finite_array("camera target", self.target, (3,)))
        set_ = object.__setattr__
        set_(self, "target", target)
        set_(self, "distance", positive("camera distance", self.distance))
        for key in ("yaw", "pitch"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"camera {key} must be a finite number of degrees, got {v!r}")
            set_(self, key, float(v))
        for key in ("width", "height"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"camera {key} must be a positive integer number of pixels, got {v!r}")
            set_(self, key, int(v))
        fov = positive("camera fov", self.fov)
        if fov >= 180.0:
            raise ValueError(f"camera fov must be below 180 deg, got {self.fov!r}")
        set_(self, "fov", fov)
        set_(self, "near", positive("camera near", self.near))
        far = positive("camera far", self.far)
        if far <= self.near:
            raise ValueError(f"camera far must exceed near = {self.near}, got {self.far!r}")
        set_(self, "far", far)
        set_(self, "view_matrix", tuple(p.computeViewMatrixFromYawPitchRoll(
            list(target), self.distance, self.yaw, self.pitch, 0.0, 2)))
        set_(self, "projection_matrix", tuple(p.computeProjectionMatrixFOV(
            self.fov, self.width / self.height, self.near, self.far)))
        # column-major 4x4 lists -> one matrix mapping world (x, y, z, 1) to clip coordinates
        V = np.array(self.view_matrix).reshape(4, 4).T
        P = np.array(self.projection_matrix).reshape(4, 4).T
        set_(self, "_clip", P @ V)

    # -------------------------------------------------------------------------------------- building
    @classmethod
    def keys(cls) -> list[str]:
        """The settings ``from_config`` accepts."""
        return [f.name for f in fields(cls) if f.init]

    @classmethod
    def from_config(cls, cfg: Mapping, base: Camera | None = None) -> Camera:
        """A camera from a table such as ``{"target": [0, 0, 0.5], "distance": 2, "yaw": 45, "pitch": -30}``.

        Keys not given come from ``base`` (then every key is optional) or the defaults; ``target``,
        ``distance``, ``yaw`` and ``pitch`` are required without ``base``. Raises ValueError naming an unknown,
        missing or bad key.
        """
        if not isinstance(cfg, Mapping):
            raise ValueError(f"camera config must be a table (mapping), got {cfg!r}")
        valid = cls.keys()
        unknown = sorted(str(k) for k in cfg if k not in valid)
        if unknown:
            raise ValueError(f"camera config has unknown keys {unknown}; valid keys are {valid}")
        values = {k: getattr(base, k) for k in valid} if base is not None else {}
        values.update(cfg)
        required = [f.name for f in fields(cls) if f.init and f.default is MISSING]
        missing = [k for k in required if k not in values]
        if missing:
            raise ValueError(f"camera config is missing keys {missing}; valid keys are {valid}")
        try:
            return cls(**values)
        except (TypeError, ValueError) as e:
            raise ValueError(f"camera config: {e}") from None

    @classmethod
    def default_for(
        cls,
        points: np.ndarray,
        *,
        width: int = 480,
        height: int = 360,
        fov: float = 50.0,
        yaw: float | None = None,
        pitch: float | None = None,
        margin: float = 1.1,
        planar_tol: float = 1e-9,
    ) -> Camera:
        """A camera that frames ``points`` (k, 3) m, e.g. the robot's reach and the reference path.

        Planar scenes (every |z| <= ``planar_tol``) get a top-down view (yaw 0, pitch -89.9: x right, y up) fitting
        the points' bounding rectangle; others a 3/4 view (default yaw 45, pitch -30: from +x, -y, above) fitting
        their bounding sphere. ``margin`` >= 1 leaves room at the edges.
        """
        pts = finite_array("camera points", points, (None, 3))
        if len(pts) == 0:
            raise ValueError("camera points must hold at least one point, got shape (0, 3)")
        margin = positive("camera margin", margin)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        center = (lo + hi) / 2.0
        vfov = math.radians(positive("camera fov", fov))
        hfov = 2.0 * math.atan(math.tan(vfov / 2.0) * width / height)
        if np.all(np.abs(pts[:, 2]) <= planar_tol):
            half = np.maximum((hi - lo) / 2.0, 0.05)
            distance = margin * max(half[0] / math.tan(hfov / 2.0), half[1] / math.tan(vfov / 2.0))
            yaw = 0.0 if yaw is None else yaw
            pitch = _PLANAR_PITCH if pitch is None else pitch
            reach = float(np.linalg.norm(half))
        else:
            reach = max(float(np.linalg.norm(pts - center, axis=1).max()), 0.05)
            distance = margin * reach / math.sin(min(vfov, hfov) / 2.0)
            yaw = 45.0 if yaw is None else yaw
            pitch = -30.0 if pitch is None else pitch
        far = max(100.0, 2.0 * (distance + reach))
        return cls(tuple(center), distance, yaw, pitch, width, height, fov, 0.01, far)

    # -------------------------------------------------------------------------------------- using
    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (k, 2) = (column, row) of world points (k, 3) m; NaN for points behind the camera."""
        pts = finite_array("projected points", points, (None, 3))
        clip = np.c_[pts, np.ones(len(pts))] @ self._clip.T
        w = clip[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = np.where(w[:, None] > 0, clip[:, :2] / w[:, None], np.nan)
        return np.c_[(ndc[:, 0] + 1.0) * 0.5 * self.width, (1.0 - ndc[:, 1]) * 0.5 * self.height]

    def _render(self, client: int, segmentation: bool) -> tuple[np.ndarray, np.ndarray | None]:
        flags = 0 if segmentation else p.ER_NO_SEGMENTATION_MASK
        with _bullet(client, "render a camera image"):
            _, _, rgba, _, seg = p.getCameraImage(
                self.width, self.height, self.view_matrix, self.projection_matrix, shadow=0,
                renderer=p.ER_TINY_RENDERER, flags=flags, physicsClientId=client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3]
        return rgb, (np.asarray(seg).reshape(self.height, self.width) if segmentation else None)

    def capture(self, client: int, drawing: SceneDrawing | None = None) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 of the scene in PyBullet client ``client``.

        With ``drawing``, its translucent shapes are blended over the scene (two renders, see the module doc);
        without, one render in which they look opaque.
        """
        _require_connected(client, "capture an image")
        if drawing is not None and drawing.client != client:
            raise ValueError(f"the drawing lives in PyBullet client {drawing.client}, not in client {client}")
        alpha = drawing.translucent_alpha() if drawing is not None else {}
        if not alpha:
            return self._render(client, segmentation=False)[0]
        with drawing.hidden():
            back, _ = self._render(client, segmentation=False)
        front, seg = self._render(client, segmentation=True)
        lut = np.zeros(max(alpha) + 2, dtype=np.float32)  # seg -1 (background) -> last entry, 0
        for body, a in alpha.items():
            lut[body] = a
        a = lut[np.where((seg >= 0) & (seg < len(lut) - 1), seg, -1)]
        mix = a > 0.0
        out = front.copy()
        am = a[mix][:, None]
        out[mix] = np.rint(front[mix] * am + back[mix] * (1.0 - am)).astype(np.uint8)
        return out


# ---------------------------------------------------------------------------------------------- geometry
def _quat_z_to(v: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of the shortest rotation taking +z to the unit vector ``v``."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, v))
    if c < -1.0 + 1e-12:
        return (1.0, 0.0, 0.0, 0.0)  # half turn about x
    axis = np.cross(z, v)
    s = math.sqrt(2.0 * (1.0 + c))
    return (axis[0] / s, axis[1] / s, axis[2] / s, s / 2.0)


def _mesh(vertices: np.ndarray, normals: np.ndarray, triangles: np.ndarray) -> dict:
    """``createVisualShape`` arguments of a triangle mesh: vertices (V, 3) m, normals (V, 3), triangles (T, 3)."""
    return {"shapeType": p.GEOM_MESH, "vertices": vertices.tolist(), "normals": normals.tolist(),
            "indices": triangles.ravel().astype(int).tolist()}


def _sphere_mesh(radius: float, segments: int = 32) -> dict:
    """A UV sphere of ``radius`` m about the origin, ``segments`` around (TinyRenderer's own sphere is coarse)."""
    theta, phi = np.meshgrid(np.linspace(0.0, np.pi, segments // 2 + 1), np.linspace(0.0, 2 * np.pi, segments + 1),
                             indexing="ij")
    n = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1).reshape(-1, 3)
    rows, cols = theta.shape
    r, q = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (r * cols + q).ravel()
    b = a + cols
    return _mesh(radius * n, n, np.vstack([np.c_[a, b, a + 1], np.c_[a + 1, b, b + 1]]))


def _disc_mesh(radius: float, height: float, segments: int = 96) -> dict:
    """A flat-shaded disc (a short cylinder along z) of ``radius`` and ``height`` m centred at the origin."""
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    rim = np.c_[radius * np.cos(ang), radius * np.sin(ang)]
    up = np.full((segments, 1), height / 2.0)
    top = np.vstack([[0.0, 0.0, height / 2.0], np.c_[rim, up]])
    bottom = top * [1.0, 1.0, -1.0]
    side = np.vstack([np.c_[rim, up], np.c_[rim, -up]])
    z = np.tile([0.0, 0.0, 1.0], (segments + 1, 1))
    radial = np.c_[rim / radius, np.zeros(segments)]
    i = np.arange(segments)
    j = (i + 1) % segments
    n0, s0 = segments + 1, 2 * segments + 2  # first vertex of the bottom face and of the side
    tris = np.vstack([np.c_[np.zeros(segments, int), 1 + i, 1 + j],
                      np.c_[np.full(segments, n0), n0 + 1 + j, n0 + 1 + i],
                      np.c_[s0 + i, s0 + segments + i, s0 + segments + j],
                      np.c_[s0 + i, s0 + segments + j, s0 + j]])
    return _mesh(np.vstack([top, bottom, side]), np.vstack([z, -z, radial, radial]), tris)


_MAX_MESH_VERTICES = 8192  # keep meshes within PyBullet's shared-memory vertex limit


def _tube_mesh(points: np.ndarray, radius: float, sides: int = 8) -> dict:
    """A thin open tube of ``radius`` m through ``points`` (k, 3) m: the polyline of a path as one mesh."""
    keep = np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9]  # drop repeated points
    pts = points[keep]
    if len(pts) * sides > _MAX_MESH_VERTICES:
        pts = pts[np.unique(np.linspace(0, len(pts) - 1, _MAX_MESH_VERTICES // sides).round().astype(int))]
    if len(pts) < 2:
        raise ValueError(f"a path tube needs at least two distinct points, got {len(pts)}")
    tangent = np.gradient(pts, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    # parallel transport of one normal along the polyline, so that the rings do not twist
    ref = np.eye(3)[int(np.argmin(np.abs(tangent[0])))]
    u = np.empty_like(pts)
    u[0] = np.cross(tangent[0], ref)
    u[0] /= np.linalg.norm(u[0])
    for i in range(1, len(pts)):
        w = u[i - 1] - tangent[i] * (u[i - 1] @ tangent[i])
        norm = np.linalg.norm(w)
        u[i] = w / norm if norm > 1e-9 else u[i - 1]  # a cusp (the path turns back): keep the last normal
    v = np.cross(tangent, u)
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    normals = (np.cos(ang)[None, :, None] * u[:, None, :] + np.sin(ang)[None, :, None] * v[:, None, :]).reshape(-1, 3)
    vertices = np.repeat(pts, sides, axis=0) + radius * normals
    ring, side = np.meshgrid(np.arange(len(pts) - 1), np.arange(sides), indexing="ij")
    a = (ring * sides + side).ravel()
    b = (ring * sides + (side + 1) % sides).ravel()
    tris = np.vstack([np.c_[a, b, a + sides], np.c_[b, b + sides, a + sides]])
    return _mesh(vertices, normals, tris)


@dataclass
class _Shape:
    """One drawn geometry: its body, colour, rest pose and (if it moves) its motion row."""

    body: int
    rgba: tuple[float, float, float, float]
    position: np.ndarray
    orientation: tuple[float, float, float, float]
    normal: np.ndarray | None = None  # planes move along their normal only
    motion: tuple | None = None       # (velocity (3,), amplitude (3,), omega, phase)


def _motion_row(m: Motion, i: int) -> tuple | None:
    row = (m.velocity[i], m.amplitude[i], m.omega[i], m.phase[i])
    moving = bool(np.any(row[0]) or np.any(row[1] * row[2]))
    return row if moving else None


def _key(*parts) -> tuple:
    return tuple(np.round(np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in parts]), 9).tolist())


class SceneDrawing:
    """Visual-only bodies (mass 0, no collision shape) showing a constraint set, a reference path and a goal.

    Args:
        client: PyBullet client id.
        constraints: the scenario's constraints; half-spaces and spheres/circles are drawn, joint ranges are not.
            Rows with the same geometry (and motion) are drawn once.
        extent: half side (m) of the square drawn for each half-space plane, centred at the projection of
            ``center`` onto it; also sets the default sizes of the path and goal marker.
        center: (3,) m, see ``extent``.
        path_points: the reference path as (k, 3) m points (see ``path_polyline``).
        path_style: "tube", a thin tube through the points (one mesh body, a few ms to build), or "dots", one small
            sphere per point (one batched ``createMultiBody`` call, but k bodies: about 0.5 ms each to build).
        goal: add a goal marker (an opaque sphere) moved with ``set_goal``.
        alpha: opacity of the constraint shapes in (0, 1] (blended by ``Camera.capture(client, drawing)``).
        disc_height: thickness (m) of the disc drawn for a circle (a sphere row with an axis).
        plane_thickness: thickness (m) of a plane's box; default 0.004 * extent.
        planar: the scene is a planar arm in z = 0 seen from above: a plane with a horizontal normal (a line of
            the arm's plane) is drawn as a flat strip along that line, not as a wall rising towards the camera.
        path_radius, goal_radius: radii (m) of the path and goal marker; default 0.006 and 0.03 * extent.

    Attributes:
        constraint_bodies: one body id per distinct drawn geometry, in the order of ``constraints.groups`` and
            their rows.
        path_bodies: the path's body ids: one for a tube, one per point for dots.
        goal_body: the goal marker's body id, or None.
    """

    def __init__(
        self,
        client: int,
        constraints: ConstraintSet,
        *,
        extent: float,
        center=(0.0, 0.0, 0.0),
        path_points: np.ndarray | None = None,
        goal: bool = False,
        path_style: str = "tube",
        alpha: float = 0.25,
        disc_height: float = 0.02,
        plane_thickness: float | None = None,
        planar: bool = False,
        path_radius: float | None = None,
        goal_radius: float | None = None,
    ):
        _require_connected(client, "draw a scene")
        if not isinstance(constraints, ConstraintSet):
            raise ValueError(f"constraints must be a ConstraintSet, got {type(constraints).__name__}")
        self.client = client
        self.extent = positive("drawing extent", extent)
        self.center = finite_array("drawing center", center, (3,))
        self.alpha = positive("drawing alpha", alpha)
        if self.alpha > 1.0:
            raise ValueError(f"drawing alpha must be in (0, 1], got {alpha!r}")
        self.disc_height = positive("drawing disc_height", disc_height)
        self.planar = bool(planar)
        self.plane_thickness = positive("drawing plane_thickness",
                                        0.004 * self.extent if plane_thickness is None else plane_thickness)
        path_radius = positive("drawing path_radius", 0.006 * self.extent if path_radius is None else path_radius)
        goal_radius = positive("drawing goal_radius", 0.03 * self.extent if goal_radius is None else goal_radius)
        if path_points is not None:
            path_points = finite_array("drawing path_points", path_points, (None, 3))
        if path_style not in _PATH_STYLES:
            raise ValueError(f"unknown path_style {path_style!r}; valid styles are {list(_PATH_STYLES)}")

        self._shapes: list[_Shape] = []
        self._seen: set[tuple] = set()
        self.constraint_bodies: list[int] = []
        self.path_bodies: tuple[int, ...] = ()
        self.goal_body: int | None = None
        try:
            with _bullet(client, "create the scene drawing"):
                for group in constraints.groups:
                    if isinstance(group, HalfSpace):
                        self._planes(group)
                    elif isinstance(group, Sphere):
                        self._spheres(group)
                self.constraint_bodies = [s.body for s in self._shapes]
                if path_points is not None and len(path_points):
                    self.path_bodies = self._path(path_points, path_radius, path_style)
                if goal:
                    start = path_points[-1] if path_points is not None and len(path_points) else self.center
                    self.goal_body = self._body(_sphere_mesh(goal_radius, 16), (*GOAL_RGB, 1.0), start)
        except BaseException:
            try:
                self.remove()
            except RuntimeError:
                pass  # the client is gone: nothing left to clean up
            raise
        self._prepare_motion()

    # -------------------------------------------------------------------------------------- building
    def _body(self, shape: dict, rgba, position, orientation=(0.0, 0.0, 0.0, 1.0)) -> int:
        vs = p.createVisualShape(rgbaColor=list(rgba), physicsClientId=self.client, **shape)
        return p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vs,
                                 basePosition=list(position), baseOrientation=list(orientation),
                                 physicsClientId=self.client)

    def _add(self, key: tuple, shape: dict, rgb, position, orientation, normal=None, motion=None) -> None:
        if key in self._seen:
            return
        self._seen.add(key)
        rgba = (*rgb, self.alpha)
        body = self._body(shape, rgba, position, orientation)
        self._shapes.append(_Shape(body, rgba, np.asarray(position, dtype=float), orientation, normal, motion))

    def _planes(self, hs: HalfSpace) -> None:
        box = {"shapeType": p.GEOM_BOX, "halfExtents": [self.extent, self.extent, self.plane_thickness / 2.0]}
        strip = {"shapeType": p.GEOM_BOX, "halfExtents": [self.extent, 2.5 * self.plane_thickness, self.disc_height]}
        for i, (n, c) in enumerate(zip(hs.normal, hs.offset)):
            motion = _motion_row(hs.motion, i)
            key = ("plane", *_key(n, c), *(_key(*motion) if motion else ()))
            origin = self.center - (float(n @ self.center) - c) * n  # projection of center onto n^T x = c
            if self.planar and abs(n[2]) < 1e-9:  # a line of the plane z = 0: a strip along it (x along n x z)
                yaw = math.atan2(-n[0], n[1])
                self._add(key, strip, PLANE_RGB, origin, (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)), normal=n,
                          motion=motion)
            else:
                self._add(key, box, PLANE_RGB, origin, _quat_z_to(n), normal=n, motion=motion)

    def _spheres(self, sp: Sphere) -> None:
        for i in range(len(sp)):
            center, radius, sign, axis = sp.center[i], sp.radius[i], sp.sign[i], sp.axis[i]
            motion = _motion_row(sp.motion, i)
            key = ("sphere", *_key(center, radius, sign, axis), *(_key(*motion) if motion else ()))
            rgb = KEEP_IN_RGB if sign > 0 else KEEP_OUT_RGB
            if not np.any(axis):
                self._add(key, _sphere_mesh(radius), rgb, center, (0.0, 0.0, 0.0, 1.0), motion=motion)
                continue
            # a circle (planar arm) or cylinder (spatial arm): a thin disc in the plane normal to the axis;
            # keep-out discs sit half a disc higher (towards +z, or +axis) so that both kinds show from above
            up = axis if axis[2] >= 0 else -axis
            position = center + (0.5 * self.disc_height * up if sign < 0 else 0.0)
            self._add(key, _disc_mesh(radius, self.disc_height), rgb, position, _quat_z_to(axis), motion=motion)

    def _path(self, points: np.ndarray, radius: float, style: str) -> tuple[int, ...]:
        distinct = np.unique(points.round(9), axis=0)
        if style == "tube" and len(distinct) >= 2:
            return (self._body(_tube_mesh(points, radius), (*PATH_RGB, 1.0), (0.0, 0.0, 0.0)),)
        if len(distinct) == 1:  # a path that stays put: one dot
            points = distinct
        vs = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=[*PATH_RGB, 1.0],
                                 physicsClientId=self.client)
        # A batch neither tells the client about its bodies (syncBodyInfo does) nor returns their ids correctly
        # once bodies have been removed (the server reuses freed ids; the returned range assumes it does not):
        # the new bodies are the ids that were not there before.
        before = self._body_ids()
        p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vs,
                          batchPositions=points.tolist(), physicsClientId=self.client)
        return tuple(sorted(self._body_ids() - before))

    def _body_ids(self) -> set[int]:
        p.syncBodyInfo(physicsClientId=self.client)
        count = p.getNumBodies(physicsClientId=self.client)
        return {p.getBodyUniqueId(i, physicsClientId=self.client) for i in range(count)}

    def _prepare_motion(self) -> None:
        self._moving = [s for s in self._shapes if s.motion is not None]
        if self._moving:
            rows = list(zip(*(s.motion for s in self._moving)))
            self._motion = Motion(velocity=np.array(rows[0]), amplitude=np.array(rows[1]), omega=np.array(rows[2]),
                                  phase=np.array(rows[3]), count=len(self._moving))

    # -------------------------------------------------------------------------------------- using
    @property
    def bodies(self) -> list[int]:
        """Every body of the drawing: constraint shapes, path dots and goal marker."""
        goal = [] if self.goal_body is None else [self.goal_body]
        return [*self.constraint_bodies, *self.path_bodies, *goal]

    @property
    def moving(self) -> bool:
        """Whether any drawn constraint moves (``update`` has work to do)."""
        return bool(self._moving)

    def update(self, t: float) -> None:
        """Move the shapes of moving constraints to time ``t`` (s); nothing to do when none moves."""
        if not self._moving:
            return
        d, _ = self._motion.at(float(t))
        with _bullet(self.client, "move the constraint shapes"):
            for s, di in zip(self._moving, d):
                if s.normal is not None:  # a plane moved along itself looks the same: keep the square in place
                    di = s.normal * float(s.normal @ di)
                p.resetBasePositionAndOrientation(s.body, (s.position + di).tolist(), s.orientation,
                                                  physicsClientId=self.client)

    def set_goal(self, pos) -> None:
        """Move the goal marker to ``pos`` (3,) m (planar (2,) positions get z = 0)."""
        if self.goal_body is None:
            raise ValueError("this drawing has no goal marker; create it with goal=True")
        pos = np.asarray(pos, dtype=float)
        if pos.shape == (2,):
            pos = np.r_[pos, 0.0]
        pos = finite_array("goal position", pos, (3,))
        with _bullet(self.client, "move the goal marker"):
            p.resetBasePositionAndOrientation(self.goal_body, pos.tolist(), (0.0, 0.0, 0.0, 1.0),
                                              physicsClientId=self.client)

    def translucent_alpha(self) -> dict[int, float]:
        """Alpha of each translucent body (alpha < 1), by body id: what ``Camera.capture`` blends."""
        return {s.body: s.rgba[3] for s in self._shapes if s.rgba[3] < 1.0}

    @contextmanager
    def hidden(self) -> Iterator[None]:
        """Hide the translucent shapes (alpha 0: TinyRenderer skips them) for the duration of the block."""
        shapes = [s for s in self._shapes if s.rgba[3] < 1.0]
        with _bullet(self.client, "hide the constraint shapes"):
            for s in shapes:
                p.changeVisualShape(s.body, -1, rgbaColor=[*s.rgba[:3], 0.0], physicsClientId=self.client)
        try:
            yield
        finally:
            with _bullet(self.client, "show the constraint shapes"):
                for s in shapes:
                    p.changeVisualShape(s.body, -1, rgbaColor=list(s.rgba), physicsClientId=self.client)

    def remove(self) -> None:
        """Delete every body of the drawing (again: nothing). Raises RuntimeError if the client is gone."""
        bodies = [s.body for s in self._shapes] + list(self.path_bodies)
        if self.goal_body is not None:
            bodies.append(self.goal_body)
        self._shapes, self._moving = [], []
        self.constraint_bodies, self.path_bodies, self.goal_body = [], (), None
        if not bodies:
            return
        if not p.isConnected(physicsClientId=self.client):
            raise RuntimeError(f"PyBullet client {self.client} is not connected; cannot remove the scene drawing")
        with _bullet(self.client, "remove the scene drawing"):
            for b in bodies:
                p.removeBody(b, physicsClientId=self.client)

    def __len__(self) -> int:
        return len(self.bodies)


# ---------------------------------------------------------------------------------------------- paths
def path_polyline(path: Path, count: int = 200) -> np.ndarray:
    """``count`` points (count, 3) m of ``path`` at evenly spaced lambda in [0, lambda_end]; planar paths get z = 0."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 2:
        raise ValueError(f"path_polyline count must be an integer >= 2, got {count!r}")
    m = getattr(path, "m", None)
    if m not in (2, 3):
        raise ValueError(f"path must have m = 2 (planar) or 3 coordinates, got m = {m!r}")
    lam_end = positive("path lambda_end", path.lambda_end)
    out = np.zeros((int(count), 3))
    for i, lam in enumerate(np.linspace(0.0, lam_end, int(count))):
        out[i, :m] = path(float(lam))[0]
    return out
