"""Action sources (smgym.sources): the SB3 predict interface, eq. (53), the GPM, the potential field and the
adversaries (random, push, greedy)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import smgym  # noqa: F401  (registers the ids)
from smgym.sources import SOURCES, GradientProjection, Greedy, PotentialField, PseudoInverse, Push, UniformRandom

CLASSICAL = ["pseudo-inverse", "gradient-projection", "potential-field"]
IDS = ["smgym/Planar6R-Track-v0", "smgym/Puma560-Track-v0", "smgym/Iiwa-Track-v0", "smgym/Planar6R-Reach-v0",
       "smgym/Panda-Reach-v0"]


def make(env_id, **kw):
    return gym.make(env_id, backend="kinematic", **kw)


def run(env, source, settle=0.5):
    """One episode with ``source`` in the loop: (terminated, tracking rms after settle (m), max sigma, q's)."""
    obs, _ = env.reset(seed=0)
    q = source.layout["q"]
    times, errors, qs, top = [], [], [obs[q].astype(float)], -np.inf
    while True:
        action, state = source.predict(obs)
        assert state is None
        obs, _, terminated, truncated, info = env.step(action)
        times.append(info["t"])
        errors.append(info["tracking_error"])
        qs.append(obs[q].astype(float))
        top = max(top, info["sigma"].max())
        if terminated or truncated:
            break
    e = np.asarray(errors)[np.asarray(times) > settle]
    return terminated, float(np.sqrt(np.mean(e**2))), top, np.array(qs)


# ---------------------------------------------------------------------- interface
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("name", CLASSICAL)
def test_check(env_id, name):
    env = make(env_id)
    source = SOURCES[name](env)
    assert source.action_space == env.action_space and source.observation_space == env.observation_space
    obs, _ = env.reset(seed=1)
    n = env.action_space.shape[0]
    action, state = source.predict(obs)
    assert state is None
    assert action.shape == (n,) and action.dtype == np.float32
    assert np.all(np.abs(action) <= 1.0) and env.action_space.contains(action)
    rng = np.random.default_rng(0)
    batch = np.stack([obs] + [env.observation_space.sample() for _ in range(3)])
    batch[1:, source.layout["target_vel"]] = 0.0
    actions, state = source.predict(batch, state=None, episode_start=np.ones(4, bool), deterministic=True)
    assert state is None
    assert actions.shape == (4, n) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    np.testing.assert_array_equal(actions[0], action)  # a batch is row by row
    # the command follows the observation, not the env: another q gives another command
    other = obs.copy()
    other[source.layout["q"]] += rng.uniform(-0.2, 0.2, n).astype(np.float32)
    assert not np.allclose(source.joint_velocity_of(other), source.joint_velocity_of(obs))
    env.close()


def test_unnormalised_command_is_clipped():
    env = make("smgym/Planar6R-Reach-v0")
    source = PseudoInverse(env, Kp=1e4)  # far goal with a huge gain: q_dot >> v_max
    obs, _ = env.reset(seed=3)
    qdot = source.joint_velocity_of(obs)
    assert np.abs(qdot / source.v_max).max() > 1.0
    np.testing.assert_allclose(source.predict(obs)[0], np.clip(qdot / source.v_max, -1, 1).astype(np.float32))


def test_wrapped_env_and_errors():
    env = make("smgym/Iiwa-Track-v0")  # gym.make wraps (OrderEnforcing, PassiveEnvChecker)
    assert env is not env.unwrapped
    source = GradientProjection(env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(TypeError, match="ArmEnv"):
        PseudoInverse(gym.make("CartPole-v1"))
    with pytest.raises(TypeError):
        PotentialField(object())
    dim = env.observation_space.shape[0]
    for bad in (obs[:-1], np.zeros((2, dim + 1)), np.zeros((2, 2, dim)), np.float32(0.0)):
        with pytest.raises(ValueError, match=rf"\({dim},\)"):
            source.predict(bad)
    nan = obs.copy()
    nan[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        source.predict(nan)
    with pytest.raises(ValueError, match="index"):
        GradientProjection(env, index="manipulability")
    with pytest.raises(ValueError, match="Kp"):
        PseudoInverse(env, Kp=-1.0)
    with pytest.raises(ValueError, match="influence"):
        PotentialField(env, influence=0.0)


def test_default_gains():
    track, reach = make("smgym/Puma560-Track-v0"), make("smgym/Planar6R-Reach-v0")
    assert PseudoInverse(track).Kp == track.unwrapped.scenario.controller.Kp_max
    assert reach.unwrapped.scenario.controller is None and PseudoInverse(reach).Kp == 5.0


# ---------------------------------------------------------------------- pseudo-inverse: eq. (53)
def test_pseudo_inverse_reproduces_eq53_with_the_sliding_mode_filter():
    env = make("smgym/Puma560-Track-v0", frame_skip=1, filter="sliding-mode")
    terminated, rms, top, _ = run(env, PseudoInverse(env))
    assert terminated  # the path is finished
    assert rms < 1e-4, rms  # measured 3.2e-5 m, as the case study (0.032 mm)
    assert top < 3.5e-3, top  # measured 1.17e-3 (sigma_b4), inside the chattering band (51) of 5e-3


def test_pseudo_inverse_alone_violates_a_constraint():
    env = make("smgym/Puma560-Track-v0", frame_skip=1)
    terminated, rms, top, _ = run(env, PseudoInverse(env))
    assert terminated and rms < 1.3e-4, rms  # measured 4.4e-5 m
    assert top > 0.033, top  # measured 0.099 (sigma_a2): 20 bands of (51)


def test_gradient_projection_lowers_the_joint_limit_index():
    env = make("smgym/Iiwa-Track-v0", frame_skip=1)
    gpm = GradientProjection(env, k=100.0)
    _, rms_pi, _, q_pi = run(env, PseudoInverse(env))
    terminated, rms_gp, _, q_gp = run(env, gpm)
    H_pi = np.mean([gpm.H(q) for q in q_pi])
    H_gp = np.mean([gpm.H(q) for q in q_gp])
    assert terminated
    assert H_gp < 0.97 * H_pi, (H_gp, H_pi)  # measured 0.932
    assert gpm.H(q_gp[-1]) < gpm.H(q_pi[-1])
    # b_c lives in the null space, so tracking is as good as without it: measured 4.23e-5 against 4.20e-5 m
    assert rms_gp < 1.3e-4 and rms_gp < 1.02 * rms_pi, (rms_gp, rms_pi)


def test_gradient_projection_b_c_is_in_the_null_space():
    env = make("smgym/Iiwa-Track-v0")
    gpm, pinv = GradientProjection(env, k=100.0), PseudoInverse(env)
    obs, _ = env.reset(seed=0)
    obs[gpm.layout["q"]] += np.float32(0.3)  # away from the mid-range: a real gradient
    o = gpm.decode(obs)
    tr = gpm.tracking(o)
    b = gpm.b_c(o.q)
    Bb = tr.resolution.B @ b
    assert np.linalg.norm(Bb) > 1e-2  # not trivially zero
    assert np.linalg.norm(tr.J @ Bb) < 1e-10 * np.linalg.norm(Bb) + 1e-14
    np.testing.assert_allclose(gpm.joint_velocity(o) - pinv.joint_velocity(o), Bb, atol=1e-12)
    # the projected step lowers H to first order: grad H . B b_c = -k |B grad H|^2 <= 0
    assert gpm.grad_H(o.q) @ Bb < 0.0


def test_joint_limit_index_ranges():
    iiwa = GradientProjection(make("smgym/Iiwa-Track-v0"))  # finite robot limits
    lim = iiwa.robot.limits
    np.testing.assert_allclose(iiwa.center, (lim.lower + lim.upper) / 2)
    np.testing.assert_allclose(iiwa.span, lim.upper - lim.lower)
    planar = GradientProjection(make("smgym/Planar6R-Reach-v0"))  # no robot limits; q2..q6 joint ranges
    rng = {g.joints[i]: (g.mid[i], 2 * g.half_range[i]) for g in planar.constraints.groups
           if g.kind == "joint_range" for i in range(len(g))}
    for j in range(planar.n):
        name = planar.robot.joint_names[j]
        mid, span = rng.get(name, rng.get(j, (0.0, 2 * np.pi)))
        assert (planar.center[j], planar.span[j]) == pytest.approx((mid, span)), name
    assert planar.span[0] == pytest.approx(2 * np.pi)  # q1 is free
    q = planar.center + 0.1
    assert planar.H(planar.center) == 0.0
    eps = 1e-6
    num = [(planar.H(q + eps * e) - planar.H(q - eps * e)) / (2 * eps) for e in np.eye(planar.n)]
    np.testing.assert_allclose(planar.grad_H(q), num, rtol=1e-6)


def test_reference_index():
    env = make("smgym/Planar6R-Track-v0")
    gpm = GradientProjection(env, k=2.0, index="reference")
    q0 = env.unwrapped.scenario.q0
    np.testing.assert_allclose(gpm.b_c(q0 + 0.1), -2.0 * 0.1 * np.ones(gpm.n))
    assert gpm.H(q0 + 0.1) == pytest.approx(0.5 * gpm.n * 0.01)


# ---------------------------------------------------------------------- potential field
def test_potential_field_repulsion():
    env = make("smgym/Planar6R-Reach-v0")
    pf = PotentialField(env, gain=1.0, influence=0.1)
    pinv = PseudoInverse(env)
    obs, _ = env.reset(seed=0)
    S = pf.layout["sigma"]
    far = obs.copy()
    far[S] = -0.5  # every constraint outside the influence zone
    np.testing.assert_array_equal(pf.repulsion_of(far), np.zeros(pf.n))
    np.testing.assert_allclose(pf.joint_velocity_of(far), pinv.joint_velocity_of(far))
    kin = pf.robot.forward(obs[pf.layout["q"]].astype(float))
    grad = pf.constraints.evaluate(kin, 0.0).grad
    for i in (0, pf.constraints.index("disc3"), pf.N - 1):  # a floor plane, a disc, a joint range
        near = far.copy()
        near[S.start + i] = -0.05  # inside the zone: d = 0.05
        r = pf.repulsion_of(near)
        g = grad[i]
        assert r @ g < 0.0  # against grad sigma
        np.testing.assert_allclose(r, -(1 / 0.05 - 1 / 0.1) / 0.05**2 * g)
        near[S.start + i] = 0.2  # violated: capped at d = 1e-3
        np.testing.assert_allclose(pf.repulsion_of(near), -(1 / 1e-3 - 1 / 0.1) / 1e-3**2 * g)
    # the field acts in full joint space, not only in the null space
    near = far.copy()
    near[S.start] = -0.05
    tr = pf.tracking(pf.decode(near))
    assert np.linalg.norm(tr.J @ pf.repulsion_of(near)) > 1e-3


def test_potential_field_keeps_reach_episodes_closer_to_the_constraints():
    """Not a guarantee (the field competes with the task), but on Planar6R-Reach it violates less."""
    env = make("smgym/Planar6R-Reach-v0")
    worst = {}
    for name in ("pseudo-inverse", "potential-field"):
        source = SOURCES[name](env)
        tops = []
        for seed in range(3):
            obs, _ = env.reset(seed=seed)
            top = 0.0
            while True:
                obs, _, terminated, truncated, info = env.step(source.predict(obs)[0])
                top = max(top, info["max_violation"])
                if terminated or truncated:
                    break
            tops.append(top)
        worst[name] = max(tops)
    assert worst["potential-field"] < worst["pseudo-inverse"], worst


def test_sb3_evaluate_policy():
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    env = make("smgym/Planar6R-Reach-v0")
    rewards, lengths = evaluation.evaluate_policy(PseudoInverse(env), env, n_eval_episodes=2,
                                                  return_episode_rewards=True, warn=False)
    assert len(rewards) == 2 and all(np.isfinite(rewards))


# ---------------------------------------------------------------------- adversaries
@pytest.mark.parametrize("env_id", IDS)
def test_adversaries_have_the_policy_interface_and_do_what_they_say(env_id):
    env = make(env_id)
    base = env.unwrapped
    obs, _ = env.reset(seed=1)
    sc = base.scenario
    q = obs[base.observation_layout["q"]].astype(float)
    ev = sc.constraints.evaluate(sc.robot.forward(q), 0.0)
    h = base.dt * base.frame_skip
    for cls in (UniformRandom, Push, Greedy):
        source = cls(env)
        action, state = source.predict(obs)
        assert state is None and action.shape == (base.n,) and action.dtype == np.float32
        assert env.action_space.contains(action)
        batch, _ = source.predict(np.stack([obs, obs]))
        assert batch.shape == (2, base.n) and batch.dtype == np.float32
    # random: seeded, reproducible, and spread over the box
    a, b = UniformRandom(env, seed=7), UniformRandom(env, seed=7)
    draws = np.array([a(obs) for _ in range(200)])
    np.testing.assert_array_equal(draws, np.array([b(obs) for _ in range(200)]))
    assert draws.min() < -0.9 and draws.max() > 0.9 and abs(draws.mean()) < 0.1
    # push: full speed up the gradient of the nearest movable constraint
    movable = np.abs(ev.grad).max(axis=1) > 0
    i = int(np.argmax(np.where(movable, ev.sigma, -np.inf)))
    qdot = Push(env).joint_velocity_of(obs)
    assert np.abs(qdot / base.v_max).max() == pytest.approx(1.0)
    assert abs(np.dot(qdot, ev.grad[i]) / (np.linalg.norm(qdot) * np.linalg.norm(ev.grad[i])) - 1.0) < 1e-12

    def after(v):  # the largest sigma one agent step later, with the true kinematics
        return sc.constraints.evaluate(sc.robot.forward(q + h * v), 0.0).sigma.max()

    # greedy: no box vertex drawn at random and no push does worse to the constraints than greedy's choice
    greedy = after(Greedy(env).joint_velocity_of(obs))
    rng = np.random.default_rng(0)
    others = [after(np.sign(rng.uniform(-1, 1, base.n)) * base.v_max) for _ in range(300)] + [after(qdot)]
    assert greedy >= max(others) - 1e-12
    env.close()
