"""A batch's rows stepped on several cores: contiguous blocks of rows, taken in turn by threads.

The compiled step is one numba kernel that releases the GIL (``nogil``), so threads of this
process can run it on disjoint rows at once.  Each block keeps its own contiguous copy of its rows'
parameter record and gets an output of its own: a block as a view ``p[:, lo:hi]`` has numba's
``A`` layout, which kept LLVM from vectorising the system kernels across rows (IntermediateAxis,
N = 4096: 4.5 ms a step in two views against 2.9 ms whole) and would compile every kernel a
second time.  As contiguous blocks the kernels are the single-thread ones, called on fewer rows.
A few blocks a thread, taken in turn, let the thread that draws a step's resets meanwhile
(:meth:`mech_envs.vector.BatchedEpisodes.step`) take fewer: one thread a core, none idle.

Rows never read each other, so the result does not depend on the number of threads, bit for bit
(tests/test_threads.py).  The pool is made in the process that uses it: a forked child (SB3's
``SubprocVecEnv``, a Ray worker) makes its own at its first step.
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from mech_envs import validation

#: fewer rows than this a thread do not pay for the handing over (benchmarks/throughput.py's
#: thread-scaling rows: at 256 rows a thread, two threads stepped IntermediateAxis no faster than one)
MIN_ROWS_PER_THREAD = 512

#: blocks a thread: the threads take them in turn, so that one busy with a step's resets takes fewer
BLOCKS_PER_THREAD = 4


def available_cores() -> int:
    """The cores this process may run on (its affinity, which a container or ``taskset`` narrows)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def threads_for(num_threads: int | None, num_rows: int) -> int:
    """How many threads step ``num_rows`` rows: ``num_threads`` (None: every available core), but
    no more than leave each thread :data:`MIN_ROWS_PER_THREAD` rows."""
    if num_threads is None:
        num_threads = available_cores()
    else:
        num_threads = validation.integer_at_least("num_threads (or None)", num_threads, 1)
    return max(1, min(num_threads, num_rows // MIN_ROWS_PER_THREAD))


_pools: dict[tuple[int, int], ThreadPoolExecutor] = {}


def _pool(workers: int) -> ThreadPoolExecutor:
    """This process's pool of ``workers`` threads (a forked child's pool is its own: the parent's
    threads do not exist in it)."""
    key = (os.getpid(), workers)
    pool = _pools.get(key)
    if pool is None:
        pool = _pools[key] = ThreadPoolExecutor(workers, thread_name_prefix="mech_envs-rows")
    return pool


class RowBlocks:
    """``num_rows`` rows as contiguous blocks of (nearly) equal size, :data:`BLOCKS_PER_THREAD` for
    each of ``threads`` threads, which take the next block not yet taken until none is left: a
    thread that has other work first (a step's resets, drawn in Python) takes fewer."""

    def __init__(self, num_rows: int, threads: int):
        self.threads = threads
        count = min(num_rows, threads * BLOCKS_PER_THREAD) if threads > 1 else 1
        edges = np.linspace(0, num_rows, count + 1).round().astype(int)
        self.bounds = list(zip(edges[:-1].tolist(), edges[1:].tolist()))
        self.parameters: list[np.ndarray] | None = None  # each block's columns, contiguous

    def set_parameters(self, parameters: np.ndarray) -> None:
        """Copy every row's parameter columns ``(P, B)`` into the blocks."""
        self.parameters = [np.ascontiguousarray(parameters[:, lo:hi]) for lo, hi in self.bounds]

    def set_parameter_columns(self, rows: np.ndarray, columns: np.ndarray) -> None:
        """Rows ``rows`` (increasing or not) now have the parameter columns ``columns`` ``(P, len(rows))``."""
        for (lo, hi), block in zip(self.bounds, self.parameters):
            inside = (rows >= lo) & (rows < hi)
            if inside.any():
                block[:, rows[inside] - lo] = columns[:, inside]

    def step(self, step, states, memory, start, actions, push, width: int, meanwhile=None):
        """The compiled ``step`` kernel on every block, in place as the kernel works: the output
        ``(width, B)`` of all rows, and what ``meanwhile()`` returned (None without it).

        The pool's threads and this one take the blocks in turn; this thread first runs
        ``meanwhile`` (Python, holding the GIL that the kernels give up), so that the machine's
        cores share the kernels and the Python between them, one thread a core."""
        outputs = [np.empty((width, hi - lo)) for lo, hi in self.bounds]
        taken = itertools.count()  # next() is atomic under the GIL: each block is taken once

        def take_blocks() -> None:
            while (k := next(taken)) < len(self.bounds):
                lo, hi = self.bounds[k]
                step(
                    states[lo:hi],
                    memory[lo:hi],
                    start[lo:hi],
                    actions[lo:hi],
                    push if push.shape[0] == 0 else push[lo:hi],
                    self.parameters[k],
                    outputs[k],
                )

        others = [_pool(self.threads - 1).submit(take_blocks) for _ in range(self.threads - 1)]
        try:
            result = None if meanwhile is None else meanwhile()
        finally:  # whatever it raised, no thread is left writing the rows once this returns
            take_blocks()
            for done in others:
                done.result()
        return np.concatenate(outputs, axis=1), result
