"""The paper's two case studies (Sec. 6) end to end, against what its text and Figs. 9-14 state."""

from __future__ import annotations

import numpy as np
import pytest

from smgym import casestudy, metrics, scenario


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("paper-6r", "paper-puma560"):
        sc = scenario.load(name)
        for filt in ("sliding-mode", "none"):
            tr = casestudy.run(sc, filt)
            out[name, filt] = (tr, metrics.summary(tr))
    return out


def phases(mask: np.ndarray, t: np.ndarray, gap_s: float) -> list[tuple[float, float]]:
    """Runs of True in ``mask`` as (start, end) times, merging runs separated by less than ``gap_s``."""
    idx = np.flatnonzero(mask)
    if not idx.size:
        return []
    breaks = np.flatnonzero(np.diff(t[idx]) > gap_s)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends)]


# tracking error after 0.5 s (m), about 3x the measured rms / max: 6R 1.168 / 6.907 mm, PUMA 0.032 / 0.262 mm
TRACKING = {"paper-6r": (3.5e-3, 20e-3), "paper-puma560": (0.1e-3, 0.8e-3)}


@pytest.mark.parametrize("name", ["paper-6r", "paper-puma560"])
def test_the_path_is_finished_and_the_tracking_error_goes_to_zero(runs, name):
    tr, s = runs[name, "sliding-mode"]
    assert s["completed"] and not s["blocked"]
    err = np.linalg.norm(tr.p_ref - tr.p, axis=1)
    e0 = np.linalg.norm(tr.scenario.ep0)
    assert err[0] == pytest.approx(e0, rel=0.02)
    # after the transient of K_p = 20 1/s the error is a small fraction of e_p(0) (316 mm, 112 mm): "the tracking
    # error is made zero"
    rms, top = TRACKING[name]
    assert s["tracking_rms"] < rms
    assert s["tracking_max"] < top


def test_6r_takes_about_eleven_thousand_steps(runs):
    """The 6R path of eq. (59) takes about 5.5 s (11,000 steps of 0.5 ms), far longer than the 1.57 s of the
    unsupervised run at lambda_dot_max = 4 rad/s, because f_AR < 1 most of the time (Fig. 11)."""
    _, s = runs["paper-6r", "sliding-mode"]
    _, free = runs["paper-6r", "none"]
    assert abs(s["steps"] - 11_088) <= 300  # measured 11,088 steps (5.5435 s); f_AR decides the pace
    assert free["duration_s"] == pytest.approx(2 * np.pi / 4.0, abs=1e-3)


def test_6r_has_two_phases_without_an_active_constraint_near_1_5_and_5_3_seconds(runs):
    """Sec. 6.2.4: the supervisor is in sliding mode throughout, except in two phases around t = 1.5 s and
    t = 5.3 s where no constraint is active, f_AR = 1 and b_SM = 0."""
    tr, _ = runs["paper-6r", "sliding-mode"]
    after = tr.t > 0.1  # the first samples, before any constraint is reached
    free = phases(~tr.active.any(axis=1) & after, tr.t, gap_s=1.5 * tr.scenario.Ts)  # unbroken runs
    long_free = [(a, b) for a, b in free if b - a > 0.03]
    assert len(long_free) == 2
    (a1, b1), (a2, b2) = long_free
    assert 1.2 < a1 < 1.5 < b1 < 1.8
    assert 4.8 < a2 < b2 < 5.5
    for a, b in long_free:
        inside = (tr.t > a + 0.05) & (tr.t < b)
        assert tr.f_ar[inside].min() > 0.9
    assert np.median(tr.f_ar[after]) < 0.5  # f_AR < 1 elsewhere


def test_6r_footnote_7(runs):
    """phi_1, phi_2 are always fulfilled (R_c > 2L); phi_6, the tracking point, fails transversality."""
    tr, s = runs["paper-6r", "sliding-mode"]
    assert s["max_sigma"]["sigma1"] < -0.5 and s["max_sigma"]["sigma2"] < -0.1
    assert s["unsupervised"] == ["sigma6"]
    assert "sigma6" not in s["ever_active"]


def test_puma_supervisor_acts_in_separate_phases_with_b_sm_zero_between(runs):
    """Sec. 6.3.4: the supervisor operates (b_SM non-zero) only while some constraint is active, which
    happens in separate phases (the paper counts six; see the README for what smgym counts)."""
    tr, _ = runs["paper-puma560", "sliding-mode"]
    act = tr.active.any(axis=1)
    assert len(phases(act, tr.t, gap_s=0.02)) == 5  # measured five (the paper counts six)
    # time since the last active sample
    last = np.maximum.accumulate(np.where(act, np.arange(act.size), -10**9))
    idle = (np.arange(act.size) - last) * tr.scenario.Ts
    u_plus = tr.scenario.supervisor.u_plus
    assert tr.b_norm[idle > 0.05].max() < 0.01 * u_plus  # the filter (40) has decayed: e^(-alpha 0.05)
    assert tr.b_norm[act].mean() > 0.1 * u_plus


def test_puma_p1_is_static_and_p5_is_between_p4_and_p6(runs):
    """Footnote 8."""
    tr, _ = runs["paper-puma560", "sliding-mode"]
    sc = tr.scenario
    pts = np.array([sc.robot.forward(q).points for q in tr.q[::500]])
    np.testing.assert_allclose(pts[:, 0], 0.0, atol=1e-12)
    a, b, c = pts[:, 3], pts[:, 4], pts[:, 5]
    cross = np.cross(b - a, c - a)
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)


def test_puma_keeps_every_constraint_within_the_chattering_bound(runs):
    _, s = runs["paper-puma560", "sliding-mode"]
    assert s["exceeds_bound"] == []
    assert s["max_violation"] <= min(s["chattering_bound"][n] for n in s["ever_active"])
    assert all(s["max_sigma"][n] <= 0.0 for n in s["max_sigma"] if n.startswith("sigma_q"))  # |q_norm| <= 1


def test_6r_keeps_every_constraint_but_sigma7_within_eq_51(runs):
    """sigma7 (p3 outside R_3) exceeds eq. (51) because there the sliding mode cannot hold with ||u_SM|| = 1:
    the reported lower bound u^phi is above u_plus, so the auto-regulation holds the constraint by slowing
    the task, and its own chattering, Ts alpha_AR K (drive), sets the band. Check both statements."""
    tr, s = runs["paper-6r", "sliding-mode"]
    sc = tr.scenario
    assert s["exceeds_bound"] == ["sigma7"]
    i = sc.constraints.index("sigma7")
    act = tr.active[:, i]
    assert np.percentile(tr.u_lower[act], 90) > sc.supervisor.u_plus
    p = sc.supervisor
    ar_band = p.Ts * p.alpha_ar * sc.constraints.K[i] * np.maximum(tr.drive[act, i], 0.0) * (1 - tr.f_ar[act])
    assert s["max_sigma"]["sigma7"] <= ar_band.max()


@pytest.mark.parametrize("name", ["paper-6r", "paper-puma560"])
def test_without_the_supervisor_the_same_runs_violate(runs, name):
    _, sm = runs[name, "sliding-mode"]
    _, free = runs[name, "none"]
    bound = max(free["chattering_bound"].values())
    assert free["max_violation"] > 10 * bound
    assert free["max_violation"] > 5 * sm["max_violation"]
    assert free["completed"]


def test_the_null_space_does_not_depend_on_the_sign_lapack_gives_singular_vectors(monkeypatch):
    """The null-space map is the projector I - V_r V_r^T, so flipping the signs of singular vector pairs (U column i
    with V^T row i: the same J) must leave it unchanged at every Jacobian of a run; and the compiled normal equations
    that the loop takes for a well-conditioned J (``Resolver.pinv``, the supervisor's projector) give the SVD's J^+
    and B to round-off (measured 4.4e-16 and 6.7e-16 at most)."""
    from smgym.resolution import NullSpace
    from smgym.resolution import svd as module

    sc = scenario.load("paper-6r", ["t_max=0.4"])
    tr = casestudy.run(sc)
    Js = [sc.task.jacobian(sc.robot.forward(q)) for q in tr.q[::4]]
    plain = [sc.resolver(J) for J in Js]
    rng = np.random.default_rng(0)
    svd = np.linalg.svd
    flipped = []

    def flipping_svd(a, full_matrices=True, **kw):
        U, s, Vt = svd(a, full_matrices=full_matrices, **kw)
        signs = rng.choice([-1.0, 1.0], size=s.shape[0])
        flipped.append(bool((signs < 0).any()))
        return U * signs, s, Vt * signs[:, None]

    monkeypatch.setattr(module.np.linalg, "svd", flipping_svd)
    null = NullSpace(sc.resolver)
    for J, ref in zip(Js, plain):
        np.testing.assert_allclose(sc.resolver(J).B, ref.B, atol=1e-12)
        null.update(J)
        np.testing.assert_allclose(null.matrix(), ref.B, atol=1e-12)
        np.testing.assert_allclose(sc.resolver.pinv(J), ref.pinv, atol=1e-12)
    assert sum(flipped) > 100
