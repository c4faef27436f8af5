"""``goal_conditioned=True``: the Dict observation and ``compute_reward`` that SB3's HerReplayBuffer expects."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import smgym  # noqa: F401
from smgym.envs import GOAL_CONDITIONED_DEFAULTS
from smgym.wrappers import GoalConditioned, SafetyFilter

REACH = ("smgym/Planar6R-Reach-v0", "smgym/Panda-Reach-v0", "smgym/Iiwa-Shelf-v0", "smgym/Panda-MovingObstacle-v0")


def layer(env) -> GoalConditioned:
    while not isinstance(env, GoalConditioned):
        env = env.env
    return env


@pytest.mark.parametrize("env_id", REACH)
def test_the_dict_observation_splits_the_flat_one_without_the_goal_in_the_observation(env_id):
    flat = gym.make(env_id, backend="kinematic", **GOAL_CONDITIONED_DEFAULTS)
    goal = gym.make(env_id, backend="kinematic", goal_conditioned=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "different from the unwrapped version": the wrapper is what is checked
        check_env(layer(goal), skip_render_check=True)
    f, _ = flat.reset(seed=4)
    g, _ = goal.reset(seed=4)
    lay = flat.unwrapped.observation_layout
    np.testing.assert_array_equal(g["achieved_goal"], f[lay["position"]])
    np.testing.assert_array_equal(g["desired_goal"], f[lay["target"]])
    keep = np.ones(f.shape[0], dtype=bool)
    keep[lay["target"]] = keep[lay["target_vel"]] = False
    np.testing.assert_array_equal(g["observation"], f[keep])
    assert goal.observation_space.contains(g)


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_step_rewards_are_compute_reward_of_the_observed_goals(reward_type):
    """Both environments in lockstep, driven by the pseudo-inverse source (which reaches the goal) from the flat
    observation."""
    from smgym.sources import SOURCES

    tol = 0.05
    env = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", goal_conditioned=True, reward_type=reward_type,
                   success_tolerance=tol)
    flat = gym.make("smgym/Planar6R-Reach-v0", backend="kinematic", success_tolerance=tol, **GOAL_CONDITIONED_DEFAULTS)
    src = SOURCES["pseudo-inverse"](flat)
    o, _ = env.reset(seed=1)
    f, _ = flat.reset(seed=1)
    achieved, desired, rewards, flat_rewards = [], [], [], []
    for _ in range(250):
        a = src(f)
        o, r, te, tr, info = env.step(a)
        f, fr, *_ = flat.step(a)
        achieved.append(o["achieved_goal"])
        desired.append(o["desired_goal"])
        rewards.append(r)
        flat_rewards.append(fr)
        if te or tr:
            break
    d = np.linalg.norm(np.array(achieved, dtype=float) - np.array(desired, dtype=float), axis=1)
    expected = -d if reward_type == "dense" else -(d > tol).astype(float)
    batch = layer(env).compute_reward(np.array(achieved), np.array(desired), [{}] * len(d))  # vectorised
    assert batch.shape == d.shape and batch.dtype == np.float32
    np.testing.assert_allclose(batch, expected, atol=1e-6)
    np.testing.assert_allclose(rewards, expected, atol=1e-6)
    if reward_type == "dense":  # the environment's own reward, up to the float32 of the observation
        np.testing.assert_allclose(rewards, flat_rewards, atol=1e-5)
    else:  # -1 until the goal is within 5 cm, then 0 and the episode ends (measured: reached after 23 steps)
        assert te and rewards[-1] == 0.0 and set(rewards[:-1]) == {-1.0} and len(rewards) > 15


def test_her_trains_on_it_under_the_safety_filter():
    """SAC with SB3's HerReplayBuffer: relabelled goals need compute_reward through the wrappers (get_wrapper_attr),
    with the sliding-mode filter in the loop (joint mode)."""
    import torch
    from stable_baselines3 import SAC, HerReplayBuffer

    torch.set_num_threads(1)
    env = SafetyFilter(gym.make("smgym/Panda-Reach-v0", backend="kinematic", goal_conditioned=True,
                                reward_type="sparse"), mode="joint")
    model = SAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, learning_starts=300, device="cpu",
                seed=0, replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"})
    model.learn(400)
    buf = model.replay_buffer
    sample = buf.sample(64)
    assert sample.rewards.shape == (64, 1) and set(np.unique(sample.rewards)) <= {-1.0, 0.0}
    assert (sample.rewards == 0.0).any()  # relabelled with achieved goals ("future"), some transitions succeed


def test_bad_options_are_refused_by_name():
    with pytest.raises(ValueError, match="needs a reach task"):
        gym.make("smgym/Iiwa-Track-v0", backend="kinematic", goal_conditioned=True)
    with pytest.raises(ValueError, match="needs goal_conditioned=True"):
        gym.make("smgym/Panda-Reach-v0", backend="kinematic", reward_type="sparse")
    with pytest.raises(ValueError, match="unknown reward_type 'shaped'"):
        gym.make("smgym/Panda-Reach-v0", backend="kinematic", goal_conditioned=True, reward_type="shaped")


def test_goal_conditioned_sets_the_agents_rate_and_episode_length_unless_given():
    goal = gym.make("smgym/Panda-Reach-v0", backend="kinematic", goal_conditioned=True).unwrapped
    flat = gym.make("smgym/Panda-Reach-v0", backend="kinematic").unwrapped
    assert (flat.frame_skip, flat.max_steps) == (20, 5000)  # the scenario's 50 Hz for 5 s
    assert goal.frame_skip == GOAL_CONDITIONED_DEFAULTS["frame_skip"] == 40
    assert goal.max_steps * goal.dt == pytest.approx(GOAL_CONDITIONED_DEFAULTS["t_max"])
    given = gym.make("smgym/Panda-Reach-v0", backend="kinematic", goal_conditioned=True, frame_skip=10, t_max=1.0)
    assert (given.unwrapped.frame_skip, given.unwrapped.max_steps) == (10, 1000)


def test_the_entry_point_tells_gym_make_the_environments_render_modes():
    from smgym.envs import make_arm_env
    from smgym.envs.arm_env import ArmEnv

    assert make_arm_env.metadata == ArmEnv.metadata
