"""Mesh files as convex shapes: the vertices of an OBJ or STL file, scaled, and their convex hull.

Only vertex positions are read (an OBJ's ``v`` lines; an STL's triangle corners, ASCII or binary); faces,
normals and groups are ignored, since the collision shape is the hull of all the vertices, as PyBullet makes
of a URDF mesh. The hull is a quickhull in numpy: outward triangles, counter-clockwise seen from outside.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

from .._checks import finite_array
from .shapes import Convex

_FORMATS = (".obj", ".stl")
# Tolerances relative to the point cloud's extent: a point this close to a face's plane counts as on it (float32
# mesh files are that noisy: exact coplanar features come out 1e-8 apart, and treating them as distinct vertices
# makes sliver faces whose normals go astray), tried in turn when a hull fails its check; the hull's guarantee
# (every point inside every face's plane, within TOLERANCE); and the thickness below which a cloud is flat.
_EPS = (1e-8, 1e-7, 1e-6)
TOLERANCE = 1e-6
_FLAT = 1e-7


def read_vertices(path: str | os.PathLike) -> np.ndarray:
    """The vertex positions (k, 3) of an OBJ or STL (ASCII or binary) file, in the file's units.

    Raises:
        ValueError: naming the file, if it does not exist, cannot be read or parsed, has an unknown suffix, or
            has no vertex.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in _FORMATS:
        raise ValueError(f"mesh file {path}: unknown format {path.suffix!r}; readable formats are {list(_FORMATS)}")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ValueError(f"cannot read mesh file {path}: {e.strerror or e}") from None
    v = _obj(data, path) if suffix == ".obj" else _stl(data, path)
    if v.shape[0] == 0:
        raise ValueError(f"mesh file {path} has no vertices")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"mesh file {path} has non-finite vertex coordinates")
    return v


def _obj(data: bytes, path: Path) -> np.ndarray:
    rows = []
    for number, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), start=1):
        parts = line.split()
        if parts and parts[0] == "v":
            try:
                rows.append([float(x) for x in parts[1:4]])
            except ValueError:
                raise ValueError(f"mesh file {path}, line {number}: cannot read a vertex from {line.strip()!r}") \
                    from None
            if len(rows[-1]) != 3:
                raise ValueError(f"mesh file {path}, line {number}: a vertex needs 3 coordinates, got "
                                 f"{line.strip()!r}")
    return np.array(rows, dtype=float).reshape(-1, 3)


_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])


def _stl(data: bytes, path: Path) -> np.ndarray:
    if len(data) >= 84:  # binary: an 80-byte header, a triangle count, 50 bytes a triangle (some start "solid")
        count = int(np.frombuffer(data, "<u4", 1, 80)[0])
        if len(data) == 84 + 50 * count:
            return np.frombuffer(data, _STL_RECORD, count, 84)["corners"].reshape(-1, 3).astype(float)
    text = data.decode("ascii", errors="replace")
    if not text.lstrip().startswith("solid"):
        raise ValueError(f"mesh file {path}: neither a binary STL (its size does not match its triangle count) nor "
                         "an ASCII one (no 'solid' header)")
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if parts and parts[0] == "vertex":
            try:
                rows.append([float(x) for x in parts[1:]])
            except ValueError:
                rows.append([])
            if len(rows[-1]) != 3:
                raise ValueError(f"mesh file {path}, line {number}: cannot read a vertex from {line.strip()!r}")
    return np.array(rows, dtype=float).reshape(-1, 3)


# ---------------------------------------------------------------------------------------------- the hull
def convex_hull(points: np.ndarray, what: str = "point cloud") -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of ``points`` (k, 3): its vertices (h, 3), a subset of the points, and its triangles
    (f, 3) (indices into those vertices, counter-clockwise seen from outside).

    Points within 1e-8 of the cloud's extent of a face's plane are left off the hull; coplanar faces are not merged
    (a cube's face is two triangles). Checked: every point lies on the inner side of every face's plane, to
    ``TOLERANCE`` (1e-6) of the extent (a hull that fails, from round-off on nearly coplanar points, is rebuilt with
    coarser tolerances, 1e-7 and 1e-6).

    Raises:
        ValueError: naming ``what``, if the points are not finite (k, 3), span no volume (fewer than 4 distinct
            points, all on a line or a plane: thinner than 1e-7 of their extent), or no hull passes the check.
    """
    p = np.unique(finite_array(what, points, (None, 3)), axis=0)
    if p.shape[0] < 4:
        raise ValueError(f"{what}: a hull needs 4 distinct points not on one plane, got {p.shape[0]}")
    extent = float(np.max(p.max(axis=0) - p.min(axis=0)))
    simplex = _simplex(p, extent, what)
    worst = np.inf
    for eps in _EPS:
        try:
            v, f = _QuickHull(p, simplex, eps * extent).run()
        except RuntimeError:
            continue
        worst = _outside(p, v, f)
        if worst <= TOLERANCE * extent:
            return v, f
    raise ValueError(f"{what}: no convex hull found (numerically degenerate; the best has points {worst:.3g} outside "
                     f"a face's plane, extent {extent:.3g})")


def _outside(p: np.ndarray, v: np.ndarray, f: np.ndarray) -> float:
    """How far (the largest height) any point of ``p`` lies outside the plane of a face of (v, f)."""
    a = v[f[:, 0]]
    n = np.cross(v[f[:, 1]] - a, v[f[:, 2]] - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    off = np.einsum("ij,ij->i", n, a)
    worst = -np.inf
    for start in range(0, p.shape[0], 2048):  # in blocks: (2048, f) heights at a time
        worst = max(worst, float((p[start:start + 2048] @ n.T - off).max()))
    return worst


def _simplex(p: np.ndarray, extent: float, what: str) -> list[int]:
    """Four points spanning a tetrahedron as large as cheaply found: the farthest pair among the axis extremes,
    the point farthest from their line and the one farthest from their plane."""
    ext = np.unique(np.concatenate([p.argmin(axis=0), p.argmax(axis=0)]))
    d = np.linalg.norm(p[ext][:, None] - p[ext][None], axis=2)
    i, j = np.unravel_index(np.argmax(d), d.shape)
    a, b = int(ext[i]), int(ext[j])
    u = (p[b] - p[a]) / np.linalg.norm(p[b] - p[a])
    r = p - p[a]
    off_line = np.linalg.norm(r - np.outer(r @ u, u), axis=1)
    c = int(np.argmax(off_line))
    if off_line[c] <= _FLAT * extent:
        raise ValueError(f"{what} is degenerate: all its points lie on a line (flat, no volume)")
    n = np.cross(p[b] - p[a], p[c] - p[a])
    n /= np.linalg.norm(n)
    off_plane = r @ n
    d_ = int(np.argmax(np.abs(off_plane)))
    if abs(off_plane[d_]) <= _FLAT * extent:
        raise ValueError(f"{what} is degenerate: all its points lie on a plane (flat, thickness "
                         f"{abs(off_plane[d_]):.3g} of extent {extent:.3g})")
    return [a, b, c, d_]


class _QuickHull:
    """Quickhull with conflict lists: every point outside the hull is assigned to one face it lies in front of;
    a face's farthest point is added next, its visible faces (found by walking from that face) give way to a fan
    from the horizon to it, and their points are re-assigned to the new faces (or dropped, now inside)."""

    def __init__(self, p: np.ndarray, simplex: list[int], eps: float):
        self.p, self.eps = p, eps
        self.faces: list[tuple[int, int, int]] = []
        self.normals: list[np.ndarray] = []
        self.offsets: list[float] = []
        self.alive: list[bool] = []
        self.edge: dict[tuple[int, int], int] = {}  # directed edge (a, b) -> the face that has it
        self.conflicts: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # face -> its outside points, their heights
        a, b, c, d = simplex
        if np.dot(np.cross(p[b] - p[a], p[c] - p[a]), p[d] - p[a]) > 0.0:  # d must lie behind (a, b, c)
            b, c = c, b
        new = [self._add(f) for f in ((a, b, c), (a, d, b), (b, d, c), (c, d, a))]
        self._assign(np.setdiff1d(np.arange(p.shape[0]), simplex), new)

    def _add(self, f: tuple[int, int, int]) -> int:
        p = self.p
        n = np.cross(p[f[1]] - p[f[0]], p[f[2]] - p[f[0]])
        norm = np.linalg.norm(n)
        n = n / norm if norm > 0.0 else n
        k = len(self.faces)
        for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            if e in self.edge:
                raise RuntimeError(f"convex hull: edge {e} on two faces (numerical failure)")
            self.edge[e] = k
        self.faces.append(f)
        self.normals.append(n)
        self.offsets.append(float(n @ p[f[0]]))
        self.alive.append(True)
        return k

    def _remove(self, k: int) -> None:
        f = self.faces[k]
        for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            del self.edge[e]
        self.alive[k] = False

    def _height(self, k: int, i: int) -> float:
        return float(self.normals[k] @ self.p[i]) - self.offsets[k]

    def _assign(self, idx: np.ndarray, faces: list[int]) -> None:
        """Give each point of ``idx`` to the face of ``faces`` it lies farthest in front of (none if behind all)."""
        if idx.size == 0 or not faces:
            return
        N = np.array([self.normals[k] for k in faces])
        h = self.p[idx] @ N.T - np.array([self.offsets[k] for k in faces])
        best = np.argmax(h, axis=1)
        hb = h[np.arange(idx.size), best]
        out = hb > self.eps
        idx, best, hb = idx[out], best[out], hb[out]
        order = np.argsort(best, kind="stable")
        idx, best, hb = idx[order], best[order], hb[order]
        if idx.size == 0:
            return
        cuts = np.flatnonzero(np.diff(best)) + 1  # one run of points per face
        for s, group, heights in zip(np.concatenate([[0], cuts]), np.split(idx, cuts), np.split(hb, cuts)):
            self.conflicts[faces[int(best[s])]] = (group, heights)

    def run(self) -> tuple[np.ndarray, np.ndarray]:
        while self.conflicts:
            k, (idx, heights) = self.conflicts.popitem()
            j = int(np.argmax(heights))
            i = int(idx[j])
            visible, horizon = self._visible(i, k)
            orphans = [np.delete(idx, j)]
            for g in visible:
                self._remove(g)
                if g in self.conflicts:
                    orphans.append(self.conflicts.pop(g)[0])
            new = [self._add((a, b, i)) for a, b in horizon]
            self._assign(np.concatenate(orphans), new)
        keep = [f for f, alive in zip(self.faces, self.alive) if alive]
        faces = np.array(keep, dtype=np.int64)
        used, inverse = np.unique(faces, return_inverse=True)
        return self.p[used].copy(), inverse.reshape(faces.shape)

    def _visible(self, i: int, start: int) -> tuple[list[int], list[tuple[int, int]]]:
        """The faces that point ``i`` lies in front of, connected to ``start``, and the horizon: the directed
        edges of those faces whose other face is not visible, in the visible faces' order."""
        visible, horizon = [start], []
        seen = {start: True}
        stack = [start]
        while stack:
            k = stack.pop()
            a, b, c = self.faces[k]
            for e in ((a, b), (b, c), (c, a)):
                g = self.edge[(e[1], e[0])]
                if g not in seen:
                    seen[g] = self._height(g, i) > self.eps
                    if seen[g]:
                        visible.append(g)
                        stack.append(g)
                if not seen[g]:
                    horizon.append(e)
        return visible, horizon


# ---------------------------------------------------------------------------------------------- shapes
def hull_shape(points: np.ndarray, what: str = "point cloud") -> Convex:
    """``shapes.Convex`` of the convex hull of ``points`` (k, 3) m (see ``convex_hull``)."""
    v, f = convex_hull(points, what)
    return Convex(v, f)


def load_convex(path: str | os.PathLike, scale: np.ndarray | tuple[float, float, float] = (1.0, 1.0, 1.0)) -> Convex:
    """The convex hull of a mesh file's vertices, each coordinate multiplied by ``scale`` (3,) (URDF
    ``<mesh scale>``; the file's units times scale are metres). Hulls are cached per file (path, size and
    modification time) and scale.

    Raises:
        ValueError: naming the file, if it is missing, unreadable, of an unknown format, or flat (no volume).
    """
    path = Path(path).resolve()
    s = finite_array(f"mesh {path} scale", scale, (3,))
    if np.any(s == 0.0):
        raise ValueError(f"mesh {path} scale must have non-zero entries, got {s.tolist()}")
    try:
        st = path.stat()
    except OSError:
        raise ValueError(f"mesh file {path} does not exist") from None
    return _load(str(path), st.st_size, st.st_mtime_ns, tuple(float(x) for x in s))


@functools.lru_cache(maxsize=128)
def _load(path: str, size: int, mtime: int, scale: tuple[float, float, float]) -> Convex:
    v = read_vertices(path) * np.asarray(scale)
    shape = hull_shape(v, f"mesh file {path}")
    shape.vertices.setflags(write=False)
    shape.faces.setflags(write=False)
    return shape
