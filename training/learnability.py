"""Is a task learnable? A short PPO run, then seeded evaluation against zero action and the classical law.

    python -m training.learnability --env mech_envs/HeavyTop-v0 --timesteps 300000

Prints one JSON line per policy (mean/std return, success rate over ``--episodes`` seeded episodes).
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import mech_envs  # noqa: F401  (registers the ids)
from mech_envs.controllers import classical_controller


def evaluate(env_id: str, act, episodes: int, seed0: int = 10_000, env_kwargs=None) -> dict:
    """Mean/std return and success rate of ``act(obs) -> action`` over seeded episodes."""
    env = gym.make(env_id, **(env_kwargs or {}))
    returns, successes = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed0 + k)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(act(obs))
            total += reward
            done = terminated or truncated
        returns.append(total)
        successes.append(bool(info.get("is_success", False)))
    return {"return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)), "success_rate": float(np.mean(successes))}


def main(argv=None) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="mech_envs/IntermediateAxis-v0")
    parser.add_argument("--timesteps", type=int, default=300_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args(argv)

    start = time.time()
    venv = VecNormalize(make_vec_env(args.env, n_envs=args.n_envs, seed=args.seed), gamma=0.99)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=256, seed=args.seed, verbose=0)
    model.learn(args.timesteps, progress_bar=True)
    venv.training = False
    wall = time.time() - start

    def trained(obs):
        return model.predict(venv.normalize_obs(obs[None]), deterministic=True)[0][0]

    probe = gym.make(args.env)
    controller = classical_controller(probe)
    zero = np.zeros(probe.action_space.shape, dtype=np.float32)
    for name, act in (("ppo", trained), ("zero", lambda o: zero), ("classical", lambda o: controller.predict(o)[0])):
        row = {"env": args.env, "policy": name, "timesteps": args.timesteps, "seed": args.seed, **evaluate(args.env, act, args.episodes)}
        if name == "ppo":
            row["train_wall_s"] = round(wall, 1)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
