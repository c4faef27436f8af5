"""The compiled closest points (smgym.geometry.closest) against independent truth: a capsule against a box by dense
sampling of the box's signed distance function along the axis, capsule pairs against python-fcl's closed form."""

from __future__ import annotations

import numpy as np
import pytest

from smgym.geometry import Body, Capsule, Sphere, signed_distance
from smgym.geometry.closest import round_box, round_round
from smgym.robots.transforms import pose


def _rotation(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


def _axis(T, length):  # a capsule's segment: start and direction in the world
    p, q = T[:3, :3] @ [0, 0, -length / 2] + T[:3, 3], T[:3, :3] @ [0, 0, length / 2] + T[:3, 3]
    return p, q - p


def _box_sdf(X, h):
    q = np.abs(X) - h
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def test_capsule_box_matches_dense_sampling_of_the_box_sdf():
    """300 random capsules (some spheres: length 0) and turned boxes, 43 of them overlapping: d = the minimum of
    the sdf over 200,001 points of the axis, less the radius, to 5e-11 m where separated (measured 8.2e-12, the
    sampling's own error), never above it where overlapping; the witnesses lie on the box and at the capsule's
    surface, |p_b - p_a| = |d| along n."""
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 200_001)[:, None]
    overlaps = 0
    for i in range(300):
        r, length = 0.05, (0.0 if i % 10 == 0 else rng.uniform(0.01, 0.5))
        Ta, Tb, h = pose(rng.uniform(-0.5, 0.5, 3), _rotation(rng)), pose(rng.uniform(-0.3, 0.3, 3), _rotation(rng)), \
            rng.uniform(0.05, 0.3, 3)
        p, d = _axis(Ta, length)
        dist, pa, pb, n = round_box(p, d, r, Tb, h)
        truth = _box_sdf((p + t * d - Tb[:3, 3]) @ Tb[:3, :3], h).min() - r
        if truth > 0:  # the sdf is smooth at a separated minimum: the sampling errs to second order
            assert dist == pytest.approx(truth, abs=5e-11)
        else:  # inside it is piecewise linear: the samples miss the kink's bottom by up to |d| / 200,000
            assert truth - 5e-6 <= dist <= truth + 1e-12
        overlaps += dist < 0
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        assert abs(_box_sdf((pb - Tb[:3, 3]) @ Tb[:3, :3], h)) < 1e-12  # p_b on the box's surface
        np.testing.assert_allclose(pb - pa, dist * n, atol=1e-11)
    assert overlaps >= 30  # 43 of the 300


def test_capsule_pairs_match_python_fcl_closed_form():
    """300 random capsule and sphere pairs: the same d as python-fcl's closed-form capsule solver where separated
    (to 1e-12 m; measured 2.2e-16) and, overlapping, the segments' distance less the radii (fcl's EPA agrees to
    1e-5 m)."""
    rng = np.random.default_rng(1)
    for i in range(300):
        La, Lb = (0.0, 0.0) if i % 15 == 0 else rng.uniform(0.0, 0.5, 2)
        ra, rb = 0.05, 0.07
        Ta, Tb = pose(rng.uniform(-0.4, 0.4, 3), _rotation(rng)), pose(rng.uniform(-0.4, 0.4, 3), _rotation(rng))
        (p1, d1), (p2, d2) = _axis(Ta, La), _axis(Tb, Lb)
        d, pa, pb, n = round_round(p1, d1, ra, p2, d2, rb)
        shape = lambda r, L: Capsule(r, L) if L > 0 else Sphere(r)  # noqa: E731
        ref, fa, fb = signed_distance(Body(shape(ra, La), Ta), Body(shape(rb, Lb), Tb))
        assert d == pytest.approx(ref, abs=1e-12 if ref > 0 else 1e-5), (i, d, ref)
        np.testing.assert_allclose(pb - pa, d * n, atol=1e-12)
        if ref > 1e-6:
            np.testing.assert_allclose(pa, fa, atol=1e-9)
            np.testing.assert_allclose(pb, fb, atol=1e-9)


def test_a_segment_through_a_box_is_as_deep_as_its_deepest_point():
    """A capsule along x through the middle of a box of half sizes (0.3, 0.2, 0.1): its deepest point is 0.1 m
    inside (the z faces), so d = -0.1 - r, pushed out along z."""
    T = pose([0.05, 0.0, 0.0])
    d, pa, pb, n = round_box(np.array([-0.5, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 0.02, T, np.array([0.3, 0.2, 0.1]))
    assert d == pytest.approx(-0.12, abs=1e-12)
    assert abs(n[2]) == pytest.approx(1.0) and abs(pb[2]) == pytest.approx(0.1)
