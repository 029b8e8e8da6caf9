"""PPO on a registered user system through the native SB3 adapter; the trained policy's mean return
over 10 seeded episodes next to zero action's (the examples' ``__main__``)."""

import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO

import mech_envs


def train_and_compare(
    env_id: str, timesteps: int, n_envs: int = 8, episodes: int = 10, seed: int = 0
) -> dict:
    torch.set_num_threads(1)  # a 64x64 MLP: more threads only add overhead here
    start = time.perf_counter()
    venv = mech_envs.make_sb3_vec_env(env_id, n_envs, seed=seed)
    n_steps = max(16, min(256, timesteps // n_envs))
    agent = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(256, n_steps * n_envs),
        seed=seed,
        verbose=0,
    ).learn(timesteps)
    wall = time.perf_counter() - start
    env = gym.make(env_id)
    policies = {
        "PPO": lambda obs: agent.predict(obs, deterministic=True)[0],
        "zero action": lambda obs: np.zeros(env.action_space.shape, np.float32),
    }
    returns = {
        name: float(np.mean([episode_return(env, policy, 1000 + s) for s in range(episodes)]))
        for name, policy in policies.items()
    }
    print(
        f"{env_id}: {timesteps} PPO steps in {wall:.0f} s; mean return over {episodes} episodes: "
        + ", ".join(f"{k} {v:.1f}" for k, v in returns.items())
    )
    return returns


def episode_return(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total, done = total + reward, terminated or truncated
    return total
