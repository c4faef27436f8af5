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
    with pytest.raises(ValueError, match=r"unknown algo 'dqn'; valid algos are \['ppo', 'sac', 'tqc'\]"):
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


def _monitor_steps(run: Path) -> np.ndarray:
    d = np.atleast_1d(np.genfromtxt(run / "monitor.monitor.csv", delimiter=",", names=True, skip_header=1))
    return np.cumsum(d["l"])


def test_an_interrupted_run_resumes_from_its_checkpoint_with_its_replay_buffer(tmp_path, baselines_script):
    """A run stopped after its checkpoint at 600 steps continues there: the replay buffer it saves at 900 holds the
    900 transitions but the unfinished episode's (HER drops those on loading; 300 if it had restarted empty), the
    monitor keeps the episodes up to 600 and goes on, and
    config.json says where it resumed; the training cost carries on from the checkpoint's."""
    from stable_baselines3 import SAC

    train = baselines_script("train")
    cfg = train.load_config(TRAIN.parent / "configs" / "planar6r-reach-sac-her.toml")
    cfg["algo_kwargs"] = {**cfg["algo_kwargs"], "learning_starts": 200, "batch_size": 32}
    cfg["checkpoint_every"] = 300
    first = train.train(cfg, safe=False, seed=0, out=tmp_path, steps=600)
    state = json.loads((tmp_path / "checkpoint" / "state.json").read_text())
    assert state["steps"] == 600 and state["training_cost"] == pytest.approx(first["training_cost"])
    with open(tmp_path / "monitor.monitor.csv", "a") as fh:  # an episode logged after the checkpoint, then lost
        fh.write("-1.0,50,1.0,0.0,False\n")
    meta = train.train(cfg, safe=False, seed=0, out=tmp_path, steps=900, resume=True)
    assert meta["resumed_at"] == 600 and meta["steps"] == 900
    assert meta["training_cost"] >= first["training_cost"] > 0  # raw training meets the constraints (measured 3-30)
    steps = _monitor_steps(tmp_path)
    assert steps[-1] <= 900 and np.all(np.diff(steps) > 0) and len(steps) >= 900 // 50
    model = SAC.load(tmp_path / "checkpoint" / "model.zip", env=train.make_env(cfg, safe=False), device="cpu")
    train.load_replay_buffer(model, tmp_path / "checkpoint" / "replay.pkl")
    assert model.num_timesteps == 900 and 900 - 50 < model.replay_buffer.size() <= 900  # measured 898
    with pytest.raises(ValueError, match="holds no checkpoint"):
        train.train(cfg, safe=False, seed=0, out=tmp_path / "new", steps=900, resume=True)


def test_ppo_trains_on_the_vector_env_raw_and_safe_and_counts_the_training_cost(tmp_path, baselines_script):
    """The n_envs configs: PPO on 16 arms of the vector env; the safe run's filter (the batched sliding-mode filter,
    joint mode) keeps the training cost far below the raw run's, and the cost counted over every step is at least
    the finished episodes' sum in the monitor."""
    train = baselines_script("train")
    cfg = train.load_config(TRAIN.parent / "configs" / "planar6r-reach-ppo-vec.toml")
    cfg["algo_kwargs"] = {**cfg["algo_kwargs"], "n_steps": 64}
    cfg["checkpoint_every"] = 2048
    cost = {}
    for safe in (False, True):
        out = tmp_path / ("safe" if safe else "raw")
        meta = train.train(cfg, safe=safe, seed=0, out=out, steps=4096)
        d = np.atleast_1d(np.genfromtxt(out / "monitor.monitor.csv", delimiter=",", names=True, skip_header=1))
        assert len(d) >= 16 and d["episode_cost"].sum() <= meta["training_cost"] + 1e-9
        cost[safe] = meta["training_cost"]
    assert cost[False] > 200 and cost[True] < 1.0  # measured: raw 673, safe 0.27 (within the bounds (51))
    # resumed on the vector env: the monitor rows of the new steps are appended (VecMonitor writes a file of its own)
    rows = len(_monitor_steps(tmp_path / "raw"))
    meta = train.train(cfg, safe=False, seed=0, out=tmp_path / "raw", steps=6144, resume=True)
    steps = _monitor_steps(tmp_path / "raw")
    assert meta["resumed_at"] == 4096 and len(steps) >= rows + 16 and steps[-1] <= 6144
    assert not list((tmp_path / "raw").glob("*.resumed*"))


def test_config_errors_for_the_vector_env_and_checkpoints(tmp_path, baselines_script):
    train = baselines_script("train")
    bad = tmp_path / "bad.toml"
    for text, message in (
            ("n_envs = 0", "n_envs must be a positive integer, got 0"),
            ("n_envs = 4\nenv_kwargs = { goal_conditioned = true }", "flat observation only"),
            ("checkpoint_every = -5", "checkpoint_every must be a positive number of steps, got -5")):
        bad.write_text(f'env = "smgym/Planar6R-Reach-v0"\nalgo = "ppo"\nsteps = 10\n{text}\n')
        with pytest.raises(ValueError, match=message):
            train.load_config(bad)


def test_tqc_with_her_trains_and_its_weights_load(tmp_path, baselines_script):
    """sb3-contrib's TQC (the study's row g) through the same config, run folder and loader as SAC."""
    import gymnasium as gym

    from smgym import policies

    train = baselines_script("train")
    cfg = train.load_config(TRAIN.parent / "configs" / "study" / "g-tqc-dense-25hz-2s.toml")
    cfg["algo_kwargs"] = {**cfg["algo_kwargs"], "learning_starts": 200, "batch_size": 32}
    train.train(cfg, safe=False, seed=0, out=tmp_path, steps=300)
    env = gym.make(cfg["env"], **cfg["env_kwargs"])
    policy = policies.load(str(tmp_path), env)
    assert type(policy).__name__ == "TQC"
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(policy.predict(obs, deterministic=True)[0])


def test_the_monitors_record_success_for_every_reach_task(tmp_path, baselines_script):
    """Success is recorded by the task's kind, not the id's name (Iiwa-Shelf is a reach task without "Reach")."""
    train = baselines_script("train")
    cfg = train.load_config(TRAIN.parent / "configs" / "iiwa-shelf-ppo-vec.toml")
    vec = train.make_env(cfg, safe=False, monitor_file=str(tmp_path / "m"))
    assert "is_success" in vec.info_keywords
    vec.close()
    one = train.make_env({"env": "smgym/Iiwa-Shelf-v0", "env_kwargs": {"backend": "kinematic"}}, safe=False)
    assert "is_success" in one.info_keywords
    track = train.make_env({"env": "smgym/Iiwa-Track-v0", "env_kwargs": {"backend": "kinematic"}}, safe=False)
    assert track.info_keywords == ("episode_cost",)
