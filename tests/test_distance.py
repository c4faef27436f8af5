"""Distance rows (issue 11.2): sigma, its gradient and its time derivative against independent truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from smgym import scenario
from smgym.constraints import ConstraintSet
from smgym.constraints.distance import Distance
from smgym.geometry import Box, Capsule, Sphere
from smgym.geometry.motion import Linear
from smgym.robots.transforms import pose, rpy, translation


@dataclass(frozen=True)
class _Link:  # the fields of smgym.geometry.links.LinkShape
    name: str
    link: int
    shape: object
    offset: np.ndarray


def _moving(start, velocity):  # an obstacle at ``start`` (3,) moving at a constant velocity
    return Linear(translation(*start), velocity)


@dataclass(frozen=True)
class _Obstacle:
    name: str
    shape: object
    motion: object


def _iiwa():
    sc = scenario.load("iiwa-track")
    chain = sc.robot
    links = [_Link(f"link{k}", k, Capsule(0.06, 0.2), translation(0.0, 0.0, 0.1)) for k in range(2, 8)]
    return sc, chain, links


def _rows(chain, links, obstacles, pairs, **kw):
    return ConstraintSet(chain, [Distance(links, obstacles, pairs, **kw)])


def _fd_grad(cs, chain, q, h):
    fd = np.empty((cs.size, chain.n))
    for j in range(chain.n):
        dq = np.zeros(chain.n)
        dq[j] = h
        fd[:, j] = (cs.evaluate(chain.forward(q + dq)).sigma - cs.evaluate(chain.forward(q - dq)).sigma) / (2 * h)
    return fd


def test_gradients_match_finite_differences_for_obstacle_and_self_pairs():
    """Through python-fcl (``closed_form=False``): grad against central differences of sigma along each joint:
    separated pairs (python-fcl's closed forms) to
    4e-10 with h = 1e-6 rad (measured 1.2e-10, the differences' rounding); with link6 inside the ball (python-fcl's
    signed EPA path, accurate to about 1e-6 m) to 1.5e-3 with h = 1e-4 (measured 4.6e-4)."""
    sc, chain, links = _iiwa()
    rng = np.random.default_rng(4)
    q = sc.q0 + rng.uniform(-0.3, 0.3, chain.n)
    kin = chain.forward(q)
    six = kin.frames[6] @ links[4].offset  # link6's capsule
    side = np.cross(six[:3, 2], [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    for gap, h, tol in ((0.2, 1e-6, 4e-10), (-0.03, 1e-4, 1.5e-3)):  # the ball's surface gap to link6's capsule (m)
        ball = _Obstacle("ball", Sphere(0.05), _moving(six[:3, 3] + (0.11 + gap) * side, [0.0, 0.0, 0.0]))
        pairs = [("link7", "ball"), ("link6", "ball"), ("link2", "link7")]
        cs = _rows(chain, links, [ball], pairs, d_safe=0.01, influence=2.0, closed_form=False)
        ev = cs.evaluate(kin)
        assert np.all(np.abs(ev.grad).sum(axis=1) > 0), ev.grad
        assert abs(ev.sigma[1] - (0.01 - gap)) < 1e-5 and (ev.sigma < 0.01).sum() == (3 if gap > 0 else 2)
        np.testing.assert_allclose(ev.grad, _fd_grad(cs, chain, q, h), rtol=0, atol=tol)
    assert cs.names == ("ball/link7", "ball/link6", "self/link2-link7")


def _ball_box_self(closed_form: bool, gap: float):
    """Rows of link shapes against a ball, a moving box (both ``gap`` m from a capsule's side; < 0 overlaps) and
    each other, at a configuration near iiwa-track's q0: (set, chain, q)."""
    sc, chain, links = _iiwa()
    q = sc.q0 + np.random.default_rng(4).uniform(-0.3, 0.3, chain.n)
    kin = chain.forward(q)
    six, four = kin.frames[6] @ links[4].offset, kin.frames[4] @ links[2].offset
    out6, out4 = (np.cross(T[:3, 2], [0.0, 0.0, 1.0]) for T in (six, four))
    ball = _Obstacle("ball", Sphere(0.05), _moving(six[:3, 3] + (0.11 + gap) * out6 / np.linalg.norm(out6), [0] * 3))
    turned = pose(four[:3, 3] + (0.13 + gap) * out4 / np.linalg.norm(out4), rpy(0.2, -0.4, 0.3))
    box = _Obstacle("box", Box((0.1, 0.14, 0.1)), Linear(turned, [0.1, -0.2, 0.3]))
    pairs = [("link7", "ball"), ("link6", "ball"), ("link2", "link7"), ("link4", "box"), ("link3", "box")]
    return _rows(chain, links, [ball, box], pairs, d_safe=0.01, influence=2.0, closed_form=closed_form), chain, q


@pytest.mark.parametrize("gap", [0.2, -0.03])
def test_the_compiled_closed_forms_match_finite_differences_and_python_fcl(gap):
    """The compiled narrow phase (capsules against a ball, a turned moving box and each other): grad against
    central differences along q (h = 1e-6 rad) to 1e-8 (measured 3.1e-9, the box rows; python-fcl's GJK gives
    5e-4 there), dsdt against differences along t to 1.5e-8 (measured 4.4e-9), and sigma as python-fcl's for
    separated pairs to 1e-4 m (measured 3.5e-5: fcl's GJK on the box; the round pairs agree to 1e-12)."""
    cs, chain, q = _ball_box_self(True, gap)
    fcl_rows = _ball_box_self(False, gap)[0]
    kin = chain.forward(q)
    ev = cs.evaluate(kin)
    assert np.all(np.abs(ev.grad).sum(axis=1) > 0), ev.grad
    np.testing.assert_allclose(ev.grad, _fd_grad(cs, chain, q, 1e-6), rtol=0, atol=1e-8)
    h, t = 1e-6, 0.3
    fd = (cs.evaluate(kin, t + h).sigma - cs.evaluate(kin, t - h).sigma) / (2 * h)
    np.testing.assert_allclose(cs.evaluate(kin, t).dsdt, fd, rtol=0, atol=1.5e-8)
    assert np.all(cs.evaluate(kin, t).dsdt[:3] == 0.0) and np.all(cs.evaluate(kin, t).dsdt[3:] != 0.0)
    ref = fcl_rows.evaluate(kin)
    separated = ref.sigma < 0.01
    assert separated.sum() == (5 if gap > 0 else 2)
    np.testing.assert_allclose(ev.sigma[separated], ref.sigma[separated], rtol=0, atol=1e-4)
    round_rows = separated & (np.arange(5) < 3)
    np.testing.assert_allclose(ev.sigma[round_rows], ref.sigma[round_rows], rtol=0, atol=1e-12)
    # overlapping (the ball 3 cm into link6, the box into link4 and link3): both say so, to within fcl's EPA for
    # the ball (measured 2.2e-7 m); the box rows are the deepest point's depth, never deeper than fcl's penetration
    # depth (here a face to push through: equal, to 3e-7 m)
    if gap < 0:
        assert ev.sigma[1] == pytest.approx(ref.sigma[1], abs=1e-6) and np.all(ev.sigma[3:] > 0.01)
        assert np.all(ev.sigma[3:] <= ref.sigma[3:] + 1e-6)


def test_the_time_derivative_of_a_moving_obstacle_matches_finite_differences():
    """dsdt against central differences along t (h = 1e-6 s) to 2e-10 (measured 6.3e-11)."""
    sc, chain, links = _iiwa()
    kin = chain.forward(sc.q0)
    start = kin.points[-1] + np.array([0.3, 0.0, 0.0])
    obstacles = [_Obstacle("ball", Sphere(0.05), _moving(start, [-0.4, 0.1, 0.05]))]
    cs = _rows(chain, links, obstacles, [("link7", "ball"), ("link5", "ball")], d_safe=0.01, influence=2.0)
    for t in (0.0, 0.1, 0.2):  # separated (at 0.4 the ball is inside d_safe)
        h = 1e-6
        fd = (cs.evaluate(kin, t + h).sigma - cs.evaluate(kin, t - h).sigma) / (2 * h)
        np.testing.assert_allclose(cs.evaluate(kin, t).dsdt, fd, rtol=0, atol=2e-10)
        assert np.all(cs.evaluate(kin, t).dsdt > 0)  # coming closer: sigma rises


def test_sigma_is_the_distance_near_the_boundary_and_saturates_smoothly_beyond_the_influence():
    """Along a straight approach of a ball to a fixed link: sigma = d_safe - d (scale 1) up to midway to the
    influence distance, constant with a zero gradient beyond it, and the gradient never jumps between samples."""
    sc, chain, links = _iiwa()
    kin = chain.forward(sc.q0)
    link = links[-1]
    centre = (kin.frames[link.link] @ link.offset)[:3, 3]
    out = np.cross(kin.frames[link.link][:3, 2], [1.0, 0.0, 0.0])
    out /= np.linalg.norm(out)
    sig, grads = [], []
    gaps = np.linspace(0.0, 0.3, 301)  # surface gap to the capsule's side
    for g in gaps:
        ball = _Obstacle("ball", Sphere(0.05), _moving(centre + out * (0.06 + 0.05 + g), [0, 0, 0]))
        ev = _rows(chain, [link], [ball], [("link7", "ball")], d_safe=0.02, influence=0.12).evaluate(kin)
        sig.append(ev.sigma[0])
        grads.append(ev.grad[0])
    sig, grads = np.array(sig), np.array(grads)
    inside = gaps <= 0.07  # midway between d_safe and the influence distance
    # measured 1.4e-17 (the compiled closed form; python-fcl's capsule-sphere gave 1.1e-8)
    np.testing.assert_allclose(sig[inside], 0.02 - gaps[inside], rtol=0, atol=1e-14)
    beyond = gaps > 0.12 + 1e-9  # at 0.12 itself, s' is 0 within rounding (1e-16)
    assert np.all(sig[beyond] == sig[-1]) and np.all(grads[beyond] == 0.0)
    assert np.all(np.diff(sig) <= 1e-12)  # monotone
    # no jump at 0.07 or 0.12: in the band s' falls by (1 mm) / (0.05 m) a sample, so the gradient by 0.02 |grad|
    # (measured 0.012 = 0.02 x 0.60); a jump would be |grad| itself
    steps = np.abs(np.diff(grads, axis=0)).max()
    assert steps <= 1.5 * np.abs(grads).max() * (gaps[1] - gaps[0]) / 0.05, steps


def test_the_broad_phase_skips_only_pairs_beyond_the_influence_distance():
    sc, chain, links = _iiwa()
    kin = chain.forward(sc.q0)
    far = _Obstacle("far", Sphere(0.05), _moving(kin.points[-1] + [2.0, 0.0, 0.0], [0, 0, 0]))
    d = Distance(links, [far], [(s.name, "far") for s in links], d_safe=0.02, influence=0.2)
    cs = ConstraintSet(chain, [d])
    ev = cs.evaluate(kin)
    assert np.all(ev.sigma == ev.sigma[0]) and np.all(ev.grad == 0.0) and ev.sigma[0] < -0.02


def test_bad_pairs_and_distances_are_errors_naming_them():
    sc, chain, links = _iiwa()
    ball = _Obstacle("ball", Sphere(0.05), _moving([1, 0, 0], [0, 0, 0]))
    with pytest.raises(ValueError, match=r"unknown link shape 'link9'"):
        Distance(links, [ball], [("link9", "ball")])
    with pytest.raises(ValueError, match=r"unknown obstacle or link shape 'wall'"):
        Distance(links, [ball], [("link7", "wall")])
    with pytest.raises(ValueError, match=r"influence must be a finite distance above d_safe"):
        Distance(links, [ball], [("link7", "ball")], d_safe=0.1, influence=0.05)
