"""Train every task over several seeds and write the results table (RESULTS.md).

    python -m training.benchmark [--envs ID ...] [--algo ppo] [--seeds 0 1 2] [--timesteps N]
        [--solve-every STEPS] [--address ray://host:10001] [--num-cpus 2] [--update-readme]

Each (env, seed) job trains with ``training.train`` and evaluates the trained agent with
``training.evaluate`` (seeded episodes); one job per env evaluates the zero, random and classical
baselines on the same episodes (they do not depend on the training seed).  While it trains, each
job records its wall time to solve (``training.solve``): every ``--solve-every`` steps a
deterministic evaluation on held-out seeds, until its success rate first reaches the classical
controller's.  Jobs are dispatched through Ray, longest budget first: a local Ray by default, or the
cluster at ``--address`` — the same jobs either way.  Results go to ``runs/benchmark/results.json``
(the models' run folders beside it), ``benchmarks/results.json`` (the rows, kept in the repository:
``--merge`` reads them back) and ``RESULTS.md``; ``--update-readme`` copies the table into the README between its
``<!-- results -->`` markers.  Nothing in those files is typed by hand.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import time

import numpy as np

import mech_envs
from mech_envs import ladders
from training import hyperparams
from training.arguments import nonnegative_int, positive_int
from training.jobs import dispatch

README_START, README_END = "<!-- results:start -->", "<!-- results:end -->"
SOLVE_EVERY = 25_000


def run_job(
    env_id: str,
    algo: str,
    seed: int,
    timesteps: int | None,
    n_envs: int | None,
    episodes: int,
    out_root: str,
    solve_every: int = 0,
    solve_episodes: int = 20,
    keep_best: bool = True,
) -> dict:
    """Train one seed and evaluate it (runs in a Ray worker; one CPU, one torch thread: training.train
    pins it)."""
    import mech_envs  # noqa: F401  (registers the ids in the worker)
    from training.evaluate import evaluate_run
    from training.train import default_run_dir, train

    run_dir = pathlib.Path(out_root) / default_run_dir(env_id, algo, seed).name
    record = train(
        env_id,
        algo,
        timesteps,
        seed,
        n_envs,
        out=run_dir,
        progress_bar=False,
        overwrite=True,
        checkpoint_every=10**12,  # a benchmark run is not resumed: no checkpoints
        solve_every=solve_every,
        solve_episodes=solve_episodes,
        keep_best=keep_best and solve_every > 0,
    )
    best = run_dir / "best"
    evaluated = best if (best / "run.json").exists() else run_dir
    summary = evaluate_run(evaluated, None, episodes, baselines=(), video=False)
    solve = record.get("solve") or {}
    solved = solve.get("solved")
    return {
        "env": env_id,
        "algo": algo,
        "seed": seed,
        "timesteps": record["timesteps"],
        "wall_s": record["wall_s"],
        "solve_wall_s": solved["wall_s"] if solved else None,
        "solve_steps": solved["steps"] if solved else None,
        "solve_target": solve.get("target_success_rate"),
        "evaluated_steps": (solve.get("best") or {}).get("steps", record["timesteps"]),
        "commit": record["commit"],
        "results": summary["results"],
    }


def run_baselines(env_id: str, episodes: int, out_root: str) -> dict:
    """The zero, random and classical baselines of one env on the evaluation episodes (a Ray job)."""
    import mech_envs  # noqa: F401  (registers the ids in the worker)
    from training.evaluate import evaluate_run

    out = pathlib.Path(out_root) / f"baseline_{env_id.split('/')[-1]}"
    summary = evaluate_run(None, env_id, episodes, out=out, video=False)
    return {"env": env_id, "baselines": summary["results"]}


def solve_cell(rows: list[dict]) -> str:
    """Each seed's wall time to solve, in seed order ("not solved" where the run never matched
    the classical controller, "n/a" for a row recorded without the clock)."""
    cells = []
    for r in rows:
        if "solve_wall_s" not in r or r.get("solve_target") is None:
            cells.append("n/a")
        elif r["solve_wall_s"] is None:
            cells.append("not solved")
        else:
            cells.append(f"{r['solve_wall_s']:.1f}")
    return ", ".join(cells)


def figure_cell(rows: list[dict]) -> str:
    """A thrusting task's figure of merit, trained / classical: its Δv (km/s), or its final mass
    (kg) where it flies the spacecraft's mass; the trained seeds' medians averaged.  A dash for the
    others (or rows recorded before the figure was)."""
    for key, unit, digits in (("final_mass_kg", "kg", 1), ("delta_v_km_s", "km/s", 3)):
        trained = [r["results"]["trained"].get(key) for r in rows]
        classical = rows[0]["results"].get("classical", {}).get(key)
        if all(v is not None for v in trained):
            return (
                f"{np.mean(trained):.{digits}f} / "
                + ("–" if classical is None else f"{classical:.{digits}f}")
                + f" {unit}"
            )
    return "–"


def table(results: list[dict]) -> str:
    """The Markdown results table: one row per env and algorithm, seeds aggregated."""
    lines = [
        "| env | algo | budget (steps) | seeds | trained return | success | classical return | success | zero return | random return | Δv or final mass, trained / classical | wall per seed (s) | wall to solve per seed (s) | commit |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for env_id, algo in dict.fromkeys((r["env"], r["algo"]) for r in results):
        rows = sorted(
            (r for r in results if (r["env"], r["algo"]) == (env_id, algo)), key=lambda r: r["seed"]
        )

        def stat(policy, key, rows=rows):
            return np.array([r["results"][policy][key] for r in rows])

        trained = stat("trained", "return_mean")
        lines.append(
            f"| {env_id} | {algo.upper()} | {rows[0]['timesteps']} | {len(rows)} | {trained.mean():.2f} ± {trained.std():.2f} | "
            f"{stat('trained', 'success_rate').mean():.0%} | {stat('classical', 'return_mean').mean():.2f} | {stat('classical', 'success_rate').mean():.0%} | "
            f"{stat('zero', 'return_mean').mean():.2f} | {stat('random', 'return_mean').mean():.2f} | {figure_cell(rows)} | {np.mean([r['wall_s'] for r in rows]):.0f} | "
            f"{solve_cell(rows)} | {', '.join(sorted({r['commit'] for r in rows}))} |"
        )
    return "\n".join(lines)


def write_results(
    results: list[dict],
    path: pathlib.Path,
    episodes: int,
    solve: dict | None = None,
    run: str | None = None,
) -> str:
    """RESULTS.md from the rows; ``solve``: the clock's settings (``every``, ``episodes``);
    ``run``: a line on the whole benchmark run (jobs, wall time, CPUs, load)."""
    from training.evaluate import EVAL_SEED
    from training.solve import SOLVE_SEED

    commits = sorted({r["commit"] for r in results})
    solve = solve or {}
    lines = [
        "# Results",
        "",
        "Generated by `python -m training.benchmark`; do not edit by hand.",
        "",
        f"Machine: {platform.machine()}, {platform.system()}, Python {platform.python_version()}; commit {', '.join(commits)}.",
        f"Returns: mean ± std over seeds of each seed's mean over {episodes} evaluation episodes (seeds {EVAL_SEED}+).",
        "Success: the task's `info['is_success']` at the episode's end (defined in each env's docstring).",
        "Trained: the model of the best held-out evaluation (highest success, then return, on the"
        " wall-to-solve seeds below; never the evaluation seeds), as SB3's EvalCallback keeps it,"
        " where the rows were run so (`evaluated_steps` in results.json); otherwise the final model.",
        "Δv: a thrusting task's Δv in km/s (`info['delta_v']`, `mech_envs.envs.gravitation_common.delta_v_km_s`),"
        " the median over the evaluation episodes (trained: the mean of the seeds' medians);"
        " final mass: the spacecraft's mass at arrival in kg (`info['mass_kg']`), the same statistics"
        " (KeplerRendezvous-v0: Zavoli & Federici's indirect optimum 599.97 kg, their PPO 600.23 kg).",
        "Wall per seed: training wall time of the whole budget (the wall-to-solve evaluations' own time left out).",
        "Wall to solve: training wall time until a deterministic evaluation"
        + (
            f" every {solve['every']} steps on {solve['episodes']} held-out episodes"
            if solve
            else " on held-out episodes"
        )
        + f" (seeds {SOLVE_SEED}+) first reached the classical controller's success rate on them (`training.solve`).",
    ]
    if run:
        lines.append(run)
    from training.protocol import kept_section

    protocol = kept_section(path)  # the ladders' protocol writes its own section: kept
    text = "\n".join([*lines, "", table(results), ""])
    path.write_text(text + (f"\n{protocol}\n" if protocol else ""))
    return text


def update_readme(readme: pathlib.Path, results_md: str) -> None:
    text = readme.read_text()
    if README_START not in text or README_END not in text:
        raise ValueError(f"{readme} has no {README_START} ... {README_END} markers")
    head, rest = text.split(README_START, 1)
    _, tail = rest.split(README_END, 1)
    body = results_md.split("\n", 2)[2].strip()  # drop the "# Results" heading
    readme.write_text(f"{head}{README_START}\n{body}\n{README_END}{tail}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--envs", nargs="*", default=list(mech_envs.ENV_IDS))
    parser.add_argument("--algo", default="ppo", choices=hyperparams.ALGOS)
    parser.add_argument(
        "--seeds",
        nargs="*",
        type=nonnegative_int,
        default=None,
        help="default: 0 1 2 (--protocol: 0-4)",
    )
    parser.add_argument(
        "--timesteps",
        type=positive_int,
        default=None,
        help="override every env's budget from the YAML",
    )
    parser.add_argument(
        "--n-envs",
        type=positive_int,
        default=None,
        help="override every env's n_envs from the YAML",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=None,
        help="evaluation episodes (default: 20; --protocol: 50)",
    )
    parser.add_argument(
        "--solve-every",
        type=nonnegative_int,
        default=SOLVE_EVERY,
        metavar="STEPS",
        help="steps between the wall-to-solve evaluations (0: no clock)",
    )
    parser.add_argument(
        "--solve-episodes",
        type=positive_int,
        default=20,
        help="held-out episodes of each such evaluation",
    )
    parser.add_argument(
        "--final-model",
        action="store_true",
        help="evaluate the model at the end of the budget (default: the best of the held-out evaluations)",
    )
    parser.add_argument(
        "--address", default=None, help="Ray cluster address (default: start a local Ray)"
    )
    parser.add_argument(
        "--num-cpus", type=positive_int, default=None, help="CPUs of the local Ray (default: all)"
    )
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/benchmark"))
    parser.add_argument("--results", type=pathlib.Path, default=pathlib.Path("RESULTS.md"))
    parser.add_argument(
        "--record",
        type=pathlib.Path,
        default=None,
        help="the rows behind RESULTS.md, kept in the repository (--merge reads them back; default:"
        " benchmarks/results.json, --protocol: benchmarks/protocol.json)",
    )
    parser.add_argument("--update-readme", action="store_true")
    parser.add_argument(
        "--merge",
        action="store_true",
        help="keep the rows of results.json for envs not run now (re-run one env after a change)",
    )
    parser.add_argument(
        "--protocol",
        action="store_true",
        help="the ladders' protocol (training.protocol): every rung, fixed budget, the test split",
    )
    parser.add_argument(
        "--tasks", nargs="*", default=None, help="--protocol: the ladders to run (default: all)"
    )
    parser.add_argument(
        "--rungs",
        nargs="*",
        default=None,
        help="--protocol: only these ids of those ladders (default: every rung)",
    )
    parser.add_argument(
        "--budget",
        type=positive_int,
        default=None,
        help="--protocol: steps per run (default: training.protocol.BUDGETS[algo])",
    )
    args = parser.parse_args(argv)
    if args.protocol:
        from training.protocol import run_protocol

        if args.out == pathlib.Path("runs/benchmark"):
            args.out = pathlib.Path("runs/protocol")
        args.record = args.record or pathlib.Path("benchmarks/protocol.json")
        args.episodes = args.episodes or ladders.EPISODES
        return run_protocol(args)
    args.seeds = [0, 1, 2] if args.seeds is None else args.seeds
    args.record = args.record or pathlib.Path("benchmarks/results.json")
    args.episodes = args.episodes or 20

    budgets = {}
    for env_id in args.envs:  # fail now, not in a worker, on a missing entry
        hp = hyperparams.load(args.algo, env_id)
        budgets[env_id] = args.timesteps or float(hp.get("n_timesteps", 100_000))
    out_root = str(args.out.resolve())
    train_jobs = [
        (
            run_job,
            env_id,
            args.algo,
            seed,
            args.timesteps,
            args.n_envs,
            args.episodes,
            out_root,
            args.solve_every,
            args.solve_episodes,
            not args.final_model,
        )
        for env_id in args.envs
        for seed in args.seeds
    ]
    train_jobs.sort(key=lambda job: -budgets[job[1]])  # the longest first: two CPUs finish together
    jobs = train_jobs + [(run_baselines, env_id, args.episodes, out_root) for env_id in args.envs]
    start, load = time.time(), os.getloadavg()
    finished = dispatch(jobs, args.address, args.num_cpus)
    wall, load_end = time.time() - start, os.getloadavg()
    baselines = {r["env"]: r["baselines"] for r in finished if "baselines" in r}
    results = [r for r in finished if "baselines" not in r]
    for r in results:
        r["results"] = {**r["results"], **baselines[r["env"]]}
        r["solve_every"], r["solve_episodes"] = args.solve_every, args.solve_episodes
    kept = []
    if args.merge and args.record.exists():
        ran = {(env_id, args.algo) for env_id in args.envs}
        kept = [r for r in json.loads(args.record.read_text()) if (r["env"], r["algo"]) not in ran]
        results += kept
    order = {env_id: i for i, env_id in enumerate(mech_envs.ENV_IDS)}
    algos = {algo: i for i, algo in enumerate(hyperparams.ALGOS)}
    results.sort(key=lambda r: (order.get(r["env"], len(order)), algos[r["algo"]], r["seed"]))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    args.record.parent.mkdir(parents=True, exist_ok=True)
    args.record.write_text(json.dumps(results, indent=2) + "\n")
    cpus = args.num_cpus or os.cpu_count()
    run = (
        f"This run: {len(args.envs)} envs x {len(args.seeds)} seeds ({len(jobs)} Ray jobs) in {wall:.0f} s wall"
        + ("" if args.address else f" on {cpus} local CPUs")
        + f", load average {load[0]:.2f} at the start and {load_end[0]:.2f} at the end."
        + (
            f" The rows of {len({(r['env'], r['algo']) for r in kept})} other env and algorithm"
            " pair(s) are kept from earlier runs (--merge; their commit column says which)."
            if kept
            else ""
        )
    )
    solve = (
        {"every": args.solve_every, "episodes": args.solve_episodes} if args.solve_every else None
    )
    text = write_results(results, args.results, args.episodes, solve, run)
    if args.update_readme:
        update_readme(pathlib.Path("README.md"), text)
    print(text)
    print(f"{len(jobs)} jobs in {wall:.0f} s")


if __name__ == "__main__":
    main()
