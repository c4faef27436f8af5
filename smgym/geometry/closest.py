"""Closest points of round shapes (spheres and capsules: a segment swept by a ball) against round shapes and boxes,
compiled by numba: the narrow phase of the distance rows where both shapes are of these kinds.

A capsule of radius r around the segment p..q (a sphere: p = q) is the set of points within r of the segment, so

* against another round shape: d = |c_a - c_b| - r_a - r_b with c_a, c_b the closest points of the two segments
  (Ericson, *Real-Time Collision Detection*, 5.1.9). Exact for overlaps too while the segments do not cross (the
  Minkowski difference of two segments is flat);
* against a box of half sizes h: d = min over the segment of sdf(x) - r, with sdf the box's signed distance
  function, |max(|x| - h, 0)| + min(max_k (|x_k| - h_k), 0), in the box's frame. sdf is convex, so along the segment
  it has one minimum, found exactly (``_segment_box_t``, no iteration). Separated, this is the distance.
  Overlapping, it is minus the depth of the segment's deepest point: at most the penetration depth of the two
  shapes (the translation that separates them), equal to it when a box face is the one to push through; it is 0
  when they touch, like the true signed distance.

Each returns (d, p_a, p_b, n): the signed distance (m), witness points (3,) on a and on b, and the unit direction n
(3,) in which moving b away from a increases d (from a to b when separated), as ``smgym.geometry.normal``. The same
results as python-fcl's distance for separated pairs (to rounding; tests/test_closest.py).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit

_TINY = 1e-24  # m^2: a segment shorter than 1e-12 m is a point


@njit(cache=True, inline="always")
def _clamp01(x: float) -> float:
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@njit(cache=True, inline="always")
def segment_params(p1, d1, p2, d2) -> tuple[float, float]:
    """(s, t) in [0, 1]^2 of the closest points p1 + s d1 and p2 + t d2 of two segments (points (3,) and their
    directions, end minus start); a segment of zero length is a point. Parallel segments: s = 0 (Ericson 5.1.9)."""
    r0, r1, r2 = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    f = d2[0] * r0 + d2[1] * r1 + d2[2] * r2
    if a <= _TINY and e <= _TINY:
        return 0.0, 0.0
    if a <= _TINY:
        return 0.0, _clamp01(f / e)
    c = d1[0] * r0 + d1[1] * r1 + d1[2] * r2
    if e <= _TINY:
        return _clamp01(-c / a), 0.0
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    denom = a * e - b * b
    s = _clamp01((b * f - c * e) / denom) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        return _clamp01(-c / a), 0.0
    if t > 1.0:
        return _clamp01((b - c) / a), 1.0
    return s, t


@njit(cache=True, inline="always")
def round_round_into(p1, d1, r1: float, p2, d2, r2: float, pa, pb, n) -> float:
    """``round_round`` without allocating: the witnesses and the direction written into ``pa``, ``pb``, ``n`` (3,);
    returns d."""
    s, t = segment_params(p1, d1, p2, d2)
    dist2 = 0.0
    for k in range(3):
        pa[k] = p1[k] + s * d1[k]  # the segments' closest points, for now
        pb[k] = p2[k] + t * d2[k]
        n[k] = pb[k] - pa[k]
        dist2 += n[k] * n[k]
    dist = math.sqrt(dist2)
    if dist > 0.0:
        for k in range(3):
            n[k] /= dist
    else:
        n[0], n[1], n[2] = 0.0, 0.0, 1.0
    for k in range(3):
        pa[k] += r1 * n[k]
        pb[k] -= r2 * n[k]
    return dist - r1 - r2


@njit(cache=True)
def round_round(p1, d1, r1: float, p2, d2, r2: float):
    """Two capsules (segment p + [0, 1] d, radius r; a sphere has d = 0): (d, p_a, p_b, n). Where the segments meet
    (no direction between them), n is z."""
    pa, pb, n = np.empty(3), np.empty(3), np.empty(3)
    d = round_round_into(p1, d1, r1, p2, d2, r2, pa, pb, n)
    return d, pa, pb, n


@njit(cache=True)
def _inside_depth(P, D, h, t: float) -> float:
    """max_k (|x_k| - h_k) at x = P + t D: the box's sdf where x is inside (< 0), a lower bound on it outside."""
    q = -math.inf
    for k in range(3):
        v = abs(P[k] + t * D[k]) - h[k]
        if v > q:
            q = v
    return q


@njit(cache=True)
def _outside_sq(P, D, h, t: float) -> float:
    """sum_k max(|x_k| - h_k, 0)^2 at x = P + t D: the squared distance to the box (0 inside)."""
    g = 0.0
    for k in range(3):
        v = abs(P[k] + t * D[k]) - h[k]
        if v > 0.0:
            g += v * v
    return g


@njit(cache=True)
def _segment_box_t(P, D, h) -> float:
    """The t in [0, 1] where the box's sdf is least along P + t D (box frame), exactly: the sdf is convex, inside
    the maximum of the six lines +-(P_k + t D_k) - h_k (least at an end or where two lines cross), outside the
    root of a piecewise quadratic whose pieces end where a coordinate crosses a face (least on one piece, at its
    vertex or an end)."""
    best_t, best = 0.0, _inside_depth(P, D, h, 0.0)
    q1 = _inside_depth(P, D, h, 1.0)
    if q1 < best:
        best_t, best = 1.0, q1
    for i in range(6):  # line i: s_i (P_k + t D_k) - h_k
        ki, si = i // 2, 1.0 - 2.0 * (i % 2)
        for j in range(i + 1, 6):
            kj, sj = j // 2, 1.0 - 2.0 * (j % 2)
            slope = si * D[ki] - sj * D[kj]
            if slope == 0.0:
                continue
            t = (h[ki] - h[kj] - si * P[ki] + sj * P[kj]) / slope
            if 0.0 < t < 1.0:
                q = _inside_depth(P, D, h, t)
                if q < best:
                    best_t, best = t, q
    if best < 0.0:  # the segment enters the box: the deepest point
        return best_t
    cuts = np.empty(8)  # outside: the pieces' ends, sorted
    cuts[0], cuts[1], count = 0.0, 1.0, 2
    for k in range(3):
        if D[k] != 0.0:
            for side in (-1.0, 1.0):
                t = (side * h[k] - P[k]) / D[k]
                if 0.0 < t < 1.0:
                    cuts[count] = t
                    count += 1
    c = np.sort(cuts[:count])
    best_t, best = 0.0, _outside_sq(P, D, h, 0.0)
    for m in range(count - 1):
        a, b = c[m], c[m + 1]
        mid = 0.5 * (a + b)
        num = 0.0
        den = 0.0
        for k in range(3):  # the coordinates outside on this piece, and on which side
            x = P[k] + mid * D[k]
            if x > h[k]:
                num += D[k] * (P[k] - h[k])
                den += D[k] * D[k]
            elif x < -h[k]:
                num += D[k] * (P[k] + h[k])
                den += D[k] * D[k]
        t = a if den == 0.0 else min(max(-num / den, a), b)
        g = _outside_sq(P, D, h, t)
        if g < best:
            best_t, best = t, g
    g = _outside_sq(P, D, h, 1.0)
    if g < best:
        best_t = 1.0
    return best_t


@njit(cache=True)
def round_box(p, d, r: float, T, h):
    """A capsule (segment p + [0, 1] d in the world, radius r) against the box of half sizes ``h`` (3,) whose frame
    is at ``T`` (4, 4): (d, p_a, p_b, n), see the module docstring."""
    P = np.empty(3)  # the segment in the box's frame: R^T (p - o), R^T d
    D = np.empty(3)
    for k in range(3):
        P[k] = T[0, k] * (p[0] - T[0, 3]) + T[1, k] * (p[1] - T[1, 3]) + T[2, k] * (p[2] - T[2, 3])
        D[k] = T[0, k] * d[0] + T[1, k] * d[1] + T[2, k] * d[2]
    t = _segment_box_t(P, D, h) if D[0] * D[0] + D[1] * D[1] + D[2] * D[2] > _TINY else 0.0
    x = P + t * D
    sdf = math.sqrt(_outside_sq(P, D, h, t)) + min(_inside_depth(P, D, h, t), 0.0)  # the box's sdf at x
    box_point = x.copy()
    g = np.zeros(3)  # the sdf's gradient at x: outward, unit
    if sdf > 0.0:
        for k in range(3):
            box_point[k] = min(max(x[k], -h[k]), h[k])
        g = (x - box_point) / sdf
    else:  # inside: out through the nearest face
        k = 0
        best = abs(x[0]) - h[0]
        for j in (1, 2):
            if abs(x[j]) - h[j] > best:
                k, best = j, abs(x[j]) - h[j]
        side = 1.0 if x[k] >= 0.0 else -1.0
        g[k] = side
        box_point[k] = side * h[k]
    n = np.empty(3)  # -R g: from the capsule towards the box
    pb = np.empty(3)  # o + R box_point
    for k in range(3):
        n[k] = -(T[k, 0] * g[0] + T[k, 1] * g[1] + T[k, 2] * g[2])
        pb[k] = T[k, 3] + T[k, 0] * box_point[0] + T[k, 1] * box_point[1] + T[k, 2] * box_point[2]
    c = p + t * d
    return sdf - r, c + r * n, pb, n
