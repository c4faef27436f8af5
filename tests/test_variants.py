"""Supervisor variants (smgym/supervisor/variants.py): "in-band" keeps the paper's 6R case study inside eq. (51) of
the paper's parameters, leaves the PUMA-560 case study as it is, and is never the default."""

from __future__ import annotations

import dataclasses
import json

import gymnasium as gym
import numpy as np
import pytest

from smgym import casestudy, metrics, scenario
from smgym.cli import main
from smgym.supervisor import VARIANTS, SlidingModeSupervisor, SupervisorParams
from smgym.supervisor.variants import AMPLITUDE_MARGIN, ENGAGE
from smgym.wrappers import SafetyFilter

VARIANT = "in-band"
BOUND = 5e-4 * 100.0 * 0.1 * 1.0  # eq. (51) with the paper's (viii), (v), (iv): Ts alpha K u_plus = 5.0e-3
MAX_DURATION = 5.7  # s, issue 10


def run(name: str, variant: str | None):
    sc = scenario.load(name)
    sc.supervisor = dataclasses.replace(sc.supervisor, variant=variant)
    tr = casestudy.run(sc)
    return tr, metrics.summary(tr)


@pytest.fixture(scope="module")
def runs():
    return {(name, v): run(name, v) for name in ("paper-6r", "paper-puma560") for v in (None, VARIANT)}


def supervised_max(s: dict) -> dict:
    return {n: v for n, v in s["max_sigma"].items() if n not in s["unsupervised"]}


def test_smgym_run_paper_6r_with_the_variant_stays_within_eq_51_and_5_7_s(tmp_path, capsys):
    js = tmp_path / "v.json"
    assert main(["run", "paper-6r", "--variant", VARIANT, "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    assert s["variant"] == VARIANT and s["completed"] and not s["blocked"]
    assert s["u_plus"] == 1.0 and list(s["chattering_bound"].values()) == pytest.approx([BOUND] * 9)
    top = supervised_max(s)
    assert s["exceeds_bound"] == [] and max(top.values()) <= BOUND
    # measured: sigma7 2.03e-3, sigma3 1.29e-3 (the paper's supervisor: 1.37e-2, 4.75e-3); 5.168 s (paper 5.5435 s)
    assert BOUND / 3 < top["sigma7"] < BOUND
    assert top["sigma3"] < BOUND / 2
    assert 5.168 / 1.1 < s["duration_s"] <= MAX_DURATION
    assert s["tracking_rms"] < 3 * 1.0e-3  # measured 1.00e-3 m (paper 1.17e-3)
    assert "variant=in-band" in capsys.readouterr().out


def test_the_default_is_still_the_paper_supervisor_whose_sigma7_exceeds_eq_51(runs):
    assert scenario.load("paper-6r").supervisor.variant is None
    _, paper = runs["paper-6r", None]
    _, var = runs["paper-6r", VARIANT]
    assert "variant" not in paper
    assert paper["exceeds_bound"] == ["sigma7"] and paper["max_sigma"]["sigma7"] > 2 * BOUND  # measured 1.37e-2
    assert var["max_sigma"]["sigma7"] < paper["max_sigma"]["sigma7"] / 3


def test_the_variant_stays_below_its_amplitude_cap_and_keeps_the_path(runs):
    tr, _ = runs["paper-6r", VARIANT]
    paper, _ = runs["paper-6r", None]
    sc = tr.scenario
    # item 3: ||u_SM|| <= AMPLITUDE_MARGIN u_plus, so ||b_SM|| (u_SM through eq. 40) too; measured 1.17 (paper 0.99)
    assert 1.0 < tr.b_norm.max() <= AMPLITUDE_MARGIN * sc.supervisor.u_plus
    np.testing.assert_allclose(tr.p_ref[-1], paper.p_ref[-1], atol=1e-9)  # the same path, to its end
    assert tr.f_ar.min() > paper.f_ar.min()  # measured 0.059 against 0.022: no deep f_AR dips of a limit cycle


def test_paper_puma560_is_not_worse_under_the_variant(runs):
    """The PUMA's f_AR releases raise phi by at most 0.36 of the band (51): the variant never engages, so the run
    is the paper's sample for sample: 4.457 s, max sigma 1.17e-3, tracking rms 3.24e-5 m either way."""
    trp, paper = runs["paper-puma560", None]
    trv, var = runs["paper-puma560", VARIANT]
    assert var["completed"] and var["exceeds_bound"] == []
    assert var["duration_s"] <= paper["duration_s"]
    assert var["max_violation"] <= paper["max_violation"]
    assert var["tracking_rms"] <= paper["tracking_rms"]
    np.testing.assert_array_equal(trv.q, trp.q)


def test_unknown_variants_are_refused_naming_the_value(capsys):
    with pytest.raises(ValueError, match=r"unknown supervisor variant 'nope'; valid variants are \['in-band'\]"):
        SupervisorParams(Ts=5e-4, alpha=100.0, u_plus=1.0, variant="nope")
    with pytest.raises(SystemExit):
        main(["run", "paper-6r", "--variant", "nope"])
    assert "invalid choice: 'nope'" in capsys.readouterr().err
    assert main(["run", "paper-6r", "--set", "variant=nope"]) == 2
    err = capsys.readouterr().err
    assert "supervisor.variant: unknown value 'nope'" in err and "in-band" in err
    with pytest.raises(ValueError, match="supervisor.variant: unknown value 'nope'"):
        gym.make("smgym/Planar6R-Track-v0", backend="kinematic", variant="nope")
    with pytest.raises(ValueError, match="unknown supervisor variant 'nope'"):
        SafetyFilter(gym.make("smgym/Planar6R-Track-v0", backend="kinematic"), variant="nope")


def test_the_variant_reaches_environments_and_the_safety_filter():
    env = gym.make("smgym/Planar6R-Track-v0", backend="kinematic", filter="sliding-mode", variant=VARIANT)
    assert env.unwrapped.scenario.supervisor.variant == VARIANT
    assert env.unwrapped.filter.supervisor.params.variant == VARIANT
    wrapped = SafetyFilter(gym.make("smgym/Planar6R-Track-v0", backend="kinematic"), variant=VARIANT)
    sup = wrapped.unwrapped.filter.supervisor
    assert sup.params.variant == VARIANT
    wrapped.reset(seed=0)
    for _ in range(3):
        wrapped.step(np.full(wrapped.action_space.shape, 0.5))
    assert set(VARIANTS) == {VARIANT}


G = 5e-4 * 100.0  # Ts alpha_AR of the case studies
GRAD = np.array([[1.0, 0.0]])
LIMIT = ENGAGE * 100.0 * 1.0 / 100.0  # engaged when drive (1 - f_AR) exceeds ENGAGE alpha u_plus / alpha_AR (1/s)


def variant_run(commands, sigmas):
    """The variant's supervisor (case-study Ts, alpha, alpha_AR, u_plus; one row sigma = q1, K = 0.1, joint space)
    fed the commands (k, 2) rad/s and the row's values sigma (k,): per sample (f_AR before, after, phi, info)."""
    p = SupervisorParams(Ts=5e-4, alpha=100.0, u_plus=1.0, alpha_ar=100.0, variant=VARIANT, initial="reach")
    sup = SlidingModeSupervisor([0.1], 2, p)
    out = []
    for cmd, sig in zip(commands, sigmas):
        f = sup.f_ar
        sup.step(np.array([sig]), GRAD, np.zeros(1), None, np.asarray(cmd, dtype=float))
        out.append((f, sup.f_ar, float(sup.info.phi[0]), sup.info))
    return out


def test_the_variant_s_auto_regulation_and_amplitude_follow_its_three_rules():
    """Sample by sample against the rules written out here: not engaged, the paper's Fig. 5 (f falls by Ts alpha_AR
    (0 - f) while the row is unfulfilled twice); engaged (drive (1 - f_AR) > ENGAGE alpha u_plus / alpha_AR), item 1
    (f falls only when phi does not decrease) and item 2 (else f rises by Ts alpha_AR max(f, Ts alpha_AR) (1 - f)),
    and item 3, ||u_SM|| = AMPLITUDE_MARGIN u^phi within [u_plus, AMPLITUDE_MARGIN u_plus]."""
    k = 60
    cmds = [np.zeros(2)] * k + [np.array([3.6, 0.0])] * 40  # 3.6 1/s: the 6R's sigma7 at full rate
    sigmas = list(0.2 + 1e-3 * np.arange(k)) + list(0.25 + 0.02 * np.sin(np.arange(40)))
    rows = variant_run(cmds, sigmas)
    engaged = rises = falls = 0
    for j, (f0, f1, phi, info) in enumerate(rows):
        assert info.active[0]
        drive = float(GRAD[0] @ cmds[j])
        assert info.engaged == (drive * (1.0 - f0) > LIMIT)
        repeated = j > 0
        if not info.engaged:
            want = f0 + G * ((0.0 if repeated else 1.0) - f0)
        elif phi >= rows[j - 1][2]:  # item 1: unfulfilled twice and not decreasing
            want, falls = f0 * (1.0 - G), falls + 1
        else:  # item 2
            want, rises = f0 + G * max(f0, G) * (1.0 - f0), rises + 1
        assert f1 == pytest.approx(want, rel=1e-12), j
        amp = min(AMPLITUDE_MARGIN, max(1.0, AMPLITUDE_MARGIN * info.u_lower)) if info.engaged else 1.0
        assert np.linalg.norm(info.u) == pytest.approx(amp, rel=1e-12), j
        engaged += info.engaged
    assert rows[k - 1][0] == pytest.approx((1 - G) ** (k - 2))  # the paper's fall: repeated from the second sample on
    assert engaged == 40 and rises >= 10 and falls >= 10, (engaged, rises, falls)


def test_the_supervisor_builds_the_variant_and_estimates_the_bound_it_needs():
    p = SupervisorParams(Ts=5e-4, alpha=100.0, u_plus=1.0, alpha_ar=100.0, report_bound=False, variant=VARIANT)
    args = (np.array([-1e-3]), GRAD, np.zeros(1), None, np.array([1.0, 0.0]))  # phi = 0.099 > 0: active
    sup = SlidingModeSupervisor([0.1], 2, p)
    sup.step(*args)
    assert sup.info.active[0] and np.isfinite(sup.info.u_lower)
    plain = SlidingModeSupervisor([0.1], 2, dataclasses.replace(p, variant=None))
    plain.step(*args)
    assert plain.info.active[0] and np.isnan(plain.info.u_lower)
