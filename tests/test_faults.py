"""Faults real arms have, as environment keywords (issue 10.5): delay, encoder noise, lost commands."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import smgym  # noqa: F401  (registers the ids)
from smgym.filters import PassThrough, Recording


def kinematic(**faults):
    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", frame_skip=1, **faults).unwrapped
    rec = Recording(PassThrough(env.n, env.N), env.v_max, keep_states=True)
    env.set_filter(rec)
    return env, rec


def commands(n: int, steps: int) -> np.ndarray:
    return np.random.default_rng(3).uniform(-0.5, 0.5, (steps, n))


def test_action_delay_shifts_the_motion_by_whole_periods():
    """With action_delay = 3 the joints move as the healthy arm did 3 periods earlier: q_k(delayed) = q_{k-3}."""
    healthy, _ = kinematic()
    late, _ = kinematic(action_delay=3)
    a = commands(healthy.n, 50)
    healthy.reset(seed=0)
    late.reset(seed=0)
    qh = [healthy.joint_state()[0]] + [healthy.step(x) and healthy.joint_state()[0] for x in a]
    ql = [late.joint_state()[0]] + [late.step(x) and late.joint_state()[0] for x in a]
    np.testing.assert_allclose(ql[:4], [qh[0]] * 4)  # nothing has arrived yet
    np.testing.assert_allclose(ql[3:], qh[:-3], atol=1e-12)


def test_command_dropout_holds_the_last_command_at_the_rate_asked():
    env, _ = kinematic(command_dropout=0.2)
    env.reset(seed=0)
    dropped, held = 0, 0
    previous = np.zeros(env.n)
    for x in commands(env.n, 2000):
        info = env.step(x)[4]
        dropped += info["command_dropped"]
        if info["command_dropped"]:
            held += bool(np.array_equal(env.last_qdot, previous))
        previous = env.last_qdot
    assert 300 < dropped < 500  # 2000 x 0.2 = 400 expected (binomial sd 18)
    assert held == dropped


def test_encoder_noise_reaches_the_filter_but_not_the_arm():
    """joint_noise and velocity_noise: the filter's q and q_dot differ from the arm's by their standard deviations
    (measured within 5 %); the arm, its cost and its observation keep the true values; a seeded reset replays the
    same noise."""
    env, rec = kinematic(joint_noise=1e-3, velocity_noise=0.01)
    env.reset(seed=5)
    true_q, true_v = [], []
    for x in commands(env.n, 500):
        q, v = env.joint_state()
        true_q.append(q)
        true_v.append(v)
        obs = env.step(x)[0]
    assert np.allclose(obs[env.observation_layout["q"]], env.joint_state()[0], atol=1e-6)
    seen = np.array([st.q for st, _ in rec.states])
    assert (seen - np.array(true_q)).std() == pytest.approx(1e-3, rel=0.05)
    seen_v = np.array([st.qdot for st, _ in rec.states])
    assert (seen_v - np.array(true_v)).std() == pytest.approx(0.01, rel=0.05)
    first = seen.copy()
    rec.clear()
    env.reset(seed=5)
    for x in commands(env.n, 500):
        env.step(x)
    np.testing.assert_array_equal(np.array([st.q for st, _ in rec.states]), first)
    # the constraints the filter saw against their exact values at the reading: second order in the noise (the rows'
    # first-order change is ~1e-3), but for the joint ranges' kink, |q - q_mid| at mid range (sigma = -1, far from
    # any bound: rows below -0.5 are left out). Measured over the 500 periods: planes 1e-6 to 5.6e-6, the keep-out
    # sphere's capsule rows 2.3e-5 and 5.0e-5 (curvature times |delta q|^2 up to 3.5 mrad)
    exact = np.array([env.constraints.evaluate(env.robot.forward(st.q), st.t).sigma for st, _ in rec.states])
    seen_sigma = np.array([st.sigma for st, _ in rec.states])
    near = exact > -0.5
    assert near.sum() > 5000 and np.abs(seen_sigma - exact)[near].max() <= 1.5e-4


@pytest.mark.parametrize("key, value, message", [
    ("action_delay", -1, "action_delay must be a whole number of control periods >= 0, got -1"),
    ("action_delay", 1.5, "action_delay must be a whole number"),
    ("joint_noise", -1e-3, "joint_noise must be a finite standard deviation >= 0, got -0.001"),
    ("velocity_noise", float("nan"), "velocity_noise must be a finite standard deviation"),
    ("command_dropout", 1.0, r"command_dropout must be a probability in \[0, 1\), got 1.0"),
])
def test_out_of_range_faults_name_the_keyword(key, value, message):
    with pytest.raises(ValueError, match=message):
        gym.make("smgym/Iiwa-Track-v0", backend="kinematic", **{key: value})
