"""End-to-end PPO training throughput: the default PPO entry against SB3's usual set-up, same run.

For each id (default: IntermediateAxis-v0), environment steps per second of ``model.learn`` —
rollouts and updates, everything a training run spends — under three set-ups:

- ``dummy x 8``: SB3 PPO over ``DummyVecEnv`` of 8 ``gym.make`` envs, n_steps 256, batch 256, the
  other settings SB3's defaults (10 epochs), ``VecNormalize`` — the shape of the old YAML entries;
- ``native x 8``: the same settings over ``mech_envs.make_sb3_vec_env`` (the env's share);
- ``entry``: the id's entry in ``training/hyperparams/ppo.yml`` as ``training.train`` builds it
  (native envs, its n_envs, n_steps, batch, epochs, schedule).

Each model is built and warmed up (one learn call, which also loads the kernels) outside the
clock; then every round times ``learn(--steps)`` of each set-up in turn, so that load from other
processes hits all alike.  Figures are medians over ``--rounds`` of the wall-clock rate and, beside
it, of the rate per second of this process's CPU time (``time.process_time``: what a quiet machine's
wall clock would show, with one torch thread); each ratio is the median of the per-round ratios to
``dummy x 8`` (target >= 5).  Torch runs ``--threads`` threads (default 1, as in
``training.benchmark``'s workers).

    python benchmarks/training_throughput.py [--envs ID ...] [--rounds 5] [--steps 200000] [--threads 1]

Timings are not tests: nothing here fails; the target column only reports.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MECH_ENVS_COMPILE", "wait")  # the compiled driver timed, never a stand-in

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

import mech_envs  # noqa: E402
from training import hyperparams  # noqa: E402
from training.train import make_vec_env, new_model  # noqa: E402

TARGET = 5.0
CLASSIC = {"n_envs": 8, "n_steps": 256, "batch_size": 256}


def classic_model(env_id: str, native: bool, seed: int = 0) -> PPO:
    """SB3 PPO with n_steps 256 and batch 256 over 8 envs (DummyVecEnv of gym.make, or native)."""
    n = CLASSIC["n_envs"]
    if native:
        venv = mech_envs.make_sb3_vec_env(env_id, n, seed=seed)
    else:
        venv = DummyVecEnv([lambda: gym.make(env_id) for _ in range(n)])
        venv.seed(seed)
    venv = VecNormalize(VecMonitor(venv))
    return PPO(
        "MlpPolicy",
        venv,
        n_steps=CLASSIC["n_steps"],
        batch_size=CLASSIC["batch_size"],
        seed=seed,
        device="cpu",
    )


def entry_model(env_id: str, seed: int = 0, key: str | None = None) -> PPO:
    """The PPO entry ``key`` (default: the id's own), built as ``training.train`` builds it on
    ``env_id`` (native envs, VecNormalize), with the entry's callbacks (``model.entry_callbacks``,
    which :func:`timed_learn` passes to ``learn``)."""
    hp = entry(env_id, key)
    venv = VecMonitor(make_vec_env(env_id, int(hp.get("n_envs", 1)), seed, {}, "native"))
    model = new_model(PPO, hp, venv, seed, device="cpu")
    model.entry_callbacks = hyperparams.callbacks(hp)
    return model


def entry(env_id: str, key: str | None = None) -> dict:
    return hyperparams.load("ppo", key or env_id)


def rollout(model: PPO) -> int:
    return model.n_steps * model.n_envs


def timed_learn(model: PPO, steps: int) -> tuple[float, float]:
    """Steps per second of wall time and of CPU time of one ``learn`` call of whole rollouts
    (about ``steps`` of them)."""
    steps = max(1, round(steps / rollout(model))) * rollout(model)
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(steps, callback=getattr(model, "entry_callbacks", None), reset_num_timesteps=False)
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--envs", nargs="+", default=["mech_envs/IntermediateAxis-v0"])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=200_000, help="steps per timed learn call")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    load_start = os.getloadavg()
    print(
        f"{platform.machine()}, {os.cpu_count()} CPUs, torch {torch.__version__} with {args.threads} "
        f"thread(s); {args.rounds} rounds of learn({args.steps}); load average {load_start[0]:.2f}"
    )
    rows = []
    for env_id in args.envs:
        models = {
            "dummy x 8": classic_model(env_id, native=False),
            "native x 8": classic_model(env_id, native=True),
            "entry": entry_model(env_id),
        }
        for model in models.values():  # warm-up: kernels, first rollout, torch's first passes
            model.learn(rollout(model), callback=getattr(model, "entry_callbacks", None))
        wall = {name: [] for name in models}
        cpu = {name: [] for name in models}
        for _ in range(args.rounds):
            for name, model in models.items():
                w, c = timed_learn(model, args.steps)
                wall[name].append(w)
                cpu[name].append(c)
        rows.append((env_id, wall, cpu))
    load_end = os.getloadavg()

    def ratio(rates, name):
        return statistics.median(r / d for r, d in zip(rates[name], rates["dummy x 8"]))

    print()
    print(
        "| env | set-up | PPO settings | steps/s (wall) | steps/s (CPU) | / dummy x 8 (wall) | / dummy x 8 (CPU) | target >= 5 x |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for env_id, wall, cpu in rows:
        settings = {
            "dummy x 8": "DummyVecEnv of gym.make x 8, n_steps 256, batch 256, 10 epochs",
            "native x 8": "make_sb3_vec_env x 8, n_steps 256, batch 256, 10 epochs",
        }
        hp = entry(env_id)
        settings["entry"] = (
            f"its entry: {hp['n_envs']} native envs x {hp['n_steps']} steps, "
            f"batch {hp['batch_size']}, {hp.get('n_epochs', 10)} epochs"
        )
        for name in wall:
            met = ""
            if name == "entry":
                met = "met" if ratio(wall, name) >= TARGET else "NOT met (wall)"
                met += "" if ratio(cpu, name) >= TARGET else ", NOT met (CPU)"
            print(
                f"| {env_id} | {name} | {settings[name]} | {statistics.median(wall[name]):,.0f} | "
                f"{statistics.median(cpu[name]):,.0f} | {ratio(wall, name):.1f} | {ratio(cpu, name):.1f} | {met} |"
            )
    print(f"\nload average {load_start[0]:.2f} at the start, {load_end[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
