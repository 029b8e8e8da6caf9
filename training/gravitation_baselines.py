"""Δv and success of the gravitation tasks' classical controllers against zero and random actions.

    python -m training.gravitation_baselines [env_id ...] [--episodes 10]

Seeds 0, 1, ... (random actions from ``default_rng(1000 + seed)``).  Prints per policy the success
count, the Δv spent (``info["delta_v"]``), the return, the episode length, and how episodes ended;
for zero action also the largest invariant drift at the episode's end (the integrator's accuracy).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import mech_envs  # noqa: F401  (registers the ids)
from mech_envs.controllers import classical_controller

GRAVITATION_IDS = ("mech_envs/KeplerTransfer-v0", "mech_envs/ThreeBodyStationKeeping-v0", "mech_envs/ThreeBodyTransfer-v0")


def play(env, policy: str, seed: int):
    controller = classical_controller(env) if policy == "classical" else None
    rng = np.random.default_rng(1000 + seed)
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        if policy == "classical":
            action = controller.predict(obs)[0]
        elif policy == "zero":
            action = np.zeros(env.action_space.shape, dtype=np.float32)
        else:
            action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        if terminated or truncated:
            return total, steps, info


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("env_ids", nargs="*", default=GRAVITATION_IDS)
    parser.add_argument("--episodes", type=int, default=10)
    args = parser.parse_args(argv)
    for env_id in args.env_ids:
        env = gym.make(env_id)
        for policy in ("classical", "zero", "random"):
            start = time.time()
            runs = [play(env, policy, seed) for seed in range(args.episodes)]
            success = np.array([info["is_success"] for _, _, info in runs])
            dv = np.array([info["delta_v"] for _, _, info in runs])
            crashed = sum(bool(info.get("collided", False) or info.get("fell_into_sun", False)) for _, _, info in runs)
            print(f"{env_id} {policy:9s} success {success.sum()}/{len(runs)}  Δv mean {dv.mean():.4f} [{dv.min():.4f}, {dv.max():.4f}]"
                  f"  return {np.mean([r for r, _, _ in runs]):.2f}  steps {np.mean([n for _, n, _ in runs]):.0f}"
                  f"  crashed {crashed}  escaped {sum(bool(info.get('escaped', False)) for _, _, info in runs)}"
                  f"  numerical_error {sum(info['numerical_error'] for _, _, info in runs)}  ({time.time() - start:.0f} s)", flush=True)
            if policy == "zero":
                keys = [k for k in runs[0][2] if k.endswith("_drift")]
                print("    zero-action drift at the end, max over seeds: " + ", ".join(f"{k} {max(info[k] for _, _, info in runs):.1e}" for k in keys))
        if "hohmann_delta_v" in runs[0][2]:
            print(f"    Hohmann Δv: {runs[0][2]['hohmann_delta_v']:.4f}")


if __name__ == "__main__":
    main()
