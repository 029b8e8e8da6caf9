"""sbx (Stable-Baselines3 in JAX) on a rigid-body and a gravitation id: its PPO given the id itself
(SB3's own ``make_vec_env`` then makes it) and given the native SB3 vector env
(``mech_envs.sb3.make_sb3_vec_env``); The snippets of docs/libraries.md."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("jax")
sbx = pytest.importorskip("sbx")

import mech_envs  # noqa: E402, F401  (registers the ids)
from mech_envs.sb3 import make_sb3_vec_env  # noqa: E402

IDS = ["mech_envs/IntermediateAxis-v0", "mech_envs/KeplerTransfer-v0"]


@pytest.mark.slow  # each model compiles its JAX functions: ~10 s a test on 2 shared cores
@pytest.mark.parametrize("env_id", IDS[:1])
def test_ppo_trains_from_the_id(env_id):
    model = sbx.PPO("MlpPolicy", env_id, n_steps=64, batch_size=32, n_epochs=2, seed=0)
    model.learn(total_timesteps=128)
    assert model.num_timesteps == 128
    obs = gym.make(env_id).reset(seed=0)[0]
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (3,) and np.isfinite(action).all()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_ppo_trains_on_the_native_sb3_vector_env(env_id):
    envs = make_sb3_vec_env(env_id, n_envs=8, seed=0, monitor=True, max_episode_steps=20)
    model = sbx.PPO("MlpPolicy", envs, n_steps=32, batch_size=64, n_epochs=2, seed=0)
    model.learn(total_timesteps=512)
    assert model.num_timesteps == 512
    episodes = list(model.ep_info_buffer)  # VecMonitor's returns of the episodes that ended
    assert len(episodes) >= 8 and all(e["l"] <= 20 and np.isfinite(e["r"]) for e in episodes)
    actions, _ = model.predict(envs.reset(), deterministic=True)
    assert actions.shape == (8, 3) and np.abs(actions).max() <= 1.0
    envs.close()
