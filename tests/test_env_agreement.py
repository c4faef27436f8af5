"""The two backends agree on the paper's case studies.

Both environments run the paper's controller (eq. 53, b_c = 0) at the control rate (frame_skip = 1) under the
sliding-mode filter without the filter's guard (``block_violation=None``), like ``smgym run``. The kinematic backend
is Assumption 1 itself, so it must reproduce the core case study to round-off. PyBullet adds dynamics: each velocity
motor reaches its command within one step only up to its force limit and the solver's tolerance, so the trajectories
drift apart a little. Tolerances, and why:
- completion time within 1 %: the reference advances at f_AR lambda_dot_max in both, and f_AR depends on the
  same constraint activity;
- max violation of each supervised constraint: the same order of magnitude (a factor of 3 either way when it
  exceeds 1e-4), since it is set by the chattering band (51) and the auto-regulation band, not by the
  trajectory's details;
- tracking error after 0.5 s: rms within a factor of 2 and max within a factor of 2, plus 0.5 mm for the
  PUMA's 0.03 mm rms, where motor tracking error dominates.
"""

from __future__ import annotations

import gymnasium as gym
import pytest

import smgym  # noqa: F401  (registers the ids)
from smgym import casestudy, metrics, scenario
from smgym.envs.rollout import track


def run_env(env_id: str, backend: str) -> dict:
    env = gym.make(env_id, backend=backend, frame_skip=1).unwrapped
    env.set_filter("sliding-mode", block_violation=None)  # the paper's supervisor, as smgym run (no guard)
    r = track(env)
    assert r.action_clipped == 0
    return {"completed": r.completed, "t": r.t, "rms": r.rms, "max": r.max, "max_sigma": r.max_sigma}


@pytest.fixture(scope="module", params=[("smgym/Planar6R-Track-v0", "paper-6r"),
                                        ("smgym/Puma560-Track-v0", "paper-puma560")], ids=["6r", "puma560"])
def runs(request):
    env_id, name = request.param
    core = metrics.summary(casestudy.run(scenario.load(name)))
    return core, run_env(env_id, "kinematic"), run_env(env_id, "pybullet")


def test_kinematic_backend_reproduces_the_case_study(runs):
    core, kin, _ = runs
    assert kin["completed"] and core["completed"]
    # the env's clock stops after the step that reaches lambda_end; the case study at the sample that sees it
    assert kin["t"] == pytest.approx(core["duration_s"], abs=1e-3)
    for name, value in core["max_sigma"].items():
        assert kin["max_sigma"][name] == pytest.approx(value, abs=1e-6), name


def test_pybullet_and_kinematic_backends_agree(runs):
    _, kin, bul = runs
    assert bul["completed"]
    assert bul["t"] == pytest.approx(kin["t"], rel=0.01)
    for name, a in kin["max_sigma"].items():
        b = bul["max_sigma"][name]
        if max(a, b) > 1e-4:
            assert 1 / 3 <= max(b, 1e-4) / max(a, 1e-4) <= 3, (name, a, b)
        else:
            assert max(a, b) <= 1e-4, (name, a, b)
    assert bul["rms"] <= 2 * kin["rms"] + 5e-4 and kin["rms"] <= 2 * bul["rms"] + 5e-4
    assert bul["max"] <= 2 * kin["max"] + 5e-4 and kin["max"] <= 2 * bul["max"] + 5e-4
