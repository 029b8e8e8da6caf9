"""A system the notes never derive, built by a user: a double pendulum from its T and V, trained with SB3.

Task: a torque at the shoulder brings a swinging double pendulum back to rest, hanging straight down.
Run ``python examples/double_pendulum.py --timesteps 50000``; it prints the trained policy's mean
return over 10 seeded episodes next to zero action's.
"""

import argparse

import numpy as np
import sympy as sp
import torch
from stable_baselines3 import PPO

from mech_envs.envs.lagrangian_env import LagrangianEnv
from mech_envs.lagrangian import LagrangianModel


def make_env():
    # --- the README example: T and V of a double pendulum (unit masses and rods), then a task ---
    t, g = sp.symbols("t"), 9.81
    th1, th2 = sp.Function("theta1")(t), sp.Function("theta2")(t)
    x1, y1 = sp.sin(th1), -sp.cos(th1)  # the first bob; angles from hanging straight down
    x2, y2 = x1 + sp.sin(th2), y1 - sp.cos(th2)  # the second bob, hung from the first
    T = (x1.diff(t) ** 2 + y1.diff(t) ** 2 + x2.diff(t) ** 2 + y2.diff(t) ** 2) / 2
    V = g * (y1 + y2)
    model = LagrangianModel(T=T, V=V, coordinates=[th1, th2], time=t)
    return LagrangianEnv(model, actuated=[th1], max_force=10.0, angular=[th1, th2], initial_noise=[1.0, 1.0, 0.5, 0.5],
                         velocity_scale=5.0, max_episode_steps=200)


def main(timesteps: int = 50_000, episodes: int = 10, seed: int = 0) -> dict:
    torch.set_num_threads(1)  # a 64x64 MLP: more threads only add overhead (measured 2.8x slower with 2 here)
    env = make_env()
    # PPO's default rollout is 2048 steps; a smaller budget (the fast test's) shortens the rollout too
    agent = PPO("MlpPolicy", env, n_steps=min(2048, timesteps), batch_size=min(64, timesteps), seed=seed, verbose=0).learn(timesteps)
    policies = {"PPO": lambda obs: agent.predict(obs, deterministic=True)[0], "zero action": lambda obs: np.zeros(1, np.float32)}
    # the same 10 seeded starts (seeds 1000...) for both, none of them seen in training
    returns = {name: float(np.mean([episode_return(env, policy, 1000 + s) for s in range(episodes)])) for name, policy in policies.items()}
    print(f"after {timesteps} steps, mean return over {episodes} episodes: " + ", ".join(f"{k} {v:.1f}" for k, v in returns.items()))
    return returns


def episode_return(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total, done = total + reward, terminated or truncated
    return total


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=50_000)
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args()
    main(args.timesteps, args.episodes)
