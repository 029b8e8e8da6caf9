"""Compile the kernels of many ids at once, on every core: a fresh machine's first use, paid ahead::

    python -m mech_envs.warm                      # every registered id, one process per core
    python -m mech_envs.warm mech_envs/HeavyTop-v0 mech_envs/KeplerTransfer-v0 --jobs 2
    python -m mech_envs.warm examples/DoublePendulum-v0 --import examples.double_pendulum

The compiled driver's kernels are compiled on first use and kept in numba's disk cache
(:mod:`mech_envs.fast`), so only the first process on a machine pays the compile: seconds to tens of
seconds per task (BENCHMARKS.md's first-use rows).  numba compiles on one core; this runs each id's
single env and native vector env (a reset, a step, a partial reset) in ``--jobs`` processes at
once, so a fresh machine (a CI runner, a Ray node, a new checkout) pays the compile once, on its
cores, before the work that needs it; later processes load the kernels in well under a second.
``make test`` runs it first.

The ids are grouped by the physics they step (the :class:`~mech_envs.systems.base.System` classes
their task classes name: the six rigid-body tasks, the gravitation tasks, ...), one group per
process: a system's kernels are shared by its tasks, often with several signatures, and numba
writes a function's cache index by reading it and writing it back, so two processes compiling
the same function at once can drop each other's entry.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

import mech_envs
from mech_envs import background


def warm_ids(env_ids: list[str], modules=()) -> float:
    """Import ``modules`` (they register users' ids), then run each id's single env for a reset
    and a step and its vector env of 2 rows for a reset, a step and a reset of one row, in this
    process: what compiles, or loads, the kernels each needs.  Returns the seconds taken."""
    for module in modules:
        importlib.import_module(module)
    start = time.perf_counter()
    with background.waiting():  # here to compile: in this process, not in the background
        _run_ids(env_ids)
    return time.perf_counter() - start


def _run_ids(env_ids) -> None:
    import gymnasium as gym
    import numpy as np

    for env_id in env_ids:
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()
        envs = gym.make_vec(env_id, num_envs=2)
        envs.reset(seed=0)
        envs.step(envs.action_space.sample())
        envs.reset(options={"reset_mask": np.array([True, False])})  # the rows that did not step
        envs.close()


def systems_of(env_id: str) -> set[str]:
    """The modules of the System classes that ``env_id``'s task class and its bases name."""
    import gymnasium as gym

    from mech_envs.systems.base import System

    try:
        task = gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)
    except (ImportError, AttributeError):  # its worker will say what is wrong
        return set()
    classes = task.__mro__ if inspect.isclass(task) else ()
    names = set()
    for module in {inspect.getmodule(c) for c in classes} - {None}:
        for value in vars(module).values():
            if inspect.isclass(value) and issubclass(value, System) and value is not System:
                names.add(value.__module__)
    return names


def by_system(env_ids) -> list[list[str]]:
    """The ids in groups that share no System module (ids naming none: one group each), the
    largest first."""
    groups: list[tuple[set[str], list[str]]] = []
    for env_id in env_ids:
        systems = systems_of(env_id) or {env_id}
        joined = [g for g in groups if g[0] & systems]
        for g in joined:
            groups.remove(g)
        merged = (set(systems).union(*(g[0] for g in joined)), [i for g in joined for i in g[1]])
        merged[1].append(env_id)
        groups.append(merged)
    ordered = [ids for _, ids in groups]
    return sorted(ordered, key=len, reverse=True)


def warm(env_ids=None, jobs: int | None = None, modules=(), report=print) -> float:
    """Compile (or load) the kernels of ``env_ids`` (default: every mech_envs id) in up to ``jobs``
    processes (default: every core this process may use), after importing ``modules`` in each;
    ``report`` gets a line per group as it ends.  Returns the wall seconds."""
    import gymnasium as gym

    from mech_envs.threads import available_cores

    for module in modules:
        importlib.import_module(module)
    env_ids = list(mech_envs.ALL_IDS if env_ids is None else env_ids)
    unknown = [env_id for env_id in env_ids if env_id not in gym.registry]
    if not env_ids or unknown:
        raise ValueError(
            f"not registered: {unknown} (--import the module that registers them)"
            if unknown
            else "no ids to warm"
        )
    jobs = available_cores() if jobs is None else jobs
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    groups = by_system(env_ids)
    start = time.perf_counter()
    # spawned, not forked: each worker a fresh interpreter, as the processes that will load the cache
    pool = ProcessPoolExecutor(min(jobs, len(groups)), mp_context=get_context("spawn"))
    try:
        futures = {pool.submit(warm_ids, ids, tuple(modules)): ids for ids in groups}
        for done, future in enumerate(as_completed(futures), 1):
            ids, seconds = futures[future], future.result()  # a worker's error: raised here
            report(f"[{done}/{len(groups)}] {', '.join(ids)}: {seconds:.1f} s")
    finally:
        pool.shutdown(cancel_futures=True)  # after an error: the queued groups are not run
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
    parser.add_argument(
        "--import",
        dest="modules",
        action="append",
        default=[],
        metavar="MODULE",
        help="a module to import first, in every process (one that registers users' ids)",
    )
    parser.add_argument("--quiet", action="store_true", help="only the total")
    args = parser.parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    import gymnasium as gym

    for module in args.modules:
        importlib.import_module(module)
    unknown = [env_id for env_id in args.ids if env_id not in gym.registry]
    if unknown:
        parser.error(f"not registered: {unknown} (--import the module that registers them)")
    ids = args.ids or list(mech_envs.ALL_IDS)
    report = (lambda line: None) if args.quiet else print
    wall = warm(ids, args.jobs, args.modules, report=report)
    print(f"mech_envs.warm: {len(ids)} id(s) in {wall:.1f} s")


if __name__ == "__main__":
    main()
