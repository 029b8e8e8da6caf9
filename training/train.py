"""Train an SB3 agent on a mech_envs task.

    python -m training.train --env mech_envs/IntermediateAxis-v0 --algo ppo [--timesteps N] [--seed S]
        [--n-envs K] [--env-kwargs max_torque=0.01 ...] [--out runs/NAME] [--resume | --overwrite]
        [--vec-env native|dummy] [--solve-every STEPS [--stop-on-solve]]

Hyperparameters come from ``training/hyperparams/<algo>.yml`` (rl-zoo3's format, keyed by env id;
its ``callback`` key adds SB3 callbacks, e.g. ``training.adaptive_lr.AdaptiveKL``, the KL-adapted
learning rate).
The sub-envs are the natively batched ``mech_envs.make_sb3_vec_env`` for every id whose task is a
``MechEnv`` (``--vec-env dummy``: SB3's ``DummyVecEnv`` of ``gym.make``, the same episodes).  The run
trains whole rollouts (``n_steps × n_envs`` for PPO): ``--timesteps`` is rounded up to them, and the
progress bar counts the steps that really run (with output that is not a terminal, a line of
progress every ``--progress-every`` seconds instead).  torch runs on ``--torch-threads`` threads,
1 by default.  ``--solve-every K`` plays a deterministic
evaluation on held-out seeds every K steps and records the training wall time until its success
rate (``info["is_success"]``) first reaches the classical controller's (``training.solve``).

A run directory holds ``model.zip``, ``vecnormalize.pkl`` (observation/reward statistics, saved with
the model), ``checkpoints/``, ``tb/`` (TensorBoard), ``monitor/segment<k>/`` (per-episode CSVs of
each training segment: the learning curve), ``run.started`` (written first: the mark of a folder
this script made) and ``run.json`` (arguments, hyperparameters, commit, wall time, steps done).
Ctrl-C (SIGINT) and SIGTERM (a scheduler's timeout) save the model before exiting.  Every
``--checkpoint-every`` steps the model, its VecNormalize statistics and the step count are saved in
``checkpoints/``, each file written whole, so a run killed outright (SIGKILL, a lost machine) loses
at most one interval.  ``--resume`` continues up to ``--timesteps`` from the newest save:
``model.zip`` or the latest checkpoint, whichever holds more steps (an off-policy run starts with
an empty replay buffer).
A run directory that holds a run already is refused unless ``--resume`` or ``--overwrite`` (which
deletes it first) says what to do with it: new files beside an old run's would mix the two (its
learning curve would join both runs' episodes); so is one whose run was killed before it wrote
``run.json`` (``--overwrite`` clears it).  A non-empty directory without ``run.json`` or
``run.started`` is refused either way.  Counts and seeds are checked by the parser (``--timesteps
1e6`` is a count, 0 is not).  An unknown ``--env`` or ``--env-kwargs`` is refused before anything is created.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import json
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from training import hyperparams
from training.arguments import nonnegative_int, positive_float, positive_int
from training.envs import VEC_ENVS, make_vec_env
from training.solve import SolveClock, classical_controller_of


def algo_class(name: str):
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[name]


class EnvArgumentError(ValueError):
    """An ``--env`` id or ``--env-kwargs`` the registry or the task refuses (a one-line message)."""


def parse_env_kwargs(pairs: list[str]) -> dict[str, Any]:
    """``["max_torque=0.01", "inertia=(0.5, 0.3, 0.25)"]`` -> a dict of Python literals."""
    out = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise EnvArgumentError(f"--env-kwargs takes key=value pairs, got {pair!r}")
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


def check_env(env_id: str, env_kwargs: dict) -> None:
    """Refuse an unregistered id (naming the registered id meant, if any) or constructor arguments
    the task refuses, by building the env once — before a run creates anything."""
    import difflib

    import gymnasium as gym

    try:
        gym.spec(env_id)
    except gym.error.Error as error:
        registered = list(gym.registry)
        meant = [i for i in registered if i.split("/")[-1] == env_id.split("/")[-1]]
        meant = meant or difflib.get_close_matches(env_id, registered, n=1, cutoff=0.6)
        hint = f": did you mean {meant[0]!r}?" if meant else f" ({error})"
        raise EnvArgumentError(f"--env: {env_id!r} is not a registered id{hint}") from None
    try:
        gym.make(env_id, **env_kwargs).close()
    except (TypeError, ValueError) as error:
        message = str(error).split(" was raised from the environment creator")[0]
        raise EnvArgumentError(f"--env-kwargs {env_kwargs}: {message}") from None


def native_available(env_id: str) -> bool:
    """Whether ``env_id``'s task is a ``MechEnv``, which ``mech_envs.make_sb3_vec_env`` batches."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    from mech_envs.envs.base import MechEnv

    entry = gym.spec(env_id).entry_point
    cls = load_env_creator(entry) if isinstance(entry, str) else entry
    return isinstance(cls, type) and issubclass(cls, MechEnv)


def make_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: dict,
    monitor_dir: pathlib.Path | None,
    vec_env: str = "native",
):
    """The training VecEnv (:func:`make_vec_env`), monitored: per-episode returns to
    ``monitor_dir`` and ``is_success`` to SB3's success-rate log."""
    from stable_baselines3.common.vec_env import VecMonitor

    venv = make_vec_env(env_id, n_envs, seed, env_kwargs, vec_env)
    filename = None
    if monitor_dir is not None:
        monitor_dir.mkdir(parents=True, exist_ok=True)
        filename = str(monitor_dir / "vec")
    return VecMonitor(venv, filename=filename, info_keywords=("is_success",))


def planned_steps(model, remaining: int) -> int:
    """The steps ``model.learn(remaining)`` really runs: whole rollouts of ``n_steps × n_envs`` for
    PPO, ``train_freq × n_envs`` at a time for SAC and TD3 (one env step per sub-env otherwise)."""
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    if remaining <= 0:
        return 0
    if isinstance(model, OnPolicyAlgorithm):
        chunk = model.n_steps * model.n_envs
    else:
        freq = model.train_freq
        per_env = freq.frequency if freq.unit == TrainFrequencyUnit.STEP else 1
        chunk = per_env * model.n_envs
    return -(-remaining // chunk) * chunk


def rollout_text(model) -> str:
    """What one learning iteration collects, in words (for the message about rounding)."""
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    if isinstance(model, OnPolicyAlgorithm):
        return f"rollouts of {model.n_envs} envs x {model.n_steps} steps"
    return f"collections of {model.n_envs} envs x train_freq {model.train_freq.frequency}"


def new_model(cls, hp: dict, venv, seed: int, **kwargs):
    """A new model of the entry ``hp`` over ``venv`` (wrapped in ``VecNormalize`` where the entry
    normalises); ``kwargs`` go to the model's constructor."""
    from stable_baselines3.common.vec_env import VecNormalize

    norm = hyperparams.normalize_kwargs(hp)
    if norm is not None:
        venv = VecNormalize(venv, gamma=hp.get("gamma", 0.99), **norm)
    noise = hyperparams.action_noise(hp, int(math.prod(venv.action_space.shape)))
    if noise is not None:
        kwargs = {"action_noise": noise, **kwargs}
    return cls(
        hp.get("policy", "MlpPolicy"), venv, seed=seed, **kwargs, **hyperparams.to_model_kwargs(hp)
    )


def default_run_dir(env_id: str, algo: str, seed: int) -> pathlib.Path:
    return pathlib.Path("runs") / f"{env_id.split('/')[-1]}_{algo}_s{seed}"


# Written when a run starts, before anything else: a folder with it is one this script made, so
# --overwrite may delete it even when the run was killed before it wrote run.json.
STARTED = "run.started"


def prepare_run_dir(out: pathlib.Path, resume: bool, overwrite: bool) -> None:
    """Refuse or clear ``out`` as ``resume`` / ``overwrite`` say, then create it and mark it ours."""
    if not resume and out.is_dir() and any(out.iterdir()):
        finished, started = (out / "run.json").exists(), (out / STARTED).exists()
        if not (finished or started):  # never delete a folder this script did not write
            raise FileExistsError(
                f"{out} holds files but no run (no run.json): give an empty or new --out"
            )
        if not overwrite:
            what = "a run already" if finished else "a run that did not finish (killed?)"
            raise FileExistsError(
                f"{out} holds {what}: continue it with --resume, start it over with --overwrite, "
                "or give another --out"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / STARTED).touch()


class TextProgress(BaseCallback):
    """Progress as plain lines every ``every_s`` seconds, for output that is not a terminal (a
    batch job's log file), where SB3's progress bar writes nothing readable."""

    def __init__(self, total: int, every_s: float):
        super().__init__()
        self.total, self.every_s = total, every_s

    def _on_training_start(self) -> None:
        self.start = self.last = time.perf_counter()
        self.first = self.model.num_timesteps

    def _on_step(self) -> bool:
        now = time.perf_counter()
        if now - self.last >= self.every_s:
            self.last = now
            done = self.model.num_timesteps
            rate = (done - self.first) / max(now - self.start, 1e-9)
            returns = [e["r"] for e in self.model.ep_info_buffer or ()]
            mean = f", episode return {sum(returns) / len(returns):.3g}" if returns else ""
            print(
                f"progress: {done:,} / {self.total:,} steps ({done / self.total:.0%}), "
                f"{now - self.start:.0f} s, {rate:,.0f} steps/s{mean}",
                flush=True,
            )
        return True


def _atomic(write, path: pathlib.Path) -> None:
    """``write(tmp)`` then rename to ``path``: a kill at any moment leaves the old file or the new
    one whole, never half of one (a rename within a folder is atomic on POSIX)."""
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")  # SB3 keeps a given suffix
    write(tmp)
    os.replace(tmp, path)


class Checkpoints(BaseCallback):
    """Every ``every`` steps (rounded down to whole steps of the ``n_envs`` sub-envs): the model,
    its VecNormalize statistics and ``progress.json`` (steps, training wall time, the clock time
    of the save) in ``folder`` as ``model_<steps>_steps.zip`` and
    ``model_vecnormalize_<steps>_steps.pkl``, SB3's ``CheckpointCallback`` names.  Each file is
    written whole (:func:`_atomic`) and the statistics before the model, so a run killed at any
    moment (SIGKILL, a lost machine) leaves complete checkpoints only: ``--resume`` continues from
    the newest (:func:`latest_saved`), at most one interval behind."""

    def __init__(self, folder: pathlib.Path, every: int, n_envs: int, wall_before: float = 0.0):
        super().__init__()
        self.folder, self.save_freq = folder, max(1, every // n_envs)
        self.wall_before = wall_before

    def _on_training_start(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        self.start = time.time()

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            self.save()
        return True

    def save(self) -> None:
        steps = self.model.num_timesteps
        stats = self.model.get_vec_normalize_env()
        if stats is not None:
            _atomic(stats.save, self.folder / f"model_vecnormalize_{steps}_steps.pkl")
        _atomic(self.model.save, self.folder / f"model_{steps}_steps.zip")
        progress = {
            "steps": int(steps),
            "wall_s": round(self.wall_before + time.time() - self.start, 1),
            "saved_at": time.time(),
        }
        _atomic(lambda p: p.write_text(json.dumps(progress)), self.folder / "progress.json")


def saved_steps(path: pathlib.Path) -> int | None:
    """The step count a saved SB3 model holds (its zip's ``data``), None where the file is not a
    whole one (cut short by a kill before checkpoints were written atomically)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            return int(json.loads(archive.read("data"))["num_timesteps"])
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def latest_saved(out: pathlib.Path, normalized: bool):
    """``(steps, model, vecnormalize)`` of the newest whole save in the run folder ``out``: its
    ``model.zip`` (written at the end of a segment, by Ctrl-C or SIGTERM) or a checkpoint (all a
    SIGKILL leaves); ``model.zip`` on a tie.  None where there is none."""
    found = []
    candidates = [(out / "model.zip", out / "vecnormalize.pkl", 1)]
    for model in (out / "checkpoints").glob("model_*_steps.zip"):
        stats = model.with_name(model.name.replace("model_", "model_vecnormalize_", 1))
        candidates.append((model, stats.with_suffix(".pkl"), 0))
    for model, stats, preferred in candidates:
        steps = saved_steps(model) if model.exists() else None
        if steps is not None and (stats.exists() or not normalized):
            found.append((steps, preferred, model, stats))
    if not found:
        return None
    steps, _, model, stats = max(found, key=lambda f: (f[0], f[1]))
    return steps, model, stats


class _Terminated(KeyboardInterrupt):
    """SIGTERM (a scheduler's timeout, ``kill``), raised where Ctrl-C's KeyboardInterrupt is."""


def _raise_terminated(signum, frame):
    raise _Terminated("SIGTERM")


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
    vec_env: str | None = None,
    solve_every: int = 0,
    solve_episodes: int = 20,
    stop_on_solve: bool = False,
    keep_best: bool = False,
    torch_threads: int | None = 1,
    progress_every: float = 30.0,
) -> dict:
    """Train (or resume) one run; returns the run record written to ``run.json``.  A non-empty ``out``
    needs ``resume`` (continue it) or ``overwrite`` (delete it first).  ``gym_packages``: modules to
    import first (they register ``env_id``); the record keeps them for ``training.evaluate``.
    ``vec_env``: ``"native"`` (default where the task is a ``MechEnv``) or ``"dummy"``.
    ``solve_every`` > 0: the time to solve (:class:`training.solve.SolveClock`, ``solve_episodes``
    held-out episodes every ``solve_every`` steps; ``stop_on_solve`` ends training there), in the
    record's ``solve``; ``keep_best`` also saves the model of the best of those evaluations as a
    run of its own in ``out/best`` (``training.evaluate`` takes it).  An unknown id or env argument raises :class:`EnvArgumentError` before
    anything is created.  ``torch_threads``: torch's threads for the process (None: torch's
    default, which on a shared machine spins more than it computes).  ``progress_bar`` with an
    output that is not a terminal: a line of progress every ``progress_every`` seconds instead."""
    import gymnasium as gym
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    import_packages(gym_packages)
    env_kwargs = env_kwargs or {}
    check_env(env_id, env_kwargs)
    if solve_every > 0 and classical_controller_of(gym.make(env_id, **env_kwargs)) is None:
        raise EnvArgumentError(
            f"--solve-every: {env_id} has no classical controller (mech_envs.controllers) whose "
            "success rate the clock would wait for"
        )
    if vec_env is None:
        vec_env = "native" if native_available(env_id) else "dummy"
    elif vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {vec_env!r}")
    hp = hyperparams.load(algo, env_id, conf_file)
    timesteps = int(timesteps if timesteps is not None else hp.get("n_timesteps", 100_000))
    n_envs = int(n_envs if n_envs is not None else hp.get("n_envs", 1))
    out = pathlib.Path(out or default_run_dir(env_id, algo, seed))
    prepare_run_dir(out, resume, overwrite)
    record_path = out / "run.json"
    previous = json.loads(record_path.read_text()) if resume and record_path.exists() else {}

    # a resumed run logs its episodes beside the earlier ones, a killed segment's (no run.json entry) too
    segment = max(len(previous.get("segments", [])), len(list((out / "monitor").glob("segment*"))))
    venv = make_env(
        env_id,
        n_envs,
        seed + 1000 * segment,
        env_kwargs,
        out / "monitor" / f"segment{segment}",
        vec_env,
    )
    norm = hyperparams.normalize_kwargs(hp)
    cls = algo_class(algo)
    segments = list(previous.get("segments", []))
    if resume:
        saved = latest_saved(out, norm is not None)
        if saved is None:
            venv.close()
            raise FileNotFoundError(f"--resume: no model.zip or checkpoint in {out}")
        steps, model_path, stats_path = saved
        if norm is not None:
            venv = VecNormalize.load(str(stats_path), venv)
        model = cls.load(model_path, env=venv, tensorboard_log=str(out / "tb"))
        done = segments[-1]["steps"] if segments else 0
        if steps > done or not segments:  # a segment killed after its checkpoint: on the record
            progress = out / "checkpoints" / "progress.json"
            progress = json.loads(progress.read_text()) if progress.exists() else {}
            wall = progress.get("wall_s", 0.0) if progress.get("steps") == steps else 0.0
            previous_wall = sum(s["wall_s"] for s in segments)
            segments.append(
                {
                    "steps": steps,
                    "wall_s": round(max(0.0, wall - previous_wall), 1),
                    "interrupted": True,
                    "killed": True,
                }
            )
        print(f"resuming {out} from {model_path.relative_to(out)} at {steps:,} steps")
    else:
        model = new_model(cls, hp, venv, seed, tensorboard_log=str(out / "tb"), verbose=verbose)

    remaining = planned_steps(model, timesteps - model.num_timesteps)
    if progress_bar and remaining != timesteps - model.num_timesteps:
        print(
            f"training {remaining:,} steps: the {max(0, timesteps - model.num_timesteps):,} left of "
            f"--timesteps {timesteps:,}, rounded up to whole {rollout_text(model)}"
        )
    callbacks = [
        Checkpoints(
            out / "checkpoints",
            checkpoint_every,
            n_envs,
            wall_before=sum(s["wall_s"] for s in segments),
        )
    ]
    clock = None
    if solve_every > 0:
        clock = SolveClock(
            env_id,
            solve_every,
            solve_episodes,
            env_kwargs,
            stop=stop_on_solve,
            vec_env=vec_env,
            keep_best=out / "best" if keep_best else None,
        )
        callbacks.append(clock)
    # the entry's own (rl-zoo3's callback key), after the clock: a callback that trains before the
    # first rollout (training.imitation) is then on the clock
    callbacks += hyperparams.callbacks(hp)
    bar = progress_bar and sys.stdout.isatty()
    if progress_bar and not bar:
        callbacks.append(TextProgress(model.num_timesteps + remaining, progress_every))
    # SIGTERM saves as Ctrl-C does; a handler can only be set from the main thread (not in a
    # Ray worker's thread, which its own runtime stops)
    main_thread = threading.current_thread() is threading.main_thread()
    on_sigterm = signal.signal(signal.SIGTERM, _raise_terminated) if main_thread else None
    start, interrupted = time.time(), None
    try:
        model.learn(
            remaining,
            callback=callbacks,
            progress_bar=bar,
            reset_num_timesteps=not resume,
            tb_log_name="run",
        )
    except KeyboardInterrupt as error:  # fall through: save what was learned
        interrupted = "SIGTERM" if isinstance(error, _Terminated) else "SIGINT"
    finally:
        if main_thread:  # a second SIGTERM must not cut the save short
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if norm is not None:  # the statistics first: a model.zip is never newer than them
            _atomic(model.get_env().save, out / "vecnormalize.pkl")
        _atomic(model.save, out / "model.zip")
        solve_wall = clock.eval_wall if clock is not None else 0.0
        wall = time.time() - start - solve_wall
        record = {
            "env": env_id,
            "algo": algo,
            "seed": seed,
            "n_envs": n_envs,
            "vec_env": vec_env,
            "env_kwargs": env_kwargs,
            "target_timesteps": timesteps,
            "gym_packages": list(gym_packages),
            "timesteps": int(model.num_timesteps),
            "normalize": norm is not None,
            "hyperparams": {k: v for k, v in hp.items()},
            "commit": commit(),
            "segments": segments
            + [
                {
                    "steps": int(model.num_timesteps),
                    "wall_s": round(wall, 1),
                    "interrupted": interrupted is not None,
                }
            ],
        }
        record["wall_s"] = round(sum(s["wall_s"] for s in record["segments"]), 1)
        if clock is not None:  # wall_s leaves the solve evaluations' own time out
            record["solve"] = {**clock.record(), "eval_wall_s": round(solve_wall, 1)}
        record_path.write_text(json.dumps(record, indent=2, default=str))
        if clock is not None and clock.best is not None:  # the best model, as a run to evaluate
            best = {**record, "timesteps": clock.best["steps"], "best_of": str(out)}
            (out / "best" / "run.json").write_text(json.dumps(best, indent=2, default=str))
        venv.close()
        if main_thread:
            signal.signal(signal.SIGTERM, on_sigterm)
    if interrupted:
        print(
            f"interrupted ({interrupted}) at {model.num_timesteps} steps: saved {out}/model.zip; "
            "continue with --resume"
        )
    return record


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="mech_envs/IntermediateAxis-v0")
    parser.add_argument("--algo", choices=hyperparams.ALGOS, default="ppo")
    parser.add_argument(
        "--timesteps",
        type=positive_int,
        default=None,
        help="total steps, 1e6 or 1_000_000 (default: n_timesteps of the YAML entry)",
    )
    parser.add_argument("--seed", type=nonnegative_int, default=0)
    parser.add_argument("--n-envs", type=positive_int, default=None)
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
        "--resume",
        action="store_true",
        help="continue the run in --out from its newest save (model.zip or checkpoint, after a kill)",
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="delete the run in --out, if any, and start over"
    )
    parser.add_argument(
        "--checkpoint-every",
        type=positive_int,
        default=50_000,
        metavar="STEPS",
        help="save model, VecNormalize statistics and steps in OUT/checkpoints this often "
        "(default 50000): what a killed run resumes from",
    )
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--progress-every",
        type=positive_float,
        default=30.0,
        metavar="SECONDS",
        help="when the output is not a terminal: a line of progress this often (default 30)",
    )
    parser.add_argument(
        "--torch-threads",
        type=positive_int,
        default=1,
        help="torch's threads (default 1: more threads on a shared machine spin rather than compute)",
    )
    parser.add_argument(
        "--gym-packages",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules to import first: they register the ids (as rl-zoo3's --gym-packages)",
    )
    parser.add_argument(
        "--vec-env",
        choices=VEC_ENVS,
        default=None,
        help="native: mech_envs.make_sb3_vec_env (the default for MechEnv tasks); dummy: DummyVecEnv of gym.make",
    )
    parser.add_argument(
        "--solve-every",
        type=nonnegative_int,
        default=0,
        metavar="STEPS",
        help="evaluate on held-out seeds every STEPS steps; record the wall time until the success "
        "rate first reaches the classical controller's (0: off)",
    )
    parser.add_argument("--solve-episodes", type=positive_int, default=20)
    parser.add_argument(
        "--stop-on-solve", action="store_true", help="end training at the first solving evaluation"
    )
    parser.add_argument(
        "--keep-best",
        action="store_true",
        help="with --solve-every: evaluate to the end, save the best evaluation's model in OUT/best",
    )
    return parser


def main(argv=None) -> None:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.resume and args.overwrite:
        parser.error("--resume continues a run, --overwrite deletes it: give one")
    try:
        env_kwargs = parse_env_kwargs(args.env_kwargs)
        record = train(
            args.env,
            args.algo,
            args.timesteps,
            args.seed,
            args.n_envs,
            env_kwargs,
            args.out,
            args.resume,
            not args.no_progress,
            args.checkpoint_every,
            args.conf_file,
            overwrite=args.overwrite,
            gym_packages=args.gym_packages,
            vec_env=args.vec_env,
            solve_every=args.solve_every,
            solve_episodes=args.solve_episodes,
            stop_on_solve=args.stop_on_solve,
            keep_best=args.keep_best,
            torch_threads=args.torch_threads,
            progress_every=args.progress_every,
        )
    except (FileExistsError, FileNotFoundError, ModuleNotFoundError, EnvArgumentError) as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")  # one line, no traceback
    print(
        f"{record['env']} {record['algo']} seed {record['seed']}: {record['timesteps']} steps in {record['wall_s']} s "
        f"-> {args.out or default_run_dir(args.env, args.algo, args.seed)}"
    )
    solve = record.get("solve")
    if solve is not None:
        print(solve_line(solve))


def solve_line(solve: dict) -> str:
    """The run's last line on its wall-to-solve clock (``run.json``'s ``solve``)."""
    solved, target = solve["solved"], solve["target_success_rate"]
    if target is None:  # stopped (Ctrl-C, SIGTERM) while the classical controller was measured
        return "not solved: the run stopped before the classical controller's success rate was measured"
    if solved:
        return (
            f"solved (success {solved['success_rate']:.0%} >= classical {target:.0%} "
            f"on {solve['episodes']} held-out episodes) after {solved['steps']} steps, {solved['wall_s']} s of training"
        )
    return f"not solved: the classical controller's success rate ({target:.0%}) was not reached"


if __name__ == "__main__":
    main()
