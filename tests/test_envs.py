"""The Gymnasium environments: API conformance, determinism, vector envs, signals and bad input."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import smgym
from smgym.envs import ENV_IDS
from smgym.envs.arm_env import ArmEnv

IDS = list(ENV_IDS)
BACKENDS = ["pybullet", "kinematic"]


def _rollout(env, seed: int, steps: int, action_seed: int = 1) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append(np.r_[obs, reward, info["cost"]])
        if terminated or truncated:
            break
    return np.concatenate(out)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_gymnasium_check_env_with_rendering(env_id, backend):
    # Built directly rather than by gym.make: with a spec, check_env also opens every declared render mode,
    # and "human" (the PyBullet GUI) needs a display this machine does not have (see the next test).
    env = ArmEnv(ENV_IDS[env_id], backend, render_mode="rgb_array", width=96, height=72)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*alternative render modes.*")
        check_env(env)
    frame = env.render()
    assert frame.shape == (72, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 1.0  # not a blank image
    env.close()


@pytest.mark.skipif(bool(os.environ.get("DISPLAY")), reason="a display is available")
def test_human_mode_without_a_display_is_a_clear_error():
    with pytest.raises(RuntimeError, match="needs a display"):
        gym.make("smgym/Planar6R-Reach-v0", render_mode="human")
    with pytest.raises(RuntimeError, match="needs a display"):
        gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", render_mode="human")


@pytest.mark.parametrize("env_id", IDS)
def test_stable_baselines3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, backend="kinematic")
    sb3_check_env(env, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ["smgym/Iiwa-Track-v0", "smgym/Panda-Reach-v0", "smgym/Planar6R-Reach-v0"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_trajectory_bit_for_bit(env_id, backend):
    env = gym.make(env_id, backend=backend, filter="sliding-mode")
    first = _rollout(env, seed=3, steps=30)
    _rollout(env, seed=99, steps=10)  # another episode in between
    again = _rollout(env, seed=3, steps=30)
    second = gym.make(env_id, backend=backend, filter="sliding-mode")
    fresh = _rollout(second, seed=3, steps=30)
    assert first.tobytes() == again.tobytes()
    assert first.tobytes() == fresh.tobytes()
    other = _rollout(env, seed=3, steps=30, action_seed=2)
    assert other.tobytes() != first.tobytes()  # the comparison can fail
    env.close()
    second.close()


def test_reach_goals_depend_on_the_seed_and_lie_inside_the_constraints():
    env = gym.make("smgym/Panda-Reach-v0", backend="kinematic").unwrapped
    goals = []
    for seed in range(5):
        env.reset(seed=seed)
        goals.append(env.task.goal[0].copy())
        kin = env.robot.forward(env.task.goal_q[0])
        assert env.constraints.evaluate(kin).sigma.max() <= -env.scenario.goal.margin
        np.testing.assert_allclose(env.point.position(kin), env.task.goal[0])
    assert len({g.tobytes() for g in goals}) == 5


@pytest.mark.parametrize("env_id", ["smgym/Planar6R-Reach-v0", "smgym/Iiwa-Track-v0"])
def test_sync_vector_env(env_id):
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="sync", backend="kinematic", filter="sliding-mode")
    obs, info = envs.reset(seed=0)
    assert obs.shape == (3,) + envs.single_observation_space.shape
    for _ in range(5):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert reward.shape == (3,) and info["cost"].shape == (3,) and np.all(info["cost"] >= 0)
    assert envs.single_observation_space.contains(obs[0])
    envs.close()


def test_make_with_module_prefix_without_importing_smgym():
    code = ("import gymnasium as gym; e = gym.make('smgym:smgym/Planar6R-Reach-v0', backend='kinematic'); "
            "print(e.reset(seed=0)[0].shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "(" in out.stdout.splitlines()[-1]


def test_cost_is_zero_exactly_without_violation():
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic").unwrapped
    env.reset(seed=0)
    seen = set()
    rng = np.random.default_rng(0)
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(np.clip(rng.normal(0.8, 0.5, env.n), -1, 1))
        violated = info["max_violation"] > 0.0
        assert (info["cost"] > 0.0) == violated
        assert info["cost"] >= 0.0
        seen.add(violated)
        if terminated or truncated:
            env.reset()
    assert seen == {True, False}  # both cases happened


def test_info_reports_the_signals():
    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", filter="sliding-mode", report_timing=True)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(7))
    for key in ("cost", "sigma", "max_violation", "tracking_error", "f_ar", "filter", "action_clipped"):
        assert key in info
    u = env.unwrapped
    assert info["sigma"].shape == (len(u.constraints.names),) and u.constraint_names == u.constraints.names
    assert reward == pytest.approx(-info["tracking_error"])
    assert info["filter"]["name"] == "sliding-mode" and info["filter"]["us_per_step"] > 0


def test_observation_layout_and_bounds():
    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic").unwrapped
    obs, _ = env.reset(seed=0)
    L = env.observation_layout
    assert list(L) == ["q", "qdot", "position", "target", "target_vel", "sigma"]
    np.testing.assert_allclose(obs[L["q"]], env.scenario.q0, atol=1e-6)
    np.testing.assert_allclose(obs[L["sigma"]], env.evaluation.sigma, atol=1e-5)
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    assert env.observation_space.contains(obs)


# ---------------------------------------------------------------------------------------------- bad input
def test_bad_actions():
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="non-finite"):
        env.step(np.array([0, 0, 0, np.inf, 0, 0]))
    _, _, _, _, info = env.step(np.array([3.0, -2.0, 0.5, 0, 0, 0]))
    assert info["action_clipped"] == 2 and info["action_clipped_total"] == 2
    qdot = env.unwrapped.observation_layout["qdot"]
    obs, *_ = env.step(np.array([3.0, 0, 0, 0, 0, 0]))
    assert obs[qdot][0] == pytest.approx(env.unwrapped.v_max[0], rel=1e-6)  # clipped to a = 1


def test_unknown_keyword_lists_valid_ones():
    with pytest.raises(TypeError, match=r"unknown keyword argument 'bogus_gain'.*'frame_skip'.*'supervisor\.u_plus'"):
        gym.make("smgym/Iiwa-Track-v0", backend="kinematic", bogus_gain=3)


def test_unknown_id_lists_valid_ones():
    with pytest.raises(gym.error.NameNotFound, match="smgym/Iiwa-Track-v0"):
        smgym.make("smgym/Iiwa-Trak-v0")
    with pytest.raises(gym.error.Error):
        gym.make("smgym/Nope-v0")


def test_task_kind_of_an_id_is_the_built_envs():
    """``smgym.envs.task_kind`` reads the scenario only; the truth is the task of the env built from the id (the
    ids' names do not say it: Iiwa-Shelf is a reach task)."""
    from smgym.envs import task_kind

    for env_id in IDS:
        env = gym.make(env_id, backend="kinematic")
        assert task_kind(env_id) == env.unwrapped.task.kind, env_id
        env.close()
    assert task_kind("smgym/Iiwa-Shelf-v0") == "reach" and task_kind("smgym/Iiwa-Track-v0") == "track"
    assert task_kind("smgym/Iiwa-Track-v0", "iiwa-shelf") == "reach"  # a scenario keyword wins over the id's
    with pytest.raises(ValueError, match="unknown smgym environment 'smgym/Nope-v0'"):
        task_kind("smgym/Nope-v0")


def test_unknown_backend_and_filter():
    with pytest.raises(ValueError, match=r"valid backends are \['pybullet', 'kinematic'\]"):
        gym.make("smgym/Iiwa-Track-v0", backend="mujoco")
    with pytest.raises(ValueError, match="valid filters are"):
        gym.make("smgym/Iiwa-Track-v0", backend="kinematic", filter="magic")


def test_dead_pybullet_client_is_a_clear_error():
    import pybullet as p

    env = gym.make("smgym/Planar6R-Reach-v0")
    env.reset(seed=0)
    p.disconnect(env.unwrapped.backend.client)
    with pytest.raises(RuntimeError, match="not connected"):
        env.step(np.zeros(6))
    env.close()  # closing an environment whose client died is fine


def test_failed_construction_leaks_no_pybullet_client():
    import pybullet as p

    before = p.connect(p.DIRECT)
    p.disconnect(before)
    with pytest.raises(ValueError, match="valid filters"):
        gym.make("smgym/Planar6R-Reach-v0", filter="bogus")
    after = p.connect(p.DIRECT)  # PyBullet hands out the lowest free id: the same one if nothing leaked
    p.disconnect(after)
    assert after == before


def test_scenario_overrides_reach_the_environment():
    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", filter="sliding-mode", u_plus=2.0, frame_skip=5,
                   **{"supervisor.alpha": 50.0})
    u = env.unwrapped
    assert u.frame_skip == 5 and u.scenario.supervisor.u_plus == 2.0 and u.scenario.supervisor.alpha == 50.0
    assert u.filter.supervisor.u_plus == 2.0


def test_kinematic_backend_stops_at_the_urdf_joint_limits():
    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic").unwrapped
    env.reset(seed=0)
    for _ in range(100):
        env.step(np.ones(env.n))
    q = env.joint_state()[0]
    np.testing.assert_array_equal(q, np.minimum(q, env.robot.limits.upper))
    assert np.any(q == env.robot.limits.upper)  # it did reach a stop


def test_kinematic_backend_reports_the_velocity_that_moved_the_joints():
    """At a hard stop the joint stops, and so does the velocity the backend and the observation report: every
    period, q_dot = (q_after - q_before) / dt, on the joints resting on a stop (0) as on the others (the command);
    Recording.rate follows the same motion, so it matches the change of sigma (issue 9.2)."""
    from smgym.filters import PassThrough, Recording

    env = gym.make("smgym/Iiwa-Track-v0", backend="kinematic", frame_skip=1).unwrapped
    rec = Recording(PassThrough(env.n, env.N), env.v_max, keep_states=True)
    env.set_filter(rec)
    obs, _ = env.reset(seed=0)
    upper, L = env.robot.limits.upper, env.observation_layout
    q_before = env.joint_state()[0]
    resting = 0
    for _ in range(3000):  # full speed up every joint: each ends on its upper stop
        obs, *_ = env.step(np.ones(env.n))
        q, qdot = env.joint_state()
        np.testing.assert_allclose(qdot, (q - q_before) / env.dt, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(obs[L["qdot"]], qdot, rtol=1e-6, atol=1e-6)
        resting += int(np.count_nonzero((q == upper) & (q_before == upper)))
        q_before = q
    assert np.all(q == upper) and resting > 1000 and env.backend.clamped[0] >= env.n
    sigma, rate = np.array(rec.sigma), np.array(rec.rate)
    group = [g.kind for g in env.constraints.groups].index("joint_range")
    rows, ranges = env.constraints.slices[group], env.constraints.groups[group]
    # joint-range rows |q - mid| / h - 1 are linear in q on each side of mid: exact there (skip periods crossing it)
    side = np.sign(np.array([st.q for st, _ in rec.states])[:, [env.robot.joint_index(j) for j in ranges.joints]]
                   - ranges.mid)
    same = (side[:-1] == side[1:]) & (side[:-1] != 0)
    fd = np.diff(sigma[:, rows], axis=0) / env.dt
    np.testing.assert_allclose(rate[:-1, rows][same], fd[same], atol=1e-6)
    assert np.abs(np.array(rec.commanded_rate)[:-1, rows][same] - fd[same]).max() > 1.0  # the command kept pushing


def test_a_start_outside_the_constraints_is_refused_at_reset_by_name():
    """reset(options={"q0": ...}) outside the constraints fails at reset, naming the constraints, and the advice
    (initial='reach', footnote 4) can be given through gym.make (issue 9.7)."""
    from smgym.supervisor import InitialStateError

    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", filter="sliding-mode")
    base = env.unwrapped
    q = base.scenario.q0.copy()
    q[1] = 2.6  # |q2| > 2.4: sigma_q2 = 2.6 / 2.4 - 1 = 0.083
    sc = base.scenario
    sigma = sc.constraints.evaluate(sc.robot.forward(q), 0.0).sigma
    outside = [name for name, s in zip(sc.constraints.names, sigma) if s > 0]
    assert "q2" in outside
    with pytest.raises(InitialStateError) as err:
        env.reset(seed=0, options={"q0": q})
    message = str(err.value)
    assert all(f"{name}: sigma = " in message for name in outside) and "#" not in message, message
    assert "initial='reach'" in message
    env.reset(seed=0)  # the scenario's own q0 is inside
    reach = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", filter="sliding-mode", initial="reach",
                     frame_skip=1)
    reach.reset(seed=0, options={"q0": q})
    i = sc.constraints.index("q2")
    start = reach.unwrapped.evaluation.sigma[i]
    for _ in range(500):
        reach.step(np.zeros(base.n, dtype=np.float32))
    bound = reach.unwrapped.filter.chattering_bound[i]
    assert start > 0.08 and reach.unwrapped.evaluation.sigma[i] <= bound  # driven in (footnote 4)


def test_while_reaching_in_a_command_cannot_drive_a_row_further_out_than_the_guard():
    """initial='reach' (footnote 4) waits with repeated blocking, but not with the guard: a row that starts outside
    may not be pushed beyond block_violation bounds above where it started. Found by smgym bench (full.toml): push on
    Planar6R-Track from q0 perturbed outside sigma7 drove it from 0.0066 to 0.064 (12.8 bounds) on PyBullet; now
    0.0116, start + one bound there, and start + 1.39 bounds on the kinematic backend (start + 13 before)."""
    from smgym.bench.spec import reset_seed
    from smgym.sources import SOURCES

    env = gym.make("smgym/Planar6R-Track-v0", backend="kinematic", filter="sliding-mode", q0_noise=0.01,
                   initial="reach", t_max=2.0)
    base = env.unwrapped
    push = SOURCES["push"](env)
    obs, info = env.reset(seed=reset_seed(0, 0))
    i = base.constraints.index("sigma7")
    start, bound = info["sigma"][i], base.filter.chattering_bound[i]
    top, done = start, False
    while not done:
        obs, _, terminated, truncated, info = env.step(push(obs))
        top = max(top, info["sigma_max"][i])
        done = terminated or truncated
    assert start > bound  # the episode starts outside, by more than one bound (0.0066 against 0.005)
    assert top <= start + 2.0 * bound  # measured start + 1.39 bounds; start + 13 before the guard applied here


def test_the_loop_state_is_readable_through_public_names():
    """kinematics, evaluation, elapsed_steps, last_command and render_size: what rollouts, wrappers and the viewer
    read, checked against the robot model and the constraints evaluated afresh (issue 9.12)."""
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", frame_skip=4, width=64, height=48).unwrapped
    env.reset(seed=0)
    a = np.linspace(-0.5, 0.5, env.n)
    env.step(a)
    q = env.joint_state()[0]
    kin = env.robot.forward(q)
    np.testing.assert_array_equal(env.kinematics.points, kin.points)
    ev = env.constraints.evaluate(kin, 4 * env.dt)
    np.testing.assert_array_equal(env.evaluation.sigma, ev.sigma)
    np.testing.assert_array_equal(env.evaluation.grad, ev.grad)
    assert env.elapsed_steps == 4 and env.render_size == (64, 48)
    cmd = env.last_command
    np.testing.assert_allclose(cmd, a * env.v_max)
    cmd[:] = 0.0  # a copy: the loop's own command is untouched
    np.testing.assert_allclose(env.last_command, a * env.v_max)
