"""Compile the kernels of many ids at once, on every core: a fresh machine's first use, paid ahead::

    python -m mech_envs.warm                      # every registered id, one process per core
    python -m mech_envs.warm mech_envs/HeavyTop-v0 mech_envs/KeplerTransfer-v0 --jobs 2

The compiled driver's kernels are compiled on first use and kept in numba's disk cache
(:mod:`mech_envs.fast`), so only the first process on a machine pays the compile: seconds to tens of
seconds per task (BENCHMARKS.md's first-use rows).  numba compiles on one core; this runs each id's
single env and native vector env for one reset and step in ``--jobs`` processes at once, a task's
ids in the same process (its rungs share its kernels), so a fresh machine (a CI runner, a Ray
node, a new checkout) pays the compile once, on all its cores, before the work that needs it.
Later processes load the kernels in well under a second.  ``make test`` runs it first.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

import mech_envs


def warm_ids(env_ids: list[str]) -> float:
    """One reset and step of each id's single env and of its vector env of 2 rows, in this process
    (what compiles, or loads, the kernels each needs); returns the seconds taken."""
    import gymnasium as gym

    start = time.perf_counter()
    for env_id in env_ids:
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()
        envs = gym.make_vec(env_id, num_envs=2)
        envs.reset(seed=0)
        envs.step(envs.action_space.sample())
        envs.close()
    return time.perf_counter() - start


def by_task(env_ids) -> dict[str, list[str]]:
    """The ids grouped by the ladder they stand on (an id on none is a group of its own)."""
    task_of = {env_id: task for task, ladder in mech_envs.LADDERS.items() for env_id in ladder}
    groups: dict[str, list[str]] = {}
    for env_id in env_ids:
        groups.setdefault(task_of.get(env_id, env_id), []).append(env_id)
    return groups


def warm(env_ids=None, jobs: int | None = None, report=print) -> float:
    """Compile (or load) the kernels of ``env_ids`` (default: every registered id) in ``jobs``
    processes (default: every core this process may use); ``report`` gets a line per task as it
    ends.  Returns the wall seconds."""
    import gymnasium as gym

    env_ids = list(mech_envs.ALL_IDS if env_ids is None else env_ids)
    unknown = [env_id for env_id in env_ids if env_id not in gym.registry]
    if unknown:
        raise ValueError(f"not registered: {unknown} (import the module that registers them first)")
    jobs = jobs or len(os.sched_getaffinity(0))
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    groups = by_task(env_ids)
    start = time.perf_counter()
    # spawned, not forked: each worker a fresh interpreter, as the processes that will load the cache
    with ProcessPoolExecutor(min(jobs, len(groups)), mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(warm_ids, ids): task for task, ids in groups.items()}
        for done, future in enumerate(as_completed(futures), 1):
            task = futures[future]
            seconds = future.result()
            report(f"[{done}/{len(groups)}] {task}: {len(groups[task])} id(s) in {seconds:.1f} s")
    return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mech_envs.warm",
        description="Compile the kernels of many ids at once, one process per core, into numba's "
        "disk cache: a fresh machine's first use, paid ahead.",
    )
    parser.add_argument("ids", nargs="*", help="registered ids (default: every mech_envs id)")
    parser.add_argument(
        "--jobs", type=int, default=None, help="processes (default: every core available)"
    )
    parser.add_argument("--quiet", action="store_true", help="only the total")
    args = parser.parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    try:
        wall = warm(
            args.ids or None, args.jobs, report=(lambda line: None) if args.quiet else print
        )
    except ValueError as error:
        parser.error(str(error))
    print(f"mech_envs.warm: {len(args.ids) or len(mech_envs.ALL_IDS)} id(s) in {wall:.1f} s")


if __name__ == "__main__":
    main()
