"""The task layer's two designs, measured on the pilot task (SlidingWedge-v0): which driver runs the
formulas written once.

* compiled: the generic per-row loop with the formulas inlined, compiled by numba (the default);
* numpy columns: the reference driver, every formula once on (k, B) columns;
* plain Python per row: the same per-row loop and formulas interpreted by CPython (what a
  "scalar per-row functions, interpreted without numba" design costs).

The physics (RK4 substeps) is the system's compiled kernel in all three, so the figures compare the
task layer alone.  Medians of several rounds; docs/architecture.md quotes them.

    python benchmarks/drivers.py
"""

from __future__ import annotations

import os
import statistics
import time

os.environ.setdefault("MECH_ENVS_COMPILE", "wait")  # the compiled driver timed, never a stand-in

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import mech_envs  # noqa: E402, F401  (registers the ids)
from mech_envs import fast  # noqa: E402
from mech_envs.envs import task as task_layer  # noqa: E402
from mech_envs.envs.compiled import NO_PUSH


def _time(step, args, calls: int, rounds: int = 5) -> float:
    """Median µs per call of ``step(*args)`` over ``rounds`` rounds of ``calls`` calls."""
    states = args[0].copy()
    times = []
    for _ in range(rounds):
        args[0][:] = states
        start = time.perf_counter()
        for _ in range(calls):
            step(*args)
        times.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(times)


def main() -> None:
    env = gym.make("mech_envs/SlidingWedge-v0").unwrapped
    f = task_layer._formulas(type(env))
    compiled = task_layer.compiled_step(env)
    reference = task_layer.reference_step(env)
    numba, fast.numba = (
        fast.numba,
        None,
    )  # the same per-row driver, built without numba: plain Python
    try:
        interpreted_step = task_layer._kernels(f, env.layout, env.system.control_dim, 0)[0]
    finally:
        fast.numba = numba
    print(f"{'driver':<24}{'B = 1 (µs a step)':>20}{'B = 4096 (µs a step)':>24}{'µs per row':>12}")
    for name, step, calls in (
        ("compiled (numba)", compiled.step, (20000, 200)),
        ("numpy columns", reference.step, (2000, 100)),
        ("plain Python per row", interpreted_step, (2000, 2)),
    ):
        figures = []
        for rows, count in zip((1, 4096), calls):
            envs = gym.make_vec(
                "mech_envs/SlidingWedge-v0", num_envs=rows, vectorization_mode="vector_entry_point"
            )
            envs.reset(seed=0)
            episodes = envs.unwrapped.episodes
            args = (
                episodes.states.copy(),
                episodes._packed_memory.copy(),
                episodes._packed_start.copy(),
                np.full((rows, 1), 0.2),
                NO_PUSH,
                compiled.columns(rows),
                np.empty((compiled.layout.width, rows)),
            )
            with np.errstate(all="ignore"):
                figures.append(_time(step, args, count))
        print(f"{name:<24}{figures[0]:>20.2f}{figures[1]:>24.1f}{figures[1] / 4096:>12.3f}")


if __name__ == "__main__":
    main()
