"""The SafetyFilter wrapper: it installs a filter in the control loop and reports what the filter did."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import smgym  # noqa: F401
from smgym.filters import ArmState, Filter
from smgym.wrappers import SafetyFilter


class Counting(Filter):
    name = "counting"

    def __init__(self, n, N):
        super().__init__(n, N)
        self.calls = 0

    def __call__(self, state: ArmState, qdot_cmd):
        self.calls += 1
        return 0.5 * qdot_cmd, 1.0


def test_the_filter_runs_at_the_control_rate_and_reports_what_it_did():
    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", frame_skip=20)
    f = Counting(7, env.unwrapped.N)
    env = SafetyFilter(env, filter=f)
    env.reset(seed=0)
    a = np.full(7, 0.4)
    _, _, _, _, info = env.step(a)
    assert f.calls == 20
    np.testing.assert_allclose(info["filter"]["nominal"], a * env.unwrapped.v_max)
    np.testing.assert_allclose(info["filter"]["applied"], 0.5 * a * env.unwrapped.v_max)
    assert info["filter"]["us_per_step"] > 0


def test_sliding_mode_reports_interventions_only_when_it_changes_the_command():
    env = SafetyFilter(gym.make("smgym/Iiwa-Track-v0", backend="kinematic"))
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(7))  # at rest inside every constraint: nothing to do
    assert info["filter"]["intervened"] == 0
    np.testing.assert_array_equal(info["filter"]["applied"], info["filter"]["nominal"])
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 7))
        if info["filter"]["intervened"]:
            seen += 1
            assert not np.array_equal(info["filter"]["applied"], info["filter"]["nominal"]) or info["f_ar"] < 1
        if terminated or truncated:
            env.reset()
    assert seen > 0


@pytest.mark.parametrize("name", ["sliding-mode", "cbf-qp"])
def test_joint_mode_keeps_a_reach_arm_inside_under_random_actions(name):
    env = SafetyFilter(gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=1), name, mode="joint")
    raw = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=1).unwrapped
    bound = env.filter.chattering_bound
    worst = {"filtered": -np.inf, "raw": -np.inf}
    for which, e in (("filtered", env), ("raw", raw)):
        e.reset(seed=0)
        rng = np.random.default_rng(0)
        for period in range(5_000):
            if period % 20 == 0:
                action = rng.uniform(-1, 1, 6)
            _, _, terminated, truncated, info = e.step(action)
            sigma = info["sigma"]
            if which == "filtered" and info["filter"].get("blocked") is None:
                worst[which] = max(worst[which], float((sigma - bound).max()))
            elif which == "raw":
                worst[which] = max(worst[which], float(sigma.max()))
            if terminated or truncated:
                e.reset()
    assert worst["filtered"] <= 0.0
    assert worst["raw"] > 10 * bound.max()


def test_composes_with_gymnasium_wrappers_and_vector_envs():
    env = gym.wrappers.RecordEpisodeStatistics(gym.wrappers.TimeLimit(
        SafetyFilter(gym.make("smgym/Planar6R-Reach-v0", backend="kinematic")), max_episode_steps=5))
    env.reset(seed=0)
    for _ in range(5):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
    assert truncated and "episode" in info and "filter" in info
    envs = gym.make_vec("smgym/Planar6R-Reach-v0", num_envs=2, vectorization_mode="sync", backend="kinematic",
                        wrappers=[SafetyFilter])
    envs.reset(seed=0)
    _, _, _, _, info = envs.step(envs.action_space.sample())
    assert info["cost"].shape == (2,) and info["filter"]["intervened"].shape == (2,)
    envs.close()


class Spy(Filter):
    """Runs ``inner`` and keeps, per call, whether the output differed from the command: applied velocity or time
    scale (computed here from the outputs, not from the filter's counters)."""

    def __init__(self, inner: Filter):
        super().__init__(inner.n, inner.N)
        self.inner, self.name, self.changed = inner, inner.name, []

    def reset(self):
        self.inner.reset()
        self.interventions = self.inner.interventions

    def __call__(self, state: ArmState, qdot_cmd):
        qdot, scale = self.inner(state, qdot_cmd)
        self.changed.append(scale != 1.0 or not np.array_equal(qdot, qdot_cmd))
        self.interventions = self.inner.interventions
        return qdot, scale

    def diagnostics(self):
        return self.inner.diagnostics()


@pytest.mark.parametrize("name", ["sliding-mode", "cbf-qp"])
@pytest.mark.parametrize("frame_skip", [1, 20])
def test_intervened_counts_the_periods_that_changed_the_command(name, frame_skip):
    """Every step of three episodes: intervened is the number of this step's periods whose applied velocity or
    time scale differed from the command (issue 9.6: the first activation, where b_SM was still 0, does not count),
    and counts start again at each episode."""
    from smgym.wrappers.safety_filter import filter_for

    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=frame_skip)
    spy = Spy(filter_for(env.unwrapped.scenario, name, "joint"))
    env = SafetyFilter(env, spy)
    rng = np.random.default_rng(0)
    counts = []
    for episode in range(3):
        env.reset(seed=episode)
        for _ in range(300 // frame_skip):
            start = len(spy.changed)
            _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6))
            counts.append(info["filter"]["intervened"])
            assert counts[-1] == sum(spy.changed[start:]), (episode, len(counts))
            if terminated or truncated:
                break
    assert 0 < sum(counts) < len(spy.changed)  # it did intervene, and not everywhere


def test_first_activation_is_not_an_intervention():
    """The first period with an active constraint: b_SM was 0 and f_AR = 1, so the arm got the command as it was."""
    env = SafetyFilter(gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=1), mode="joint")
    env.reset(seed=0)
    sup = env.filter.supervisor
    push = np.ones(6, dtype=np.float32)
    while True:
        _, _, _, _, info = env.step(push)
        if sup.info.active.any():
            break
    np.testing.assert_array_equal(info["filter"]["applied"], info["filter"]["nominal"])
    assert info["filter"]["intervened"] == 0 and not sup.idle  # b_SM starts now; it acts from the next period
    _, _, _, _, info = env.step(push)
    assert info["filter"]["intervened"] == 1


def test_one_wrapper_per_control_loop():
    """The wrapper installs its filter into the env's loop. A second wrapper over the same loop is an error unless it
    replaces the first, which then knows it is out of the loop and reports nothing; uninstall puts back what was
    there (issue 9.4)."""
    base = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=1)
    inner = SafetyFilter(base, "sliding-mode", mode="joint")
    assert inner.active and base.unwrapped.filter is inner.filter
    with pytest.raises(ValueError, match="already holds the 'sliding-mode' filter of <SafetyFilter"):
        SafetyFilter(inner, "cbf-qp")
    with pytest.raises(ValueError, match="already holds"):
        SafetyFilter(base, "cbf-qp")  # a sibling on the same env, not in the chain
    with pytest.raises(ValueError, match="replace=True"):
        base.unwrapped.set_filter("none")
    assert inner.active  # the refusals changed nothing
    outer = SafetyFilter(inner, "cbf-qp", mode="joint", replace=True)
    assert outer.active and not inner.active and base.unwrapped.filter is outer.filter
    outer.reset(seed=0)
    _, _, _, _, info = outer.step(np.ones(6, dtype=np.float32))
    assert info["filter"]["name"] == "cbf-qp" and "intervened" in info["filter"]
    _, _, _, _, info = inner.step(np.ones(6, dtype=np.float32))  # stepped directly: the env's own report only
    assert info["filter"]["name"] == "cbf-qp" and "intervened" not in info["filter"]
    assert outer.uninstall() is inner.filter
    assert inner.active and not outer.active and base.unwrapped.filter_owner is inner
    with pytest.raises(ValueError, match="no longer in the control loop"):
        outer.uninstall()


def test_bad_input():
    with pytest.raises(TypeError, match="needs an smgym environment"):
        SafetyFilter(gym.make("CartPole-v1"))
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic")
    with pytest.raises(ValueError, match=r"valid filters are"):
        SafetyFilter(env, filter="magic")
    with pytest.raises(ValueError, match="valid parameters are"):
        SafetyFilter(env, gain=2.0)
    with pytest.raises(ValueError, match=r"valid modes are \['task', 'joint'\]"):
        SafetyFilter(env, mode="both")
