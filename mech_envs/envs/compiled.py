"""The contract between a task's drivers and the envs that run them: packed arrays in, packed rows out.

A driver (:mod:`mech_envs.envs.task`: the compiled one or the numpy reference) is a
:class:`CompiledStep`: kernels over float64 arrays, the task's parameter record, and the
:class:`Layout` of their output.  The single env runs them on one row, the vector envs on all.

``step(states, memory, start, actions, push, parameters, out) -> int``:

* ``parameters`` (P, B) holds each row's parameter record as a column (C-contiguous, so that a
  physics kernel reads one parameter of every row as the contiguous row ``parameters[P.name]``); the
  timing entries ``dt`` and ``substeps`` are the same in every column.

* ``states`` (B, n), ``memory`` (B, k) and ``start`` (B, s) are float64 rows: the physical states,
  the episode memory packed in the order of :attr:`Layout.memory`, and the invariants at reset
  packed as :attr:`Layout.start` (name, width) says; ``actions`` (B, m) unclipped.
* ``push`` (B, m) is a disturbance in action units (:mod:`mech_envs.challenges`), added to the
  clipped action where the control formula reads it (not where the reward does: the agent did not
  command it); :data:`NO_PUSH`, of no rows, for none.
* If any action is not finite it returns the number of such rows and changes nothing.
* Otherwise it clips the actions to [-1, 1], steps ``states`` and ``memory`` in place — a row whose
  step is numerically bad (a state the task's ``numerically_bad`` flags, or a non-finite reward)
  keeps both — and writes ``out`` (j, B): row 0 the reward (0 on a bad
  row), 1 terminated, 2 numerical_error, then the reward terms (:attr:`Layout.terms`), then the info
  entries (:attr:`Layout.info`: name, width, type: the invariants, their drifts, the task's), then
  the observation, clipped to the observation space (cast to float32 by the caller).  It returns 0.

``begin(states, memory, start, parameters, out)``: rows at the start of an episode, their episode
parameters already in ``memory``; it fills the rest of ``memory``, ``start`` (the invariants) and
``out`` as a reset reports it (reward, flags and terms 0).  ``report(states, memory, start,
parameters, out)``: the same report of rows that do not start (a partial reset's other rows).
``build(draws, parameters) -> states``: initial states from their random draws, where the task
builds them by a formula.

The memory is packed as float64 for the kernels; a task's memory of bools or counts is kept as
their float values (exact), and the info entries name the type each value is reported as.
"""

from __future__ import annotations

import operator

import numpy as np

_KINDS = {float: float, bool: bool, int: int}
#: the output rows every driver writes first, then the reward terms from FIRST_TERM on
REWARD, TERMINATED, NUMERICAL_ERROR, FIRST_TERM = range(4)
#: the ``push`` of a step without a disturbance
NO_PUSH = np.zeros((0, 0))


class Layout:
    """Where a task's compiled kernels keep what: the memory's and the start invariants' columns, the
    output's rows (see the module docstring).  Built once per task (a module constant next to it)."""

    def __init__(self, *, memory, start, terms, info, observation_dim: int):
        self.memory = tuple(memory)
        self.start = tuple((name, int(width)) for name, width in start)
        self.terms = tuple(terms)
        self.info = tuple((name, int(width), kind) for name, width, kind in info)
        row = FIRST_TERM + len(self.terms)
        self._info_rows = []
        for name, width, kind in self.info:
            if kind not in _KINDS:
                raise ValueError(
                    f"info entry {name!r}: type must be float, bool or int, got {kind!r}"
                )
            self._info_rows.append((name, row, width, kind))
            row += width
        self.observation_rows = slice(row, row + int(observation_dim))
        self.width = row + int(observation_dim)
        # for single(): the info dict's keys and the output rows they read, in one pass, then typed
        term_keys = tuple("reward_" + name for name in self.terms)
        info_names = tuple(name for name, _, _, _ in self._info_rows)
        info_rows = tuple(r for _, r, _, _ in self._info_rows)
        # (…, 0): a trailing index keeps itemgetter's result a tuple (zip stops at the keys)
        self._with_terms = (
            ("numerical_error", *term_keys, *info_names),
            operator.itemgetter(
                NUMERICAL_ERROR, *range(FIRST_TERM, FIRST_TERM + len(term_keys)), *info_rows, 0
            ),
        )
        self._unscored = [0.0] * len(term_keys)
        self._bool_names = ("numerical_error",) + tuple(
            name for name, _, width, kind in self._info_rows if kind is bool
        )
        self._int_names = tuple(name for name, _, width, kind in self._info_rows if kind is int)
        self._vectors = tuple(
            (name, r, width) for name, r, width, _ in self._info_rows if width > 1
        )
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
        return {
            name: packed[..., c] if width == 1 else packed[..., c : c + width]
            for name, c, width in self._start_columns
        }

    # ----- reading a kernel's output ----------------------------------------------------------
    def single(self, out: np.ndarray, reset: bool = False):
        """``(observation, reward, terminated, info)`` of a one-row output (j, 1), as MechEnv.step (or,
        with ``reset``, MechEnv.reset) returns them.  The reward terms of a step that was not scored
        (a reset, a failed step) are 0.0: every info has the same keys and types, as Minari's
        ``record_infos`` needs."""
        flat = out.reshape(-1)
        values = flat.tolist()
        if reset or values[NUMERICAL_ERROR] != 0.0:  # the output's term rows hold no value then
            values[FIRST_TERM : FIRST_TERM + len(self._unscored)] = self._unscored
        keys, pick = self._with_terms
        info = dict(zip(keys, pick(values)))
        for name in self._bool_names:
            info[name] = info[name] != 0.0
        for name in self._int_names:
            info[name] = int(info[name])
        for name, row, width in self._vectors:
            info[name] = flat[row : row + width]  # a view of this step's own output array
        return (
            flat[self.observation_rows].astype(np.float32),
            values[REWARD],
            values[TERMINATED] != 0.0,
            info,
        )

    def batched(self, out: np.ndarray):
        """``(reward, terminated, numerical_error, terms, info, observations)`` of an output (j, B),
        batch axis first; ``info`` without ``numerical_error`` and the reward terms."""
        terms = {name: out[FIRST_TERM + i] for i, name in enumerate(self.terms)}
        info = {}
        for name, row, width, kind in self._info_rows:
            if width > 1:
                info[name] = np.ascontiguousarray(out[row : row + width].T)
            elif kind is bool:
                info[name] = out[row] != 0.0
            elif kind is int:
                info[name] = out[row].astype(np.int64)
            else:
                info[name] = out[row]
        observations = np.ascontiguousarray(out[self.observation_rows].T, dtype=np.float32)
        return (
            out[REWARD],
            out[TERMINATED] != 0.0,
            out[NUMERICAL_ERROR] != 0.0,
            terms,
            info,
            observations,
        )


class CompiledStep:
    """A driver: its kernels (module docstring) and the task's parameter record."""

    def __init__(
        self,
        step,
        begin,
        parameters,
        layout: Layout,
        build=None,
        report=None,
        releases_gil=False,
        stands_in_for=None,
    ):
        self.step, self.begin, self.layout, self.build, self.report = (
            step,
            begin,
            layout,
            build,
            report,
        )
        #: whether ``step`` runs without the GIL (numba's ``nogil``), so that threads may share a batch
        self.releases_gil = releases_gil
        #: for the numpy driver standing in while the compiled one compiles: that
        #: :class:`~mech_envs.background.Compilation` (None: this driver stays)
        self.stands_in_for = stands_in_for
        # one column (P, 1): the kernels take the record of each row as a column of (P, B)
        self.parameters = np.ascontiguousarray(parameters, dtype=np.float64).reshape(-1, 1)

    def columns(self, count: int) -> np.ndarray:
        """The task's record as ``count`` columns ``(P, count)``: every row with the same parameters."""
        return np.repeat(self.parameters, count, axis=1)
