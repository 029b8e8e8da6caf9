"""A task's whole control step and reset as compiled calls: the fast path of the task layer.

Why: with the physics compiled (:mod:`mech_envs.fast`), a single env's step was still 60-270 µs
and a reset 75-310 µs, of which the RK4 substeps were 5-7 µs; the rest was numpy's per-call
overhead in the task hooks (``control``, ``reward``, ``is_terminal``, ``observe``, ``task_info``,
the invariants and their drift: dozens of small-array calls), against ~6 µs for CartPole's whole
step.  A task with a compiled step runs each step, and each reset after its random draws, in one
numba call, for one env or a batch (BENCHMARKS.md: 4-6 µs a step, ~20 µs a reset).

The numpy hooks stay the reference implementation: tests/test_fast.py runs every id's single and
vector envs through both paths with the same seeds and actions and holds observations, rewards,
flags and every info value to 1e-12.  Without numba (or with ``MECH_ENVS_FAST=0``) the hooks run.

A task provides :meth:`MechEnv.compiled_step`: a :class:`CompiledStep` of two kernels, its
parameters as one float64 vector (read when an episode starts), and its :class:`Layout`.

``step(states, memory, start, actions, parameters, out) -> int``:

* ``states`` (B, n), ``memory`` (B, k) and ``start`` (B, s) are float64 rows: the physical states,
  the episode memory packed in the order of :attr:`Layout.memory`, and the invariants at reset
  packed as :attr:`Layout.start` (name, width) says; ``actions`` (B, m) unclipped.
* If any action is not finite it returns the number of such rows and changes nothing.
* Otherwise it clips the actions to [-1, 1], steps ``states`` and ``memory`` in place — a row whose
  step is numerically bad keeps both, as :meth:`MechEnv.transition` does — and writes ``out``
  (j, B): row 0 the reward (0 on a bad row), 1 terminated, 2 numerical_error, then the reward terms
  (:attr:`Layout.terms`), then the info entries (:attr:`Layout.info`: name, width, type, in the
  order :meth:`MechEnv.batched_info` gives them), then the observation, clipped to the observation
  space (cast to float32 by the caller).  It returns 0.

``begin(states, memory, start, parameters, out)``: rows at the start of an episode, their episode
parameters already in ``memory``; it fills the rest of ``memory`` (:meth:`MechEnv.initial_memory`),
``start`` (:meth:`MechEnv.invariants`) and ``out`` as a reset reports it (reward, flags and terms 0).

The memory is packed as float64 for the kernels; a task's memory of bools or counts is kept as
their float values (exact), and the info entries name the type each value is reported as.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from mech_envs.fast import inline

_KINDS = {float: float, bool: bool, int: int}


class Layout:
    """Where a task's compiled kernels keep what: the memory's and the start invariants' columns, the
    output's rows (see the module docstring).  Built once per task (a module constant next to it)."""

    def __init__(self, *, memory, start, terms, info, observation_dim: int):
        self.memory = tuple(memory)
        self.start = tuple((name, int(width)) for name, width in start)
        self.terms = tuple(terms)
        self.info = tuple((name, int(width), kind) for name, width, kind in info)
        row = 3 + len(self.terms)
        self._info_rows = []
        for name, width, kind in self.info:
            if kind not in _KINDS:
                raise ValueError(f"info entry {name!r}: type must be float, bool or int, got {kind!r}")
            self._info_rows.append((name, row, width, kind))
            row += width
        self.observation_rows = slice(row, row + int(observation_dim))
        self.width = row + int(observation_dim)
        # for single(): the info dict's keys and the output rows they read, in one pass, then typed
        term_keys = tuple("reward_" + name for name in self.terms)
        info_names = tuple(name for name, _, _, _ in self._info_rows)
        info_rows = tuple(r for _, r, _, _ in self._info_rows)
        # (…, 0): a trailing index keeps itemgetter's result a tuple (zip stops at the keys)
        self._with_terms = (("numerical_error", *term_keys, *info_names), operator.itemgetter(2, *range(3, 3 + len(term_keys)), *info_rows, 0))
        self._without_terms = (("numerical_error", *info_names), operator.itemgetter(2, *info_rows, 0))
        self._bool_names = ("numerical_error",) + tuple(name for name, _, width, kind in self._info_rows if kind is bool)
        self._int_names = tuple(name for name, _, width, kind in self._info_rows if kind is int)
        self._vectors = tuple((name, r, width) for name, r, width, _ in self._info_rows if width > 1)
        self._start_columns, column = [], 0
        for name, width in self.start:
            self._start_columns.append((name, column, width))
            column += width
        self.start_width = column

    # ----- packing the episode bookkeeping --------------------------------------------------
    def memory_views(self, packed: np.ndarray) -> dict[str, np.ndarray]:
        """Views of the packed memory (..., k) by name, (...,) each: they follow the kernel's updates."""
        return {name: packed[..., i] for i, name in enumerate(self.memory)}

    def start_views(self, packed: np.ndarray) -> dict[str, np.ndarray]:
        """Views of the packed invariants (..., s) by name: (...,) or (..., width)."""
        return {name: packed[..., c] if width == 1 else packed[..., c:c + width] for name, c, width in self._start_columns}

    def typed(self, info: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Info from the hooks over packed (float) memory, with each entry of :attr:`info` as the type
        it names (the hooks pass a memory bool or count through as the memory holds it)."""
        for name, _, width, kind in self._info_rows:
            if kind is not float and name in info:
                info[name] = np.asarray(info[name]).astype(np.int64 if kind is int else bool)
        return info

    # ----- reading a kernel's output ----------------------------------------------------------
    def single(self, out: np.ndarray, reset: bool = False):
        """``(observation, reward, terminated, info)`` of a one-row output (j, 1), as MechEnv.step (or,
        with ``reset``, MechEnv.reset: no reward terms) returns them."""
        flat = out.reshape(-1)
        values = flat.tolist()
        bad = values[2] != 0.0
        keys, pick = self._without_terms if (bad or reset) else self._with_terms  # a failed step has no reward terms
        info = dict(zip(keys, pick(values)))
        for name in self._bool_names:
            info[name] = info[name] != 0.0
        for name in self._int_names:
            info[name] = int(info[name])
        for name, row, width in self._vectors:
            info[name] = flat[row:row + width]  # a view of this step's own output array
        return flat[self.observation_rows].astype(np.float32), values[0], values[1] != 0.0, info

    def batched(self, out: np.ndarray):
        """``(reward, terminated, numerical_error, terms, info, observations)`` of an output (j, B),
        batch axis first; ``info`` without ``numerical_error`` and the reward terms."""
        terms = {name: out[3 + i] for i, name in enumerate(self.terms)}
        info = {}
        for name, row, width, kind in self._info_rows:
            if width > 1:
                info[name] = np.ascontiguousarray(out[row:row + width].T)
            elif kind is bool:
                info[name] = out[row] != 0.0
            elif kind is int:
                info[name] = out[row].astype(np.int64)
            else:
                info[name] = out[row]
        observations = np.ascontiguousarray(out[self.observation_rows].T, dtype=np.float32)
        return out[0], out[1] != 0.0, out[2] != 0.0, terms, info, observations


class CompiledStep:
    """A task's compiled kernels with its parameters: ``step`` and ``begin`` (module docstring)."""

    def __init__(self, step, begin, parameters, layout: Layout, build=None, report=None):
        self.step, self.begin, self.layout, self.build, self.report = step, begin, layout, build, report
        self.parameters = np.ascontiguousarray(parameters, dtype=np.float64)


# ----- pieces every kernel uses (compiled into it) ----------------------------------------------
@inline
def nonfinite_rows(actions) -> int:
    """How many rows of ``actions`` (B, m) hold a NaN or inf."""
    count = 0
    for r in range(actions.shape[0]):
        for j in range(actions.shape[1]):
            if not math.isfinite(actions[r, j]):
                count += 1
                break
    return count


@inline
def clipped(actions):
    """The actions (B, m) clipped to [-1, 1], as columns (m, B)."""
    a = np.empty((actions.shape[1], actions.shape[0]))
    for r in range(actions.shape[0]):
        for j in range(actions.shape[1]):
            a[j, r] = clip(actions[r, j], -1.0, 1.0)
    return a


@inline
def columns(states, actions):
    """The states (B, n) as columns (n, B), the clipped actions (B, m) as columns (m, B)."""
    x = np.empty((states.shape[1], states.shape[0]))
    for r in range(states.shape[0]):
        for j in range(states.shape[1]):
            x[j, r] = states[r, j]
    return x, clipped(actions)


@inline
def finite_column(x, r) -> bool:
    """Whether column ``r`` of ``x`` (n, B) is finite (``arrays.all_finite`` of that state)."""
    finite = True
    for j in range(x.shape[0]):
        finite = finite and math.isfinite(x[j, r])
    return finite


@inline
def accept_column(states, x, r, bad):
    """Row ``r`` of ``states`` becomes column ``r`` of the stepped ``x`` unless the step was bad."""
    if not bad:
        for j in range(x.shape[0]):
            states[r, j] = x[j, r]


@inline
def no_reward(out, r, terms):
    """A start's reward, flags and reward terms: all 0."""
    for j in range(3 + terms):
        out[j, r] = 0.0


@inline
def clip(x, low, high):
    """``x`` clipped to [low, high] (numpy's ``clip`` for a finite x)."""
    return min(max(x, low), high)


@inline
def drift(now, start):
    """:func:`~mech_envs.systems.base.relative_drift` of a scalar invariant."""
    return abs(now - start) / max(abs(start), 1e-12)


@inline
def drift3(n1, n2, n3, s1, s2, s3):
    """:func:`~mech_envs.systems.base.relative_drift` of a vector invariant (Euclidean norms)."""
    d1, d2, d3 = n1 - s1, n2 - s2, n3 - s3
    return abs(math.sqrt((d1 * d1 + d2 * d2) + d3 * d3)) / max(abs(math.sqrt((s1 * s1 + s2 * s2) + s3 * s3)), 1e-12)
