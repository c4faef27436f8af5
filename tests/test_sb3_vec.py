"""SB3 trains directly on the vector environment (``smgym.envs.sb3.SB3VecEnv``): a smoke test of PPO and SAC, and
the VecEnv contract (same-step reset with the terminal observation, per-robot infos, seeds)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch  # noqa: E402
from stable_baselines3 import PPO, SAC  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor  # noqa: E402

from smgym.envs.sb3 import SB3VecEnv  # noqa: E402
from smgym.envs.vector_env import ArmVectorEnv  # noqa: E402

torch.set_num_threads(1)


def test_the_vec_env_contract():
    env = SB3VecEnv("smgym/Planar6R-Reach-v0", 4, filter="sliding-mode", t_max=0.06)  # 3 agent steps per episode
    env.seed(3)
    first = env.reset()
    assert first.shape == (4,) + env.observation_space.shape
    env.seed(3)
    np.testing.assert_array_equal(env.reset(), first)
    for _ in range(3):
        obs, reward, done, infos = env.step(np.stack([env.action_space.sample() for _ in range(4)]))
    assert done.all() and reward.dtype == np.float32 and len(infos) == 4
    assert all(info["TimeLimit.truncated"] for info in infos)
    assert not np.allclose(infos[0]["terminal_observation"], obs[0])  # obs already starts the next episode
    assert {"cost", "is_success", "tracking_error"} <= set(infos[0])
    with pytest.raises(ValueError, match="SameStep"):
        SB3VecEnv(ArmVectorEnv("planar6r-reach", 2))


@pytest.mark.parametrize("algo", [PPO, SAC])
def test_ppo_and_sac_train_on_the_vector_env(algo):
    env = VecMonitor(SB3VecEnv("smgym/Planar6R-Reach-v0", 8, filter="sliding-mode", t_max=0.2))
    kw = {"n_steps": 16, "batch_size": 64} if algo is PPO else {"learning_starts": 64, "batch_size": 64}
    model = algo("MlpPolicy", env, seed=0, device="cpu", **kw)
    model.learn(400)
    assert model.num_timesteps >= 400
    assert len(model.ep_info_buffer) > 0  # episodes ended and were reset inside the vector env
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (8, 6)
