"""The vector environment (``gym.make_vec``, ``smgym.envs.vector_env``) against the scalar one, and its Gymnasium API.

Agreement: robot i of ``ArmVectorEnv`` seeded s follows ``ArmEnv(backend="kinematic")`` seeded s + i, for the same
actions, under the sliding-mode filter in both modes, over 1,200-2,100 control periods (frame_skip = 1) per robot with
constraints active and with episodes ending and restarting (a short t_max): joint positions within 1e-9 rad, rewards,
costs, terminations and truncations alike. Forward kinematics and the constraint rows are the same compiled kernels
in both; the supervisor's sample is a compiled batch of its own (``smgym.supervisor.kernels``) against the scalar
``SlidingModeSupervisor``, with per-robot active sets, blocking and f_AR: the measured difference is 0 to 1.1e-16.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import smgym
from smgym.envs.arm_env import ArmEnv
from smgym.envs.vector_env import ArmVectorEnv

B = 3


def _actions(rng: np.random.Generator, steps: int, n: int, hold: int = 60) -> np.ndarray:
    """Piecewise-constant random actions (steps, B, n): held for ``hold`` periods, so the arms run into their
    constraints instead of jittering in place."""
    blocks = rng.uniform(-1.0, 1.0, (steps // hold + 1, B, n))
    return np.repeat(blocks, hold, axis=0)[:steps]


def _agree(scenario: str, mode: str, steps: int = 1200, **settings) -> dict:
    vec = ArmVectorEnv(scenario, B, filter="sliding-mode", filter_params={"mode": mode}, frame_skip=1, **settings)
    envs = [ArmEnv(scenario, backend="kinematic", frame_skip=1, **settings) for _ in range(B)]
    for e in envs:
        e.set_filter("sliding-mode", mode=mode)
    acts = _actions(np.random.default_rng(3), steps, vec.n)
    vec.reset(seed=11)
    for i, e in enumerate(envs):
        e.reset(seed=11 + i)
    ended = [False] * B
    worst, active, resets = 0.0, 0, 0
    for k in range(steps):
        obs, reward, term, trunc, info = vec.step(acts[k])
        for i, e in enumerate(envs):
            if ended[i]:  # NextStep autoreset: this step restarts robot i and ignores its action
                o, _ = e.reset()
                r, t, tr, cost = 0.0, False, False, info["cost"][i]
                resets += 1
            else:
                o, r, t, tr, inf = e.step(acts[k, i])
                cost = inf["cost"]
                active += bool(inf["filter"]["active"])
            ended[i] = t or tr
            assert (t, tr) == (term[i], trunc[i]), (k, i)
            assert r == pytest.approx(reward[i], abs=1e-9) and cost == pytest.approx(info["cost"][i], abs=1e-9)
            worst = max(worst, float(np.abs(e.joint_state()[0] - vec.q[i]).max()))
            np.testing.assert_allclose(o, obs[i], rtol=1e-6, atol=1e-6)  # float32: one ulp apart at most
    return {"worst": worst, "active": active, "resets": resets}


#: (scenario, t_max s, periods) -> robot-periods with an active constraint measured in (task, joint) mode
ACTIVE = {("planar6r-reach", 0.4, 1200): (318, 669), ("iiwa-track-capsules", 0.4, 1200): (584, 364),
          ("panda-moving-obstacle", 1.0, 2100): (27, 146)}


@pytest.mark.parametrize("mode", ["task", "joint"])
@pytest.mark.parametrize("case", list(ACTIVE), ids=[c[0] for c in ACTIVE])
def test_each_robot_follows_the_scalar_environment(case, mode):
    """Planar6R-Reach (goals drawn per robot), Iiwa-Track with its distance rows, Panda-MovingObstacle (each robot its
    own ball, python-fcl rows), with t_max short enough that every robot restarts twice."""
    scenario, t_max, steps = case
    r = _agree(scenario, mode, steps=steps, t_max=t_max)
    assert r["worst"] <= 1e-9  # measured 0 to 1.1e-16 rad
    assert r["resets"] >= 2 * B
    assert r["active"] >= ACTIVE[case][mode == "joint"] / 3, r


@pytest.mark.parametrize("env_id", list(smgym.envs.ENV_IDS))
def test_make_vec_gives_a_batched_vector_env_for_every_id(env_id):
    env = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point", filter="sliding-mode")
    try:
        assert isinstance(env.unwrapped, ArmVectorEnv) and env.num_envs == 4
        single = gym.make(env_id, backend="kinematic")
        assert env.single_observation_space == single.observation_space
        assert env.single_action_space == single.action_space
        single.close()
        obs, info = env.reset(seed=0)
        assert obs.shape == (4,) + env.single_observation_space.shape and obs.dtype == np.float32
        for _ in range(3):
            obs, reward, term, trunc, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert reward.shape == term.shape == trunc.shape == info["cost"].shape == (4,)
        assert np.all(info["cost"] >= 0.0) and info["_cost"].all()
    finally:
        env.close()


def test_same_step_autoreset_reports_the_final_observation():
    env = ArmVectorEnv("planar6r-reach", 2, autoreset_mode="SameStep", t_max=0.04)  # 2 agent steps per episode
    env.reset(seed=1)
    env.step(np.zeros((2, env.n)))
    obs, _, _, trunc, info = env.step(np.ones((2, env.n)))
    assert trunc.all() and info["_final_obs"].all()
    assert not np.allclose(info["final_obs"][0], obs[0])  # obs is the new episode's first
    np.testing.assert_array_equal(env.steps, 0)
    assert info["final_info"]["t"][0] == pytest.approx(0.04)


def test_next_step_autoreset_ignores_the_action_of_a_restarting_robot():
    env = ArmVectorEnv("planar6r-reach", 2, t_max=0.04)
    first, _ = env.reset(seed=1)
    env.step(np.zeros((2, env.n)))
    _, _, _, trunc, _ = env.step(np.zeros((2, env.n)))
    assert trunc.all()
    obs, reward, term, trunc, info = env.step(np.ones((2, env.n)))  # the restart: actions ignored
    assert not (term.any() or trunc.any()) and np.all(reward == 0.0)
    np.testing.assert_array_equal(env.steps, 0)
    assert np.abs(obs[:, env.observation_layout["qdot"]]).max() == 0.0


def test_seeds_per_robot_and_reset_mask():
    env = ArmVectorEnv("planar6r-reach", 3)
    a, _ = env.reset(seed=[5, 6, 5])
    np.testing.assert_array_equal(a[0], a[2])
    assert not np.array_equal(a[0], a[1])
    goal = env.goal.copy()
    env.reset(seed=[9, 9, 9], options={"reset_mask": [False, True, False]})
    np.testing.assert_array_equal(env.goal[[0, 2]], goal[[0, 2]])
    assert not np.array_equal(env.goal[1], goal[1])


def test_bad_input_is_refused_with_the_value_named():
    env = ArmVectorEnv("planar6r-reach", 2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 6\)"):
        env.step(np.zeros((3, 6)))
    bad = np.zeros((2, 6))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match="robot 1 .*non-finite entries at \\[4\\]"):
        env.step(bad)
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        ArmVectorEnv("planar6r-reach", 0)
    with pytest.raises(ValueError, match=r"joint_noise range \(0.02, 0.01\): low must not exceed high"):
        ArmVectorEnv("planar6r-reach", 2, joint_noise=(0.02, 0.01))
    with pytest.raises(ValueError, match="command_dropout range's high must be a probability in \\[0, 1\\), got 1.5"):
        ArmVectorEnv("planar6r-reach", 2, command_dropout=(0.0, 1.5))
    with pytest.raises(ValueError, match="acceleration_scale needs .*actuation='limited'"):
        ArmVectorEnv("planar6r-reach", 2, acceleration_scale=(0.5, 1.0))
    with pytest.raises(ValueError, match="unknown actuation 'rated'"):
        ArmVectorEnv("planar6r-reach", 2, actuation="rated")
    with pytest.raises(ValueError, match="unknown filter 'qp'"):
        ArmVectorEnv("planar6r-reach", 2, filter="qp")
    with pytest.raises(TypeError, match="unknown keyword argument 'u_pluss'"):
        ArmVectorEnv("planar6r-reach", 2, u_pluss=3)


@pytest.mark.parametrize("filt, params", [("sliding-mode", {"law": "pinv"}), ("cbf-qp", {})], ids=["pinv", "cbf-qp"])
def test_filters_of_other_settings_follow_the_scalar_environment(filt, params):
    """The pinv law runs in the compiled batch like the transpose law; the CBF-QP solves one QP per robot (the vector
    env runs one scalar filter per robot, ``PerRobot``); every robot follows its scalar env."""
    from smgym.filters import BatchSlidingMode, PerRobot

    vec = ArmVectorEnv("planar6r-reach", B, filter=filt, filter_params=params, frame_skip=1)
    assert isinstance(vec.filter, BatchSlidingMode if filt == "sliding-mode" else PerRobot)
    envs = [ArmEnv("planar6r-reach", backend="kinematic", frame_skip=1) for _ in range(B)]
    for e in envs:
        e.set_filter(filt, **params)
    vec.reset(seed=4)
    for i, e in enumerate(envs):
        e.reset(seed=4 + i)
    for a in _actions(np.random.default_rng(0), 300, 6):
        vec.step(a)
        for i, e in enumerate(envs):
            e.step(a[i])
    for i, e in enumerate(envs):
        np.testing.assert_allclose(vec.q[i], e.joint_state()[0], atol=1e-12)
    assert vec.filter.interventions.sum() >= 150  # the filters acted: measured 523 (pinv) and 453 (CBF-QP) periods


@pytest.mark.parametrize("filt", ["none", "sliding-mode"])
def test_rate_limited_joints_follow_the_scalar_environment(filt):
    """actuation="limited": the velocity interface for B robots between the filter and the joints, and the
    sliding-mode filter that knows the limits (braking-aware, robot by robot), as in ``ArmEnv``. Unfiltered, the
    interface cuts the random commands' jumps; filtered, the output is already within reach and the filter acts."""
    kw = {"filter": filt, "frame_skip": 1, "actuation": "limited", "t_max": 0.4}
    vec = ArmVectorEnv("planar6r-reach", B, **kw)
    envs = [ArmEnv("planar6r-reach", backend="kinematic", **kw) for _ in range(B)]
    vec.reset(seed=2)
    for i, e in enumerate(envs):
        e.reset(seed=2 + i)
    ended, limited = [False] * B, 0
    for a in _actions(np.random.default_rng(1), 1000, 6):
        _, _, term, trunc, info = vec.step(a)
        for i, e in enumerate(envs):
            if ended[i]:
                e.reset()
                ended[i] = False
                continue
            _, _, t, tr, inf = e.step(a[i])
            ended[i] = t or tr
            assert inf["rate_limited"] == info["rate_limited"][i]
            limited += inf["rate_limited"]
            np.testing.assert_allclose(vec.q[i], e.joint_state()[0], atol=1e-12)
    if filt == "none":
        assert limited >= 1000, limited  # the interface cut commands: measured 2,994 robot-periods of 3,000
    else:
        # the filter acted in every period of the last episodes (it slows the task to the rate-limited output):
        # measured 198 per robot
        assert vec.filter.interventions.sum() >= 200, vec.filter.interventions


@pytest.mark.parametrize("workers", [1, 2])
def test_pybullet_backend_runs_the_arms_in_one_client_per_process(workers):
    """gym.make_vec(..., backend="pybullet"): the arms in one PyBullet client (``PyBulletBatch``), in one process or
    in one per core (``WorkerVectorEnv``, the default); each robot follows its scalar PyBullet env (each in a client
    of its own) through episodes that end and restart (SameStep: the final observations too), to the solver's
    round-off: measured 0.0, each robot its own solver island."""
    from smgym.envs.bullet_batch import PyBulletBatch
    from smgym.envs.workers import WorkerVectorEnv

    kw = {"filter": "sliding-mode", "t_max": 0.2}
    env = gym.make_vec("smgym/Planar6R-Reach-v0", num_envs=3, vectorization_mode="vector_entry_point",
                       backend="pybullet", filter_params={"mode": "joint"}, autoreset_mode="SameStep",
                       workers=workers, **kw)
    one = [gym.make("smgym/Planar6R-Reach-v0", backend="pybullet", **kw) for _ in range(3)]
    try:
        if workers == 1:
            assert isinstance(env.unwrapped.arms.backend, PyBulletBatch)
        else:
            assert isinstance(env.unwrapped, WorkerVectorEnv) and env.unwrapped.workers == 2
        env.reset(seed=0)
        for i, e in enumerate(one):
            e.unwrapped.set_filter("sliding-mode", mode="joint")
            e.reset(seed=i)
        worst, ends = 0.0, 0
        for a in _actions(np.random.default_rng(1), 40, 6, hold=5):
            obs, _, term, trunc, info = env.step(a)
            for i, e in enumerate(one):
                o, _, t, tr, _ = e.step(a[i])
                assert (t, tr) == (term[i], trunc[i])
                if t or tr:
                    worst, ends = max(worst, float(np.abs(o - info["final_obs"][i]).max())), ends + 1
                    o, _ = e.reset()
                worst = max(worst, float(np.abs(o - obs[i]).max()))
        assert worst == 0.0 and ends >= 6, (worst, ends)
    finally:
        env.close()
        for e in one:
            e.close()


def test_faults_follow_the_scalar_environment_robot_by_robot():
    """Faults in the batch (delay, encoder noise, dropout, on rate-limited joints): robot i of the vector env seeded s
    draws its faults from its own generator as the scalar env seeded s + i does, so both move alike (to 1e-12 rad)
    through episodes that end and restart; the faults acted (commands dropped, the filter saw noise)."""
    kw = {"filter": "sliding-mode", "frame_skip": 1, "actuation": "limited", "t_max": 0.3, "action_delay": 2,
          "joint_noise": 1e-3, "velocity_noise": 1e-2, "command_dropout": 0.1}
    vec = ArmVectorEnv("planar6r-reach", B, filter_params={"mode": "joint"},
                       **{k: v for k, v in kw.items() if k != "filter"}, filter="sliding-mode")
    envs = [ArmEnv("planar6r-reach", backend="kinematic", **kw) for _ in range(B)]
    for e in envs:
        e.set_filter("sliding-mode", mode="joint")
    vec.reset(seed=7)
    for i, e in enumerate(envs):
        e.reset(seed=7 + i)
    ended, dropped, worst, restarts = [False] * B, 0, 0.0, 0
    for a in _actions(np.random.default_rng(2), 900, 6):
        _, _, _, _, info = vec.step(a)
        dropped += int(info["command_dropped"].sum())
        for i, e in enumerate(envs):
            if ended[i]:
                e.reset()
                ended[i], restarts = False, restarts + 1
                continue
            _, _, t, tr, inf = e.step(a[i])
            ended[i] = t or tr
            assert inf["command_dropped"] == info["command_dropped"][i]
            worst = max(worst, float(np.abs(vec.q[i] - e.joint_state()[0]).max()))
    assert worst <= 1e-12, worst  # measured 0.0
    assert restarts >= 2 * B and dropped >= 100, (restarts, dropped)  # measured 9 restarts, 263 dropped periods
    # the same robots in a batch of 64 (every kernel shared among the cores) move alike
    wide = ArmVectorEnv("planar6r-reach", 64, filter_params={"mode": "joint"},
                        **{k: v for k, v in kw.items() if k != "filter"}, filter="sliding-mode")
    wide.reset(seed=7)
    vec.reset(seed=7)
    for a in _actions(np.random.default_rng(2), 300, 6):
        vec.step(a)
        wide.step(np.concatenate([a, np.zeros((61, 6))]))
    np.testing.assert_array_equal(wide.q[:B], vec.q)


def test_randomised_sizes_are_drawn_per_robot_and_episode_within_their_ranges():
    """Domain randomisation: every reset draws each robot's action delay, encoder noise, dropout and acceleration
    scale from its own generator, uniformly in the ranges given (the delay an integer range); the same seeds give the
    same draws, robots and episodes differ, and the velocity interface takes the scaled limits."""
    ranges = {"action_delay": (0, 3), "joint_noise": (0.0, 1e-3), "velocity_noise": (1e-3, 1e-2),
              "command_dropout": (0.0, 0.2), "acceleration_scale": (0.5, 1.0)}
    vec = ArmVectorEnv("planar6r-reach", 64, actuation="limited", **ranges)
    arms = vec.arms

    def sizes():
        f = arms.faults
        return np.column_stack([f.delay, f.joint_noise, f.velocity_noise, f.dropout, arms.limiter.step[:, 0] /
                                (arms.limiter.acceleration[0] * arms.dt)])

    vec.reset(seed=3)
    first = sizes()
    for col, (lo, hi) in enumerate(ranges.values()):
        assert np.all((first[:, col] >= lo) & (first[:, col] <= hi)), (col, first[:, col])
        assert len(np.unique(first[:, col])) > (3 if col == 0 else 32)  # robot by robot
    assert set(first[:, 0].astype(int)) == {0, 1, 2, 3}
    vec.reset()
    assert not np.array_equal(sizes(), first)  # episode by episode
    vec.reset(seed=3)
    np.testing.assert_array_equal(sizes(), first)  # replayed by the seeds
    one = ArmEnv("planar6r-reach", backend="kinematic", actuation="limited", **ranges)
    one.reset(seed=3 + 5)
    f = one.arms.faults
    assert (f.delay[0], f.joint_noise[0], f.dropout[0]) == (first[5, 0], first[5, 1], first[5, 3])  # robot 5's draws
    for bad, match in (({"action_delay": (2, 1)}, r"action_delay range \(2, 1\): low must not exceed high"),
                       ({"acceleration_scale": (0.0, 1.0)}, r"acceleration_scale range's low must be a finite number "
                                                            r"> 0, got 0.0"),
                       ({"action_delay": (0, 1.5)}, r"action_delay range's high must be a whole number"),
                       ({"joint_noise": (1e-3,)}, r"joint_noise must be a number or a \(low, high\) range")):
        with pytest.raises(ValueError, match=match):
            ArmVectorEnv("planar6r-reach", 2, actuation="limited", **bad)
