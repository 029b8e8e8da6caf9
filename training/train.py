"""Train an SB3 agent on a mech_envs task.

    python -m training.train --env mech_envs/IntermediateAxis-v0 --algo ppo [--timesteps N] [--seed S]
        [--n-envs K] [--env-kwargs max_torque=0.01 ...] [--out runs/NAME] [--resume | --overwrite]

Hyperparameters come from ``training/hyperparams/<algo>.yml`` (rl-zoo3's format, keyed by env id).
A run directory holds ``model.zip``, ``vecnormalize.pkl`` (observation/reward statistics, saved with
the model), ``checkpoints/``, ``tb/`` (TensorBoard), ``monitor/segment<k>/`` (per-episode CSVs of
each training segment: the learning curve) and ``run.json`` (arguments, hyperparameters, commit, wall time, steps done).  Ctrl-C (SIGINT)
saves the model before exiting; ``--resume`` continues from the saved model up to ``--timesteps``.
A run directory that holds a run already is refused unless ``--resume`` or ``--overwrite`` (which
deletes it first) says what to do with it: new files beside an old run's would mix the two (its
learning curve would join both runs' episodes).  A non-empty directory without a ``run.json`` is
refused either way.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import json
import pathlib
import shutil
import subprocess
import time
from typing import Any

import mech_envs
from training import hyperparams

ALGOS = ("ppo", "sac", "td3")


def algo_class(name: str):
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[name]


def parse_env_kwargs(pairs: list[str]) -> dict[str, Any]:
    """``["max_torque=0.01", "inertia=(0.5, 0.3, 0.25)"]`` -> a dict of Python literals."""
    out = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise ValueError(f"--env-kwargs takes key=value pairs, got {pair!r}")
        key, value = pair.split("=", 1)
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value  # a bare string such as render_mode=rgb_array
    return out


def import_packages(names) -> None:
    """Import the modules that register the ids to train on (a user's own systems, say), as
    rl-zoo3's ``--gym-packages`` does; ModuleNotFoundError names the module."""
    for name in names or ():
        importlib.import_module(name)


def commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def make_env(
    env_id: str, n_envs: int, seed: int, env_kwargs: dict, monitor_dir: pathlib.Path | None
):
    """The natively batched SB3 VecEnv of ``n_envs`` sub-envs (``mech_envs.make_sb3_vec_env``),
    monitored: per-episode returns to ``monitor_dir`` and ``is_success`` to SB3's success-rate log."""
    from stable_baselines3.common.vec_env import VecMonitor

    venv = mech_envs.make_sb3_vec_env(env_id, n_envs, seed=seed, **env_kwargs)
    filename = None
    if monitor_dir is not None:
        monitor_dir.mkdir(parents=True, exist_ok=True)
        filename = str(monitor_dir / "vec")
    return VecMonitor(venv, filename=filename, info_keywords=("is_success",))


def default_run_dir(env_id: str, algo: str, seed: int) -> pathlib.Path:
    return pathlib.Path("runs") / f"{env_id.split('/')[-1]}_{algo}_s{seed}"


def train(
    env_id: str,
    algo: str = "ppo",
    timesteps: int | None = None,
    seed: int = 0,
    n_envs: int | None = None,
    env_kwargs: dict | None = None,
    out: pathlib.Path | None = None,
    resume: bool = False,
    progress_bar: bool = True,
    checkpoint_every: int = 50_000,
    conf_file: pathlib.Path | None = None,
    verbose: int = 0,
    overwrite: bool = False,
    gym_packages=(),
) -> dict:
    """Train (or resume) one run; returns the run record written to ``run.json``.  A non-empty ``out``
    needs ``resume`` (continue it) or ``overwrite`` (delete it first).  ``gym_packages``: modules to
    import first (they register ``env_id``); the record keeps them for ``training.evaluate``."""
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.vec_env import VecNormalize

    import_packages(gym_packages)
    hp = hyperparams.load(algo, env_id, conf_file)
    timesteps = int(timesteps if timesteps is not None else hp.get("n_timesteps", 100_000))
    n_envs = int(n_envs if n_envs is not None else hp.get("n_envs", 1))
    env_kwargs = env_kwargs or {}
    out = pathlib.Path(out or default_run_dir(env_id, algo, seed))
    if not resume and out.is_dir() and any(out.iterdir()):
        if not (out / "run.json").exists():  # never delete a folder this script did not write
            raise FileExistsError(
                f"{out} holds files but no run (no run.json): give an empty or new --out"
            )
        if not overwrite:
            raise FileExistsError(
                f"{out} holds a run already: continue it with --resume, start it over with --overwrite, "
                "or give another --out"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    record_path = out / "run.json"
    previous = json.loads(record_path.read_text()) if resume and record_path.exists() else {}

    segment = len(
        previous.get("segments", [])
    )  # a resumed run logs its episodes beside the earlier ones
    venv = make_env(
        env_id, n_envs, seed + 1000 * segment, env_kwargs, out / "monitor" / f"segment{segment}"
    )
    norm = hyperparams.normalize_kwargs(hp)
    cls = algo_class(algo)
    if resume:
        if not (out / "model.zip").exists():
            raise FileNotFoundError(f"--resume: no model.zip in {out}")
        if norm is not None:
            venv = VecNormalize.load(str(out / "vecnormalize.pkl"), venv)
        model = cls.load(out / "model.zip", env=venv, tensorboard_log=str(out / "tb"))
    else:
        if norm is not None:
            venv = VecNormalize(venv, gamma=hp.get("gamma", 0.99), **norm)
        model = cls(
            hp.get("policy", "MlpPolicy"),
            venv,
            seed=seed,
            tensorboard_log=str(out / "tb"),
            verbose=verbose,
            **hyperparams.to_model_kwargs(hp),
        )

    remaining = max(0, timesteps - model.num_timesteps)
    checkpoints = CheckpointCallback(
        save_freq=max(1, checkpoint_every // n_envs),
        save_path=str(out / "checkpoints"),
        name_prefix="model",
        save_vecnormalize=norm is not None,
    )
    start, interrupted = time.time(), False
    try:
        model.learn(
            remaining,
            callback=checkpoints,
            progress_bar=progress_bar,
            reset_num_timesteps=not resume,
            tb_log_name="run",
        )
    except KeyboardInterrupt:
        interrupted = True  # fall through: save what was learned
    finally:
        model.save(out / "model.zip")
        if norm is not None:
            model.get_env().save(str(out / "vecnormalize.pkl"))
        wall = time.time() - start
        record = {
            "env": env_id,
            "algo": algo,
            "seed": seed,
            "n_envs": n_envs,
            "env_kwargs": env_kwargs,
            "target_timesteps": timesteps,
            "gym_packages": list(gym_packages),
            "timesteps": int(model.num_timesteps),
            "normalize": norm is not None,
            "hyperparams": {k: v for k, v in hp.items()},
            "commit": commit(),
            "segments": previous.get("segments", [])
            + [
                {
                    "steps": int(model.num_timesteps),
                    "wall_s": round(wall, 1),
                    "interrupted": interrupted,
                }
            ],
        }
        record["wall_s"] = round(sum(s["wall_s"] for s in record["segments"]), 1)
        record_path.write_text(json.dumps(record, indent=2, default=str))
        venv.close()
    if interrupted:
        print(
            f"interrupted at {model.num_timesteps} steps: saved {out}/model.zip; continue with --resume"
        )
    return record


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="mech_envs/IntermediateAxis-v0")
    parser.add_argument("--algo", choices=ALGOS, default="ppo")
    parser.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="total steps (default: n_timesteps of the YAML entry)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-envs", type=int, default=None)
    parser.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument(
        "--out",
        type=pathlib.Path,
        default=None,
        help="run directory (default runs/<Env>_<algo>_s<seed>)",
    )
    parser.add_argument(
        "--conf-file",
        type=pathlib.Path,
        default=None,
        help="YAML file (default training/hyperparams/<algo>.yml)",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its model.zip"
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="delete the run in --out, if any, and start over"
    )
    parser.add_argument("--checkpoint-every", type=int, default=50_000)
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--gym-packages",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules to import first: they register the ids (as rl-zoo3's --gym-packages)",
    )
    args = parser.parse_args(argv)
    if args.resume and args.overwrite:
        parser.error("--resume continues a run, --overwrite deletes it: give one")
    try:
        record = train(
            args.env,
            args.algo,
            args.timesteps,
            args.seed,
            args.n_envs,
            parse_env_kwargs(args.env_kwargs),
            args.out,
            args.resume,
            not args.no_progress,
            args.checkpoint_every,
            args.conf_file,
            overwrite=args.overwrite,
            gym_packages=args.gym_packages,
        )
    except (FileExistsError, FileNotFoundError) as error:
        parser.error(str(error))
    print(
        f"{record['env']} {record['algo']} seed {record['seed']}: {record['timesteps']} steps in {record['wall_s']} s "
        f"-> {args.out or default_run_dir(args.env, args.algo, args.seed)}"
    )


if __name__ == "__main__":
    main()
