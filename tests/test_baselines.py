"""The RL baseline script: a PPO smoke run on a filtered environment, with the cost visible through Monitor."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

TRAIN = Path(__file__).resolve().parents[1] / "baselines" / "train.py"


def test_ppo_trains_a_few_thousand_steps_with_the_filter_in_the_loop(tmp_path, baselines_script):
    """A smoke run, not a learning curve (2,048 steps teach PPO nothing measurable here; baselines/README.md has the
    full runs): the script trains with the filter in the loop, the weights it saves are the trained ones (they moved
    from the seed's initial weights), they load without unpickling code, and the policy acts."""
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO

    train = baselines_script("train")
    cfg = train.load_config(TRAIN.parent / "configs" / "planar6r-reach-ppo.toml")
    cfg["algo_kwargs"] = {**cfg["algo_kwargs"], "n_steps": 512}
    torch.manual_seed(0)
    initial = PPO("MlpPolicy", train.make_env(cfg, safe=True), seed=0, device="cpu", **cfg["algo_kwargs"])
    initial = {k: v.clone() for k, v in initial.policy.state_dict().items()}
    meta = train.train(cfg, safe=True, seed=0, out=tmp_path, steps=2048)
    assert meta["steps"] == 2048 and meta["safe"]
    monitor = np.genfromtxt(tmp_path / "monitor.monitor.csv", delimiter=",", names=True, skip_header=1)
    assert "episode_cost" in monitor.dtype.names and len(np.atleast_1d(monitor)) >= 1
    assert np.all(np.atleast_1d(monitor["episode_cost"]) >= 0)
    assert (tmp_path / "curve.png").stat().st_size > 1000
    json.loads((tmp_path / "config.json").read_text())
    # the weights load without unpickling code, into a freshly built policy that then acts
    state = torch.load(tmp_path / "policy.pt", weights_only=True)
    assert state.keys() == initial.keys()
    moved = [k for k in state if not torch.equal(state[k], initial[k])]
    assert len(moved) >= len(state) // 2, moved  # the updates reached most tensors (measured: all 13)
    env = train.make_env(cfg, safe=True)
    fresh = PPO("MlpPolicy", env, seed=1, device="cpu", **cfg["algo_kwargs"])
    fresh.policy.load_state_dict(state)
    assert all(torch.equal(v, state[k]) for k, v in fresh.policy.state_dict().items())
    obs, _ = env.reset(seed=0)
    action, _ = fresh.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_config_errors_name_the_problem(tmp_path, baselines_script):
    train = baselines_script("train")
    bad = tmp_path / "bad.toml"
    bad.write_text('env = "smgym/Planar6R-Reach-v0"\nalgo = "dqn"\nsteps = 10\n')
    with pytest.raises(ValueError, match=r"unknown algo 'dqn'; valid algos are \['ppo', 'sac'\]"):
        train.load_config(bad)
    bad.write_text('algo = "ppo"\nsteps = 10\n')
    with pytest.raises(ValueError, match="missing key 'env'"):
        train.load_config(bad)


def test_sac_with_her_trains_on_the_goal_conditioned_env_and_its_weights_load(tmp_path, baselines_script):
    """The [her] config: SAC + HerReplayBuffer on goal_conditioned=True (a smoke run of 600 steps, not a learning
    curve); the saved weights load through smgym.policies into a fresh MultiInputPolicy that acts on the Dict."""
    import gymnasium as gym

    from smgym import policies

    train = baselines_script("train")
    cfg = train.load_config(TRAIN.parent / "configs" / "panda-reach-sac-her.toml")
    cfg["algo_kwargs"] = {**cfg["algo_kwargs"], "learning_starts": 300}
    meta = train.train(cfg, safe=True, seed=0, out=tmp_path, steps=600)
    assert meta["steps"] == 600 and (tmp_path / "policy.pt").is_file()
    env = gym.make(cfg["env"], **cfg["env_kwargs"])
    policy = policies.load(str(tmp_path), env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    bad = tmp_path / "bad.toml"
    bad.write_text('env = "smgym/Panda-Reach-v0"\nalgo = "ppo"\nsteps = 10\nher = { n_sampled_goal = 4 }\n')
    with pytest.raises(ValueError, match="needs algo = 'sac'"):
        train.load_config(bad)
