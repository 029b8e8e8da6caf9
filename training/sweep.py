"""Hyperparameter sweep with Optuna (as rl-zoo3 does), its trials dispatched through Ray.

    python -m training.sweep --env mech_envs/NutationDamping-v0 --algo ppo --trials 16 --timesteps 50000
        [--parallel 2] [--address ray://host:10001] [--enqueue '{"gradient_steps": 4}']

Optuna's ask/tell interface proposes ``--parallel`` trials at a time (``--enqueue`` fixes the first
ones, e.g. a candidate you already believe in); each trial trains with ``training.train`` on its
sampled hyperparameters (the env's YAML entry overridden) and is scored by the mean return of
deterministic episodes on the selection seeds (``training.solve.SOLVE_SEED``, ``SOLVE_SEED + 1``,
…: never trained on, and apart from the evaluation seeds of RESULTS.md, which no choice may see).
The best trial (the highest success rate, then return) is written as an rl-zoo3 YAML entry to
``runs/sweep/<Env>_<algo>.yml``, ready to paste into ``training/hyperparams/<algo>.yml``; every
trial (its success rate and training wall time too) goes to ``<Env>_<algo>_trials.json``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import tempfile
import time

import yaml

from training import hyperparams
from training.arguments import nonnegative_int, positive_int

#: the off-policy networks searched (the actor's and the critics'): an update of the small one costs
#: 6.8 ms for SAC here against 16.4 ms (TD3: 3.4 against 10.3; batch 256, one torch thread)
NET_ARCHS = {"small": "dict(net_arch=[64, 64])", "medium": "dict(net_arch=[256, 256])"}


def sample(trial, algo: str) -> dict:
    """The search space (rl-zoo3's, trimmed to what matters on these small tasks)."""
    if algo == "ppo":
        n_steps = trial.suggest_categorical("n_steps", [64, 128, 256, 512])
        return {
            "n_steps": n_steps,
            "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256]),
            "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
            "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99, 0.995]),
            "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98]),
            "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
            "ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        }
    # SAC and TD3: the entries' 32 native envs, and how many updates a step of them buys (the replay
    # ratio: 1, 2 or 4 updates per 32 transitions), which sets both learning and wall time
    params = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [128, 256, 512]),
        "gamma": trial.suggest_categorical("gamma", [0.98, 0.99, 0.995, 0.999]),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
        "gradient_steps": trial.suggest_categorical("gradient_steps", [1, 2, 4]),
        "policy_kwargs": NET_ARCHS[trial.suggest_categorical("net_arch", list(NET_ARCHS))],
    }
    if algo == "td3":
        params["noise_std"] = trial.suggest_categorical("noise_std", [0.05, 0.1, 0.2, 0.3])
    return params


def run_trial(
    env_id: str, algo: str, overrides: dict, timesteps: int, seed: int, episodes: int
) -> dict:
    """Train with the YAML entry plus ``overrides`` (a Ray task); the mean return and success rate of
    ``episodes`` deterministic episodes on the selection seeds, and the training's wall time."""
    import mech_envs  # noqa: F401  (registers the ids in the worker)
    from training.evaluate import trained_batch_policy
    from training.solve import SOLVE_SEED, play_batch
    from training.train import train  # which pins torch to one thread

    with tempfile.TemporaryDirectory() as tmp:
        conf = pathlib.Path(tmp) / f"{algo}.yml"
        conf.write_text(yaml.safe_dump({env_id: {**hyperparams.load(algo, env_id), **overrides}}))
        out = pathlib.Path(tmp) / "run"
        start = time.perf_counter()
        train(
            env_id,
            algo,
            timesteps,
            seed,
            out=out,
            progress_bar=False,
            conf_file=conf,
            checkpoint_every=10**9,
        )
        wall_s = time.perf_counter() - start
        act, _ = trained_batch_policy(out)
        scores = play_batch(env_id, act, episodes, SOLVE_SEED)
    return {
        "return_mean": scores["return_mean"],
        "success_rate": scores["success_rate"],
        "wall_s": round(wall_s, 1),
    }


def sweep(
    env_id: str,
    algo: str,
    trials: int,
    timesteps: int,
    parallel: int,
    episodes: int = 5,
    seed: int = 0,
    address: str | None = None,
    num_cpus: int | None = None,
    enqueued: tuple[dict, ...] = (),
    trials_file: pathlib.Path | None = None,
) -> tuple[dict, list[dict]]:
    """``trials`` trials, ``parallel`` at a time; ``enqueued``: the first trials' parameters, by
    Optuna's names (``net_arch``: a key of :data:`NET_ARCHS`); ``trials_file``: every trial so far,
    rewritten after each batch (a sweep cut short keeps what it ran)."""
    import optuna

    from training.jobs import start_ray

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=seed))
    for params in enqueued:
        study.enqueue_trial(params)
    ray = start_ray(address, num_cpus)
    records = []
    try:
        remote = ray.remote(num_cpus=1)(run_trial)
        done = 0
        while done < trials:
            batch = [study.ask() for _ in range(min(parallel, trials - done))]
            params = [sample(t, algo) for t in batch]
            scores = ray.get(
                [remote.remote(env_id, algo, p, timesteps, seed, episodes) for p in params]
            )
            for trial, p, score in zip(batch, params, scores):
                study.tell(trial, score["return_mean"])
                records.append({"trial": trial.number, "params": p, **score})
                print(
                    f"trial {trial.number:3d}: return {score['return_mean']:9.3f}, success"
                    f" {score['success_rate']:4.0%}, {score['wall_s']:6.1f} s  {p}",
                    flush=True,
                )
            done += len(batch)
            if trials_file is not None:
                trials_file.write_text(json.dumps(records, indent=2))
    finally:
        ray.shutdown()
    # the entry's figures are success first (what RESULTS.md compares with the classical
    # controller), then return; Optuna's objective is the return, which tells failures apart too
    best = max(records, key=lambda r: (r["success_rate"], r["return_mean"]))
    return best, records


def json_object(text: str) -> dict:
    """An argparse type: a JSON object (``--enqueue``)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not JSON ({error}): {text!r}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"not a JSON object: {text!r}")
    return value


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", default="mech_envs/NutationDamping-v0")
    parser.add_argument("--algo", choices=hyperparams.ALGOS, default="ppo")
    parser.add_argument("--trials", type=positive_int, default=16)
    parser.add_argument("--timesteps", type=positive_int, default=50_000)
    parser.add_argument("--parallel", type=positive_int, default=2)
    parser.add_argument(
        "--episodes", type=positive_int, default=20, help="selection-seed episodes per trial"
    )
    parser.add_argument(
        "--enqueue",
        type=json_object,
        action="append",
        default=[],
        help="a first trial's parameters as JSON, by Optuna's names (repeatable)",
    )
    parser.add_argument("--seed", type=nonnegative_int, default=0)
    parser.add_argument("--address", default=None)
    parser.add_argument("--num-cpus", type=positive_int, default=None)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/sweep"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = f"{args.env.split('/')[-1]}_{args.algo}"
    best, records = sweep(
        args.env,
        args.algo,
        args.trials,
        args.timesteps,
        args.parallel,
        args.episodes,
        args.seed,
        args.address,
        args.num_cpus,
        tuple(args.enqueue),
        args.out / f"{stem}_trials.json",
    )
    entry = {
        args.env: {
            **hyperparams.load(args.algo, args.env),
            **best["params"],
            "n_timesteps": float(args.timesteps),
        }
    }
    (args.out / f"{stem}.yml").write_text(
        f"# best of {len(records)} trials on {args.episodes} selection-seed episodes: mean return"
        f" {best['return_mean']:.3f}, success {best['success_rate']:.0%}, {best['wall_s']} s\n"
        + yaml.safe_dump(entry)
    )
    print(
        f"best trial {best['trial']}: return {best['return_mean']:.3f} -> {args.out / (stem + '.yml')}"
    )


if __name__ == "__main__":
    main()
