"""The filter slot: what a filter receives, and how its time-scale and velocity reach the arm."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import smgym  # noqa: F401
from smgym.filters import ArmState, Filter, SlidingModeFilter, make_filter
from smgym.scenario import load


class Recorder(Filter):
    """Passes the command through scaled by ``scale``, with a time-scale ``time_scale``; keeps what it saw."""

    name = "recorder"

    def __init__(self, n, N, scale=1.0, time_scale=1.0):
        super().__init__(n, N)
        self.scale, self.time_scale, self.seen = scale, time_scale, []

    def __call__(self, state: ArmState, qdot_cmd):
        self.seen.append((state.q.copy(), state.qdot.copy(), state.t, state.J.copy(), state.sigma.copy(),
                          state.grad.copy(), qdot_cmd.copy()))
        return self.scale * qdot_cmd, self.time_scale


def make(scale=1.0, time_scale=1.0, env_id="smgym/Iiwa-Track-v0"):
    env = gym.make(env_id, backend="kinematic", frame_skip=4).unwrapped
    rec = Recorder(env.n, env.N, scale, time_scale)
    env.set_filter(rec)
    env.reset(seed=0)
    return env, rec


def test_filter_sees_the_arm_state_and_the_command():
    env, rec = make()
    a = np.linspace(-0.5, 0.5, env.n)
    env.step(a)
    assert len(rec.seen) == 4  # one call per control period
    q, qdot, t, J, sigma, grad, cmd = rec.seen[2]
    np.testing.assert_allclose(cmd, a * env.v_max)
    assert t == pytest.approx(2 * env.dt)
    kin = env.robot.forward(q)
    np.testing.assert_allclose(J, env.point.jacobian(kin))
    ev = env.constraints.evaluate(kin, t)
    np.testing.assert_allclose(sigma, ev.sigma)
    np.testing.assert_allclose(grad, ev.grad)
    np.testing.assert_allclose(qdot, a * env.v_max)  # Assumption 1: the last period applied the command
    np.testing.assert_allclose(rec.seen[3][0], q + env.dt * qdot)


def test_the_filter_velocity_is_what_moves_the_arm():
    env, _ = make(scale=0.5)
    q0 = env.joint_state()[0]
    a = np.full(env.n, 0.2)
    env.step(a)
    np.testing.assert_allclose(env.joint_state()[0], q0 + 4 * env.dt * 0.5 * a * env.v_max)


@pytest.mark.parametrize("time_scale", [1.0, 0.5, 0.0])
def test_the_time_scale_slows_the_reference(time_scale):
    env, _ = make(time_scale=time_scale)
    env.step(np.zeros(env.n))
    expected = 4 * env.dt * env.task.lambda_dot * time_scale
    assert env.task.lam == pytest.approx(expected)
    _, target_vel = env.task.target()
    _, dv = env.task.path(env.task.lam)
    np.testing.assert_allclose(target_vel, dv * env.task.lambda_dot)  # the full-rate feed-forward of eq. (53)


def test_sliding_mode_filter_keeps_the_iiwa_constraints_under_random_actions():
    """A first adversarial check (the full set is the safety-filter issue's): a new random action every 20 control
    periods for 10,000 periods, checked at every period. With the filter every supervised constraint stays within
    the chattering bound the filter states, except at periods where the filter reports blocking; without it the
    same actions violate a constraint by more than 10 bounds."""
    worst = {}
    for filt in ("none", "sliding-mode"):
        env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", filter=filt, frame_skip=1).unwrapped
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        bound = env.filter.chattering_bound if filt == "sliding-mode" else None
        top = np.full(env.N, -np.inf)
        over = np.full(env.N, -np.inf)  # sigma - bound at periods without blocking
        unsupervised = set()
        for period in range(10_000):
            if period % 20 == 0:
                action = rng.uniform(-1, 1, env.n)
            _, _, terminated, truncated, info = env.step(action)
            top = np.maximum(top, env.evaluation.sigma)
            if bound is not None:
                unsupervised.update(info["filter"]["unsupervised"])
                if info["filter"]["blocked"] is None:
                    over = np.maximum(over, env.evaluation.sigma - bound)
            if terminated or truncated:
                env.reset()
        worst[filt] = top
    # the flange rows fail transversality in task mode (the null space cannot move the task point); the filter says
    # so for the one these actions drive it into (measured: floor_flange only)
    assert unsupervised == {"floor_flange"}
    supervised = [i for i, name in enumerate(env.constraints.names) if name not in unsupervised]
    assert len(supervised) == env.N - 1 and over[supervised].max() <= 0.0, dict(zip(env.constraints.names, over))
    assert worst["none"].max() > 13 * bound.max()  # without the filter the same actions do violate: measured 38x


def test_make_filter_errors_list_the_valid_choices():
    sc = load("iiwa-track")
    with pytest.raises(ValueError, match=r"valid filters are \['cbf-qp', 'none', 'sliding-mode'\]"):
        make_filter("cbf", sc)
    with pytest.raises(ValueError, match="valid parameters are"):
        SlidingModeFilter(sc, gain=3)
    with pytest.raises(ValueError, match=r"valid modes are \['task', 'joint'\]"):
        SlidingModeFilter(sc, mode="both")
    f = SlidingModeFilter(sc, mode="joint", u_plus=2.0)
    assert f.supervisor.u_plus == 2.0 and make_filter(f, sc) is f


def test_recording_keeps_what_the_filter_saw_and_did():
    """Recording: one entry per control period; the recorded d sigma/dt matches the finite differences of the
    recorded sigmas (kinematic backend: q_k+1 = q_k + Ts q_dot_k), and the periods it marks stopped are those in
    which the arm moved by the correction alone (joint mode: |q_dot| = |b_SM| <= u_plus), not by the command."""
    from smgym.filters import Recording

    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=1).unwrapped
    inner = SlidingModeFilter(env.scenario, mode="joint")
    rec = Recording(inner, env.v_max, keep_states=True)
    env.set_filter(rec)
    env.reset(seed=0)
    push = np.ones(env.n, dtype=np.float32)  # every joint at full speed: into the floor, the wall or the disc
    for _ in range(600):
        env.step(push)
    sigma, rate = np.array(rec.sigma), np.array(rec.rate)
    assert len(rec.states) == len(rec.speed) == sigma.shape[0] == 600
    fd = np.diff(sigma, axis=0) / env.dt
    np.testing.assert_allclose(rate[:-1], fd, atol=0.05 * np.abs(fd).max())
    q = np.array([st.q for st, _ in rec.states])
    moved = np.linalg.norm(np.diff(q, axis=0), axis=1) / env.dt  # the speed that carried the arm, rad/s
    stopped = np.array(rec.stopped[:-1])
    u_plus = inner.supervisor.u_plus
    assert stopped.any() and (~stopped).any()
    assert moved[stopped].max() <= u_plus * (1 + 1e-9)  # stopped: the correction alone
    assert moved[0] == pytest.approx(np.linalg.norm(env.v_max)) and not stopped[0]  # running: the command, 7.3 rad/s
    st, cmd = rec.states[10]
    np.testing.assert_array_equal(st.sigma, sigma[10])
    np.testing.assert_allclose(cmd, push * env.v_max)
