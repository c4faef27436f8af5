"""A capsule that holds a shape: the round stand-in of a link's collision mesh, so that its distances have closed
forms (``smgym.geometry.closest``) and the capsule keeps d_safe where the mesh it holds keeps at least that.

For each of the points' three principal axes u: the smallest circle holding the points projected on the plane
normal to u (Welzl's algorithm), of radius r, gives the capsule's axis line and radius; along it the segment is as
short as holds every point (a point at axial coordinate a, at rho <= r from the line, needs the segment to reach
a -+ sqrt(r^2 - rho^2)). The axis of the smallest volume wins.
"""

from __future__ import annotations

import math

import numpy as np

from .shapes import Box, Capsule, Cylinder, Shape

_SLACK = 1e-9  # m, added to the radius so that rounding never leaves a point outside


def _circle_of(points: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """The smallest circle through 1-3 boundary points (2,): centre (2,) and radius."""
    if len(points) == 1:
        return points[0], 0.0
    if len(points) == 2:
        c = 0.5 * (points[0] + points[1])
        return c, float(np.linalg.norm(points[0] - c))
    a, b, c = points
    d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-18:  # collinear: the farthest pair
        pairs = [(a, b), (a, c), (b, c)]
        return max((_circle_of([p, q]) for p, q in pairs), key=lambda cr: cr[1])
    sa, sb, sc = a @ a, b @ b, c @ c
    centre = np.array([sa * (b[1] - c[1]) + sb * (c[1] - a[1]) + sc * (a[1] - b[1]),
                       sa * (c[0] - b[0]) + sb * (a[0] - c[0]) + sc * (b[0] - a[0])]) / d
    return centre, float(np.linalg.norm(a - centre))


def enclosing_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest circle holding ``points`` (k, 2): centre (2,) and radius (Welzl, iterative, seeded order)."""
    P = np.asarray(points, dtype=float)[np.random.default_rng(0).permutation(len(points))]
    eps = 1e-12
    c, r = P[0], 0.0
    for i in range(1, len(P)):
        if np.linalg.norm(P[i] - c) <= r + eps:
            continue
        c, r = P[i], 0.0
        for j in range(i):
            if np.linalg.norm(P[j] - c) <= r + eps:
                continue
            c, r = _circle_of([P[i], P[j]])
            for k in range(j):
                if np.linalg.norm(P[k] - c) > r + eps:
                    c, r = _circle_of([P[i], P[j], P[k]])
    return c, r


def capsule_around(vertices: np.ndarray) -> tuple[Capsule, np.ndarray]:
    """The capsule of smallest volume among the three principal axes' that holds ``vertices`` (k, 3) m: the
    capsule and its frame (4, 4) (z its axis, origin its middle) in the vertices' frame."""
    V = np.asarray(vertices, dtype=float)
    mean = V.mean(axis=0)
    _, axes = np.linalg.eigh(np.cov((V - mean).T) if len(V) > 1 else np.eye(3))
    best = None
    for u in axes.T:
        e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        Y = (V - mean) @ np.column_stack([e1, e2])
        c2, r = enclosing_circle(Y)
        r += _SLACK
        along = (V - mean) @ u
        reach = np.sqrt(np.maximum(r * r - ((Y - c2) ** 2).sum(axis=1), 0.0))
        lo, hi = float((along + reach).min()), float((along - reach).max())  # the segment must span hi..lo
        length = max(hi - lo, 0.0)
        volume = math.pi * r * r * length + 4.0 / 3.0 * math.pi * r ** 3
        if best is None or volume < best[0]:
            T = np.eye(4)
            T[:3, :3] = np.column_stack([e1, e2, u])
            T[:3, 3] = mean + c2[0] * e1 + c2[1] * e2 + 0.5 * (lo + hi) * u
            best = (volume, Capsule(r, length), T)
    return best[1], best[2]


_FITTED: dict[int, tuple] = {}  # id(shape) -> (shape, result): meshes come cached (load_convex), so fits can be


def round_stand_in(shape: Shape) -> tuple[Shape, np.ndarray]:
    """A sphere or capsule holding ``shape``, with its frame (4, 4) in the shape's frame: spheres and capsules are
    their own; a cylinder the capsule of its radius and length (its rims inside the end caps); a box or a convex
    mesh ``capsule_around`` its corners or vertices."""
    if shape.kind in ("sphere", "capsule"):
        return shape, np.eye(4)
    if isinstance(shape, Cylinder):
        return Capsule(shape.r, shape.length), np.eye(4)
    if isinstance(shape, Box):
        h = 0.5 * np.asarray(shape.size)
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
        return capsule_around(corners)
    hit = _FITTED.get(id(shape))
    if hit is None or hit[0] is not shape:
        hit = _FITTED[id(shape)] = (shape, capsule_around(shape.vertices))
    return hit[1]
