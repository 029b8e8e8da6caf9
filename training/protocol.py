"""The benchmark protocol over the ladders: fixed budgets, several seeds, the test split only.

    python -m training.benchmark --protocol [--tasks IntermediateAxis ...] [--rungs ID ...]
        [--algo ppo] [--budget 1e6] [--seeds 0 1 2 3 4] [--episodes 50] [--address ray://host:10001]

Every rung of every ladder (:data:`mech_envs.LADDERS`) trains ``--algo`` with the project's entry
of the rung's task (training/hyperparams/<algo>.yml) for exactly ``--budget`` steps per seed on the
*train* split, and the final model (no selection at all: nothing sees the evaluation episodes before
the end) is evaluated on ``--episodes`` seeded episodes of the *test* split (physics disjoint from
training's, mech_envs.ladders) and, for the generalisation gap, of the train split.  Each rung's
zero action and reference (the classical controller told the episode's physics) run the same
seeded episodes, and every return is normalised between them (``mech_envs.ladders.score``).

The aggregates are Agarwal et al. (2021)'s, computed by their library ``rliable``: the interquartile
mean (IQM) of the runs' scores with 95 % stratified-bootstrap confidence intervals, per rung and per
rung level across the tasks, and performance profiles (the fraction of runs above each score).
Results go to ``<out>/protocol.json`` and to the record kept in the repository,
benchmarks/protocol.json (budgets, seeds, commits, wall time per job; ``--merge`` reads the record
back and keeps the runs of the rungs and algorithms not run now), RESULTS.md between its protocol
markers, the figure to docs/_static/protocol.png; nothing is typed by hand
(``python -m training.protocol --report benchmarks/protocol.json`` writes both again from the record).  Jobs are Ray
jobs (one CPU, one torch thread each), the longest first; ``--address`` sends them to a cluster.
"""

from __future__ import annotations

import json
import os
import pathlib
import platform
import time

import numpy as np

import mech_envs
from mech_envs import ladders

START, END = "<!-- protocol:start -->", "<!-- protocol:end -->"
#: steps per run of each algorithm (an off-policy step costs far more on CPU: see the note written
#: with the results)
BUDGETS = {"ppo": 1_000_000, "sac": 200_000, "td3": 200_000}
SEEDS = (0, 1, 2, 3, 4)
REPS = 2000  # bootstrap resamples
#: the rung levels' names, as the ids end: level 0 is every task's -v0
LEVEL_NAMES = ["-v0", *(f"-{rung}-v0" for rung in mech_envs.RUNGS)]


def train_rung(
    env_id: str, algo: str, seed: int, budget: int, episodes: int, out_root: str
) -> dict:
    """Train one seed on the train split for ``budget`` steps and evaluate its final model on both
    splits (a Ray job: one CPU, one torch thread, as ``training.train`` pins it)."""
    import gymnasium as gym

    import mech_envs  # noqa: F401  (registers the ids in the worker)
    from training.evaluate import trained_batch_policy
    from training.train import train

    run_dir = pathlib.Path(out_root) / algo / env_id.split("/")[1] / f"seed{seed}"
    record = train(
        env_id,
        algo,
        budget,
        seed,
        out=run_dir,
        progress_bar=False,
        overwrite=True,
        checkpoint_every=10**12,  # not resumed: no checkpoints
    )
    policy, _ = trained_batch_policy(run_dir)
    splits = {}
    for split in ("test", "train"):
        envs = gym.make_vec(env_id, num_envs=episodes, split=split)
        try:
            splits[split] = ladders.run_episodes(envs, policy, ladders.EVALUATION_SEED)
        finally:
            envs.close()
    return {
        "env": env_id,
        "algo": algo,
        "seed": seed,
        "budget": budget,
        "timesteps": record["timesteps"],
        "wall_s": record["wall_s"],
        "commit": record["commit"],
        **splits,
    }


def reference_rung(env_id: str, episodes: int) -> dict:
    """Zero action's and the reference's episodes of one rung on both splits (a Ray job)."""
    import mech_envs  # noqa: F401

    started = time.time()
    out = {
        split: ladders.references(env_id, split, episodes, ladders.EVALUATION_SEED)
        for split in ("test", "train")
    }
    return {"env": env_id, "reference": True, "wall_s": time.time() - started, **out}


# ----- aggregates ----------------------------------------------------------------------------------
def run_scores(run: dict, reference: dict, split: str = "test") -> float:
    """One run's score on ``split``: its mean return normalised between the rung's zero action and
    reference means on the same episodes."""
    anchors = reference[split]
    return float(
        np.mean(
            ladders.score(
                run[split]["returns"],
                np.mean(anchors["zero"]["returns"]),
                np.mean(anchors["reference"]["returns"]),
            )
        )
    )


def iqm_with_interval(scores: np.ndarray, seed: int = 0) -> tuple[float, float, float]:
    """rliable's IQM of a (runs, tasks) score matrix and its 95 % stratified-bootstrap interval."""
    from rliable import library as rly
    from rliable import metrics

    np.random.seed(seed)  # rliable's bootstrap draws from numpy's global generator
    point, interval = rly.get_interval_estimates(
        {"x": np.asarray(scores, dtype=np.float64)},
        lambda s: np.array([metrics.aggregate_iqm(s)]),
        reps=REPS,
    )
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def series_of(runs: list[dict]) -> dict[tuple[str, int], str]:
    """(algorithm, budget) -> the name its runs aggregate under: the algorithm's own name at its
    primary budget (:data:`BUDGETS`; the smallest it ran for an algorithm not named there), else
    the name with the budget (``ppo@10M``): a budget is another benchmark, never averaged in."""
    budgets: dict[str, set] = {}
    for r in runs:
        budgets.setdefault(r["algo"], set()).add(r["budget"])
    names = {}
    for algo, ran in budgets.items():
        primary = BUDGETS.get(algo, min(ran))
        for budget in ran:
            names[algo, budget] = algo if budget == primary else f"{algo}@{budget_name(budget)}"
    if len(set(names.values())) < len(names):
        raise ValueError(f"two budgets share a name: {sorted(names)}")
    return names


def budget_name(steps: int) -> str:
    """``10M``, ``200k``: a budget as the tables name it."""
    return f"{steps / 1e6:g}M" if steps >= 1_000_000 else f"{steps / 1e3:g}k"


def aggregate(results: list[dict]) -> dict:
    """Per series (an algorithm at a budget: :func:`series_of`): per rung (scores of its seeds on
    both splits, IQM and CI on test, success), per rung level across the tasks it ran (IQM and CI
    of the (seeds, tasks) matrix), and, where several algorithms ran at their primary budgets, the
    same over the rungs every one of them ran (``shared_levels``; empty for the other budgets)."""
    references = {r["env"]: r for r in results if r.get("reference")}
    runs = [r for r in results if not r.get("reference")]
    names = series_of(runs)
    out = {}
    for (algo, budget), name in sorted(names.items(), key=lambda kv: kv[1]):
        ours = [r for r in runs if r["algo"] == algo and r["budget"] == budget]
        rungs = {}
        for env_id in dict.fromkeys(r["env"] for r in ours):
            mine = sorted((r for r in ours if r["env"] == env_id), key=lambda r: r["seed"])
            reference = references[env_id]
            test = np.array([run_scores(r, reference, "test") for r in mine])
            train = np.array([run_scores(r, reference, "train") for r in mine])
            iqm, low, high = iqm_with_interval(test[:, None])
            rungs[env_id] = {
                "seeds": [r["seed"] for r in mine],
                "budget": budget,
                "test_scores": test.tolist(),
                "train_scores": train.tolist(),
                "iqm": iqm,
                "ci": [low, high],
                "success": float(np.mean([np.mean(r["test"]["success"]) for r in mine])),
                "reference_success": float(np.mean(reference["test"]["reference"]["success"])),
                "reference_return": float(np.mean(reference["test"]["reference"]["returns"])),
                "zero_return": float(np.mean(reference["test"]["zero"]["returns"])),
                "wall_s": float(np.mean([r["wall_s"] for r in mine])),
            }
        out[name] = {
            "algo": algo,
            "budget": budget,
            "primary": name == algo,
            "rungs": rungs,
            "levels": levels_of(rungs, set(rungs)),
        }
    # algorithms compare on the rungs they all ran: another task set is another benchmark
    primary = [v for v in out.values() if v["primary"]]
    shared = set.intersection(*(set(v["rungs"]) for v in primary)) if primary else set()
    for result in out.values():
        result["shared_rungs"] = sorted(shared)
        several = result["primary"] and len(primary) > 1
        result["shared_levels"] = levels_of(result["rungs"], shared) if several else {}
    return out


def rung_at(task: str, level: int) -> str | None:
    """The id of ``task``'s rung at ``level`` (an index into :data:`LEVEL_NAMES`: the rung's name,
    not its place on the ladder), or None where the task has no such rung."""
    env_id = mech_envs.LADDERS[task][0].replace("-v0", LEVEL_NAMES[level])
    return env_id if env_id in mech_envs.LADDERS[task] else None


def levels_of(rungs: dict, allowed: set) -> dict:
    """Per rung level, the IQM and CI of the (seeds, tasks) matrix of the ``allowed`` rungs."""
    levels = {}
    for level in range(len(LEVEL_NAMES)):
        columns = [
            rungs[env_id]["test_scores"]
            for task in mech_envs.LADDERS
            if (env_id := rung_at(task, level)) in allowed
        ]
        if columns and len({len(c) for c in columns}) == 1:
            matrix = np.array(columns).T  # (seeds, tasks)
            iqm, low, high = iqm_with_interval(matrix)
            levels[level] = {"tasks": len(columns), "iqm": iqm, "ci": [low, high]}
    return levels


# ----- the report ----------------------------------------------------------------------------------
def plot(summary: dict, path: pathlib.Path) -> None:
    """Score against rung level per algorithm (IQM, 95 % CI) beside each algorithm's performance
    profile over every run (rliable's), both on the rungs every algorithm ran."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    summary = {name: v for name, v in summary.items() if v["primary"]}  # other budgets: the table
    several = len(summary) > 1
    shared = set(next(iter(summary.values()))["shared_rungs"])
    for algo, result in summary.items():
        levels = sorted(result["shared_levels" if several else "levels"].items())
        if levels:
            x = [int(level) for level, _ in levels]
            iqm = np.array([v["iqm"] for _, v in levels])
            ci = np.array([v["ci"] for _, v in levels]).T
            counts = [str(v["tasks"]) for _, v in levels]
            tasks = counts[0] if len(set(counts)) == 1 else "/".join(counts)  # per level
            left.errorbar(
                x, iqm, yerr=[iqm - ci[0], ci[1] - iqm], marker="o", capsize=4,
                label=f"{algo.upper()} at {budget_name(result['budget'])} ({tasks} tasks)",
            )  # fmt: skip
        scores = np.concatenate(
            [v["test_scores"] for k, v in result["rungs"].items() if k in shared]
        )
        thresholds = np.linspace(-0.5, 1.5, 81)
        profile, profile_ci = rly.create_performance_profile({algo: scores[:, None]}, thresholds)
        right.plot(thresholds, profile[algo], label=algo.upper())
        right.fill_between(thresholds, profile_ci[algo][0], profile_ci[algo][1], alpha=0.2)
    left.axhline(1.0, color="grey", lw=0.8, ls="--")
    left.set_ylim(min(0.0, left.get_ylim()[0]), max(1.1, left.get_ylim()[1]))  # 0 and 1 in view
    left.set_xticks(range(len(LEVEL_NAMES)), LEVEL_NAMES)
    left.set_xlabel(
        "rung level (the tasks' rungs every algorithm ran)" if several else "rung level"
    )
    left.set_ylabel("IQM score on the test split (1: reference)")
    left.set_title("Score against rung (IQM, 95 % CI)")
    right.axvline(1.0, color="grey", lw=0.8, ls="--")
    right.set_xlabel("score τ")
    right.set_ylabel("fraction of runs with score > τ")
    right.set_title(
        f"Performance profile ({len(shared)} rungs{' every algorithm ran' if several else ''})"
    )
    for ax in (left, right):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_rungs(summary: dict, path: pathlib.Path) -> None:
    """Every rung each primary series ran, per task and level: its IQM score on the test split as a
    colour (0, zero action: white; 1, the reference: dark) and a number; grey where the rung was
    not run, "none" where the task has no such rung — the headroom at a glance, which the level
    averages of :func:`plot` hide."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = {name: v for name, v in summary.items() if v["primary"]}
    tasks = list(mech_envs.LADDERS)
    colours = plt.get_cmap("Blues").with_extremes(bad="0.88")  # bad: not run
    fig, axes = plt.subplots(
        1, len(series), figsize=(4.2 * len(series) + 1.5, 0.36 * len(tasks) + 1.8), squeeze=False
    )
    for ax, (name, result) in zip(axes[0], series.items()):
        grid = np.full((len(tasks), len(LEVEL_NAMES)), np.nan)
        for row, task in enumerate(tasks):
            for column in range(len(LEVEL_NAMES)):
                env_id = rung_at(task, column)
                rung = result["rungs"].get(env_id)
                if env_id is None:
                    grid[row, column] = 0.0  # white, and said
                    ax.text(column, row, "none", ha="center", va="center", fontsize=6.5,
                            color="0.55")  # fmt: skip
                elif rung is not None:
                    grid[row, column] = rung["iqm"]
                    shade = "white" if rung["iqm"] > 0.6 else "black"
                    ax.text(column, row, f"{rung['iqm']:.2f}", ha="center", va="center",
                            fontsize=7.5, color=shade)  # fmt: skip
        image = ax.imshow(
            np.ma.masked_invalid(np.clip(grid, 0.0, 1.0)), cmap=colours, vmin=0.0, vmax=1.0,
            aspect="auto",
        )  # fmt: skip
        ax.set_xticks(range(len(LEVEL_NAMES)), LEVEL_NAMES, fontsize=8, rotation=20)
        ax.set_yticks(range(len(tasks)), tasks if ax is axes[0][0] else [], fontsize=8)
        budget = budget_name(result["budget"])
        ax.set_title(
            f"{name.upper()} at {budget} steps: {len(result['rungs'])} rungs (grey: not run)",
            fontsize=9,
        )
    fig.colorbar(image, ax=list(axes[0]), shrink=0.8, label="IQM score, test split (1: reference)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def table(summary: dict) -> str:
    """One row per (algorithm, rung): budget, seeds, IQM score and CI on the test split, the mean
    train-split score (the generalisation gap beside it), success, and the anchors."""
    lines = [
        "| rung | algo | budget (steps) | seeds | IQM score, test [95 % CI] | mean score, train | success, test | reference success, test | reference return | zero return | wall per seed (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for algo, result in summary.items():
        for env_id, r in result["rungs"].items():
            lines.append(
                f"| {env_id} | {algo.upper()} | {r['budget']} | {len(r['seeds'])} | "
                f"{r['iqm']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}] | {np.mean(r['train_scores']):.2f} | "
                f"{r['success']:.0%} | {r['reference_success']:.0%} | {r['reference_return']:.2f} | "
                f"{r['zero_return']:.2f} | {r['wall_s']:.0f} |"
            )
    lines += [
        "",
        "| algo | rung level | tasks | IQM score, test [95 % CI] | tasks every algorithm ran | IQM score on those |",
        "|---|---|---|---|---|---|",
    ]

    def cells(v):
        return (
            (v["tasks"], f"{v['iqm']:.2f} [{v['ci'][0]:.2f}, {v['ci'][1]:.2f}]")
            if v
            else ("–", "–")
        )

    for algo, result in summary.items():
        for level, v in sorted(result["levels"].items()):
            shared = cells(result["shared_levels"].get(level))
            lines.append(
                f"| {algo.upper()} | {LEVEL_NAMES[int(level)]} | {' | '.join(map(str, (*cells(v), *shared)))} |"
            )
    return "\n".join(lines)


def report(summary: dict, results: list[dict], runs: list[str]) -> str:
    """The RESULTS.md section: the machine, the runs that made the record (newest first), how a
    score is defined, the tables."""
    commits = sorted({r["commit"] for r in results if "commit" in r})
    return "\n".join(
        [
            START,
            "## The ladders' protocol (`python -m training.benchmark --protocol`)",
            "",
            f"Machine: {platform.machine()}, {platform.system()}, Python {platform.python_version()}; commit {', '.join(commits)}. "
            "The runs behind the tables, newest first:",
            "",
            *(f"- {run}" for run in runs),
            "",
            "Each run trains on the train split for exactly its budget and is evaluated, final model, on "
            f"{ladders.EPISODES if not results else len(next(r for r in results if not r.get('reference'))['test']['returns'])} "
            f"seeded episodes (seeds {ladders.EVALUATION_SEED}+) of the test split (physics outside the "
            "training ranges, `mech_envs.ladders`); score 0 is zero action, 1 the reference (the classical "
            "controller told each episode's physics) on the same episodes. IQM and 95 % stratified-bootstrap "
            f"intervals ({REPS} resamples) by rliable; a rung's IQM is over its seeds, a level's over seeds × tasks.",
            "",
            table(summary),
            "",
            "The score-against-rung plot and the performance profiles: docs/_static/protocol.png; "
            "every rung's IQM per task: docs/_static/protocol_rungs.png (both on the "
            "documentation's Ladders page).",
            END,
        ]
    )


def write_section(path: pathlib.Path, section: str) -> None:
    """``section`` in place of the file's protocol section (appended where it has none)."""
    text = path.read_text() if path.exists() else ""
    if START in text and END in text:
        head, rest = text.split(START, 1)
        _, tail = rest.split(END, 1)
        text = f"{head}{section}{tail}"
    else:
        text = f"{text.rstrip()}\n\n{section}\n"
    path.write_text(text)


def kept_section(path: pathlib.Path) -> str:
    """The file's protocol section (to keep when the rest of it is written anew), or ''."""
    text = path.read_text() if path.exists() else ""
    if START in text and END in text:
        return START + text.split(START, 1)[1].split(END, 1)[0] + END
    return ""


def run_protocol(args) -> None:
    """``training.benchmark --protocol``: dispatch the jobs, aggregate, write the report."""
    from training.jobs import dispatch

    tasks = args.tasks or list(mech_envs.LADDERS)
    unknown = sorted(set(tasks) - set(mech_envs.LADDERS))
    if unknown:
        raise SystemExit(f"--tasks: unknown {unknown}; the ladders: {sorted(mech_envs.LADDERS)}")
    rungs = [env_id for task in tasks for env_id in mech_envs.LADDERS[task]]
    if args.rungs:
        strangers = sorted(set(args.rungs) - set(rungs))
        if strangers:
            raise SystemExit(f"--rungs: {strangers} are on none of the ladders {tasks}")
        rungs = [env_id for env_id in rungs if env_id in args.rungs]
    budget = int(args.budget or BUDGETS[args.algo])
    seeds = args.seeds if args.seeds else list(SEEDS)
    out_root = str(args.out.resolve())
    heavy = {"ThreeBodyTransfer"}  # its episodes are 4000 steps: its jobs first
    jobs = [
        (train_rung, env_id, args.algo, seed, budget, args.episodes, out_root)
        for env_id in rungs
        for seed in seeds
    ]
    jobs.sort(key=lambda job: ladders.rung_of(job[1])[0] not in heavy)
    jobs += [(reference_rung, env_id, args.episodes) for env_id in rungs]
    start, load = time.time(), os.getloadavg()
    results = dispatch(jobs, args.address, args.num_cpus)
    wall, load_end = time.time() - start, os.getloadavg()
    fresh_commits = sorted({r["commit"] for r in results if "commit" in r})
    kept, earlier = [], []
    if args.merge and args.record.exists():  # keep other algorithms' and tasks' rows
        record = json.loads(args.record.read_text())
        previous, earlier = record["results"], record["runs"]

        def key(r):  # a run of another budget is another run: kept
            return r["env"], r.get("algo"), r.get("budget"), r.get("reference", False)

        fresh = {key(r) for r in results}
        kept = [r for r in previous if key(r) not in fresh]
        results += kept
    summary = aggregate(results)
    run = (
        f"{len(jobs)} Ray jobs ({len(rungs)} rungs x {len(seeds)} seeds of {args.algo.upper()} "
        f"at {budget} steps, and the rungs' references) in {wall:.0f} s wall on "
        f"{args.num_cpus or os.cpu_count()} CPUs, load average {load[0]:.2f} at the start and "
        f"{load_end[0]:.2f} at the end; commit {', '.join(fresh_commits)}."
    )
    kept_runs = {(r["env"], r["algo"], r["budget"]) for r in kept if not r.get("reference")}
    if kept_runs:
        run += f" It kept the runs of {len(kept_runs)} other (rung, algorithm, budget) triple(s) (--merge)."
    text = json.dumps(
        {
            "budget": budget,
            "seeds": seeds,
            "episodes": args.episodes,
            "runs": [run, *earlier],  # newest first: what made the record
            "summary": summary,
            "results": results,
        },
        indent=1,
    )
    for path in (args.out / "protocol.json", args.record):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    write_report(args.record, args.results)


def write_report(protocol_json: pathlib.Path, results_md: pathlib.Path) -> None:
    """RESULTS.md's protocol section and the plot, from a run's ``protocol.json`` (aggregated
    again: the figures follow the recorded episodes, not a copy of them)."""
    record = json.loads(protocol_json.read_text())
    summary = aggregate(record["results"])
    plot(summary, FIGURE)
    plot_rungs(summary, FIGURE.with_name("protocol_rungs.png"))
    section = report(summary, record["results"], record["runs"])
    write_section(results_md, section)
    print(section)


#: the protocol's figure, shown by docs/ladders.md
FIGURE = pathlib.Path(__file__).resolve().parents[1] / "docs" / "_static" / "protocol.png"


def main(argv=None) -> None:
    """``python -m training.protocol --report benchmarks/protocol.json``: the report again."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--report", type=pathlib.Path, required=True, metavar="PROTOCOL_JSON")
    parser.add_argument("--results", type=pathlib.Path, default=pathlib.Path("RESULTS.md"))
    args = parser.parse_args(argv)
    write_report(args.report, args.results)


if __name__ == "__main__":
    main()
