"""Natively batched vector envs for every mech_envs id, generic over the task layer.

One task instance is built with the env's keyword arguments.  Its driver (:mod:`mech_envs.envs.task`:
compiled, or the numpy reference) runs on all ``(B, n)`` rows at once — the very kernels the single
env runs on one row.  No equation or reward exists a second time here: this module only keeps the
per-row episode bookkeeping (state, memory, invariants at reset, step counter, random generator).

:class:`BatchedEpisodes` is that bookkeeping, shared by :class:`MechVectorEnv` (Gymnasium,
next-step autoreset) and :class:`mech_envs.sb3.MechSB3VecEnv` (SB3, same-step autoreset).

    >>> import gymnasium as gym, mech_envs
    >>> envs = gym.make_vec("mech_envs/IntermediateAxis-v0", num_envs=8)
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape, info["energy"].shape
    ((8, 3), (8,))
    >>> obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample() * 0)
    >>> reward.shape, terminated.dtype, bool(info["_reward_alignment"].all())
    ((8,), dtype('bool'), True)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from mech_envs import threads, validation, variation
from mech_envs.envs.base import (
    MechEnv,
    check_arguments_run,
    check_starts,
    episode_memory,
    reset_options,
)
from mech_envs.envs.compiled import NO_PUSH
from mech_envs.envs.task import pack_record, taken_over


class _Starts(NamedTuple):
    """Rows' new episodes, drawn but not begun (:meth:`BatchedEpisodes.prepare_rows`)."""

    rows: np.ndarray
    states: np.ndarray
    episode_parameters: dict[str, np.ndarray]
    columns: np.ndarray  # the rows' parameter records (P, rows)
    everything: bool  # every row, in order
    values: dict[str, np.ndarray] | None  # the rows' argument values, where any vary


def make_task(
    task: type[MechEnv] | str, env_kwargs: dict[str, Any], max_episode_steps: int | None = None
) -> MechEnv:
    """One task instance (its ``render_mode`` left None: the vector env draws frames itself); a task
    that counts its own episode length (an argument ``max_episode_steps``) is given the vector env's."""
    cls = load_env_creator(task) if isinstance(task, str) else task
    if not (isinstance(cls, type) and issubclass(cls, MechEnv)):
        raise ValueError(f"task must be a MechEnv subclass or its entry point, got {task!r}")
    if max_episode_steps is not None and any(
        a.name == "max_episode_steps" for a in cls.arguments or ()
    ):
        env_kwargs = {**env_kwargs, "max_episode_steps": max_episode_steps}
    return cls(**env_kwargs)


class BatchedEpisodes:
    """The episodes of ``num_envs`` sub-envs of one task, as arrays with one row per sub-env.

    Row ``i`` has its own ``numpy.random.Generator``; seeding row ``i`` with ``s`` makes it
    draw exactly what a single env does after ``reset(seed=s)``.  ``max_episode_steps`` (None: no
    limit) truncates as Gymnasium's ``TimeLimit`` does: after that many steps, whether or not the
    step also terminated.
    """

    def __init__(
        self,
        task: MechEnv,
        num_envs: int,
        max_episode_steps: int | None,
        num_threads: int | None = None,
    ):
        self.task = task
        self.num_envs = validation.integer_at_least("num_envs", num_envs, 1)
        # how many threads step the rows (mech_envs.threads: every core, where the batch pays)
        self.num_threads = threads.threads_for(num_threads, self.num_envs)
        self._blocks: threads.RowBlocks | None = None  # the rows' blocks, made at the first step
        self.max_episode_steps = (
            None
            if max_episode_steps is None
            else validation.integer_at_least("max_episode_steps", max_episode_steps, 1)
        )
        n = task.system.state_dim
        self.states = np.zeros((self.num_envs, n))
        self.memory: dict[str, np.ndarray] = {}
        self.start_invariants: dict[str, np.ndarray] = {}
        self.elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self.rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self.started = False
        self._all = np.arange(self.num_envs)
        # the task's compiled step (chosen when every row resets): the packed memory and invariants it
        # steps in place (self.memory and self.start_invariants are views of them), the output of the
        # latest step and of each row's start, and the rows that have only begun since that step
        # (their observation and info are their start's)
        self.compiled = None
        # each row's parameter record, a column of (P, B), and its drawn or given argument values
        # (``info["parameters"]``; None where the task has no randomize and none were given)
        self.parameters: np.ndarray | None = None
        # whether every column is the compiled step's own record (no row varied, nothing drifted): a
        # reset row's column is then rewritten with what it holds, which is skipped (the write of
        # LyapunovOrbit-v0's 306-slot columns, each slot 32 KB from the next at N = 4096, took 1.2 ms
        # of a step's 8.5 at 140 resets a step)
        self._nominal_parameters = False
        self.values: dict[str, np.ndarray] | None = None
        self._packed_memory = self._packed_start = self._begun = None
        self._output = None
        self._fresh = np.zeros(self.num_envs, dtype=bool)
        # the task's challenge (mech_envs.challenges): its per-row state, and the corrupted
        # observations of the latest step and of the rows' starts
        self.channel = task.new_channel(self.num_envs) if task.challenge.active else None
        self._seen = self._seen_start = None

    # ----- reset ---------------------------------------------------------------------------
    def seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        """Per-row seeds: ``seed + i`` for an int, the list itself, or all None."""
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)):
            return [int(seed) + i for i in range(self.num_envs)]
        seed = list(seed)
        if len(seed) != self.num_envs:
            raise ValueError(
                f"seed must be an int or a list of {self.num_envs} seeds, got {len(seed)}"
            )
        return seed

    def reset_rows(
        self,
        rows: np.ndarray,
        seeds: Sequence[int | None] | None = None,
        states=None,
        parameters: dict | None = None,
    ) -> None:
        """Start new episodes in ``rows``: sampled with each row's generator (reseeded where its seed
        is not None, as ``Env.reset(seed=...)`` does), or at ``states[j]`` where that is not None
        (validated, as ``options={"state": ...}``); with the task's ``randomize`` each row draws its
        arguments first, and ``parameters`` (argument name -> value, as ``options["parameters"]``)
        sets some in every row reset."""
        starts = self.prepare_rows(rows, seeds, states, parameters)
        if starts is not None:
            self.begin_prepared(starts)

    def prepare_rows(
        self,
        rows: np.ndarray,
        seeds: Sequence[int | None] | None = None,
        states=None,
        parameters: dict | None = None,
    ) -> _Starts | None:
        """The first half of :meth:`reset_rows`: the rows' draws and starts, computed without
        writing any row's state (None: no rows), so that it can run while the compiled step
        advances the other rows on other threads (:meth:`step`'s ``resetting``).  A reset of
        every row chooses the task's compiled step first (restored if the reset is refused): that
        one never runs beside a step."""
        rows = np.asarray(rows, dtype=np.intp)
        if rows.size == 0:
            return None
        task = self.task
        if states is not None and (
            isinstance(states, (str, bytes))
            or not isinstance(states, (Sequence, np.ndarray))
            or (isinstance(states, np.ndarray) and states.ndim == 0)  # its len() raises
            or len(states) != rows.size
        ):
            raise ValueError(
                f'options["state"] must hold {rows.size} states (one per row reset, each a vector of '
                f"{task.system.state_dim} numbers or None), got {validation.shown(states)}"
            )
        if not self.started and not np.array_equal(rows, self._all):
            raise RuntimeError("the first reset must reset every sub-env")
        everything = rows.size == self.num_envs and np.array_equal(rows, self._all)
        if (
            everything
        ):  # chosen first: the compiled step may build the sampled states (MechEnv.reset)
            previous = self.compiled, task._compiled, self._output
            self.compiled = task._compiled = task.episode_step()
            self._output = None
        try:
            given_values = {} if parameters is None else variation.check_given(task, parameters)
            randomization = task.randomization
            varied = randomization is not None or bool(given_values) or self.values is not None
            # the rows' values all at once, where their draws and records allow (most tasks)
            batch = (
                randomization is not None
                and not given_values
                and states is None
                and randomization.batchable(task)
            )
            size = randomization.size if batch else 0
            # and the rows' episode parameters and starts, where the task draws them as formulas of
            # uniform numbers that the values do not change (MechEnv.uniform_draws)
            uniform = task.uniform_draws if states is None and (batch or not varied) else None
            taken = size + (0 if uniform is None else sum(uniform))
            generators = self._generators(rows, seeds)
            if uniform is not None:  # each row's values, episode parameters and start at once
                units = np.array([rng.random(taken) for rng in generators])
            else:
                units = np.empty((rows.size, taken))
            columns = self.compiled.columns(rows.size)
            row_values = []  # each row's argument values, where they vary (one by one)
            new = np.empty((rows.size, task.system.state_dim))
            episode_parameters = {name: np.empty(rows.size) for name in task.episode_parameters}
            draws = [None] * rows.size  # each sampled row's draws (None: its state is given)
            given_rows = []  # the j of the others
            for j, row in enumerate([] if uniform is not None else rows.tolist()):
                rng = generators[j]
                given = None if states is None else states[j]
                replay = given is not None and self.started
                source = task  # the env whose attributes the row's draws read
                if batch:  # the row's values: its generator's first numbers (Randomization.size)
                    units[j] = rng.random(size)
                elif varied:
                    values = self._values_of(row) if replay else self._draw(rng)
                    values.update(given_values)
                    row_values.append(values)
                    source = self._record(values, columns[:, j])
                if replay:  # a replayed state keeps its row's episode parameters
                    drawn = {name: self.memory[name][row] for name in task.episode_parameters}
                else:  # drawn before the state, as in MechEnv.reset
                    drawn = source.sample_episode(rng)
                for name, value in drawn.items():
                    episode_parameters[name][j] = value
                if given is None:
                    draws[j] = source.draw(rng)
                else:  # checked by the row's own system (a pendulum's own length, say)
                    checker = task
                    if varied and row_values[-1]:
                        checker = variation.episode_env(task, row_values[-1])
                    new[j] = checker.given_state(given)
                    given_rows.append(j)
            if given_values:  # exact values are tried as the constructor's are
                check_arguments_run(variation.episode_env(task, given_values), parameters)
            if given_rows:  # tried on copies: a refused start leaves every row as it was
                check_starts(
                    self.compiled,
                    new[given_rows],
                    episode_memory(
                        self.compiled.layout,
                        {name: v[given_rows] for name, v in episode_parameters.items()},
                        len(given_rows),
                    ),
                    columns[:, given_rows],
                )
            if batch:
                drawn_values = randomization.values_of(units[:, :size])
                randomization.write_records(task, drawn_values, columns)
            elif varied:
                drawn_values = self._as_arrays(row_values)
            if uniform is not None:
                episode_units, draw_units = np.split(units[:, size:], [uniform[0]], axis=1)
                episode_parameters = task.episode_of_uniforms(episode_units)
                new = task.built_states(task.draws_of_uniforms(draw_units), columns)
            elif sampled := [j for j in range(rows.size) if draws[j] is not None]:
                # each row's draws: its own generator's, after its episode parameters
                new[sampled] = task.built_states(
                    np.array([draws[j] for j in sampled], dtype=np.float64).reshape(
                        len(sampled), -1
                    ),
                    columns[:, sampled],
                )
        except Exception:
            if everything:  # a refused reset leaves the episodes as they were
                self.compiled, task._compiled, self._output = previous
            raise
        return _Starts(
            rows, new, episode_parameters, columns, everything, drawn_values if varied else None
        )

    def begin_prepared(self, starts: _Starts) -> None:
        """The second half of :meth:`reset_rows`: the prepared rows begin their episodes."""
        rows, new, episode_parameters, columns, everything, drawn_values = starts
        varied = drawn_values is not None
        generators = [self.rngs[row] for row in rows.tolist()]
        if varied:
            self._keep_values(rows, drawn_values, everything)
        self._begin_rows(rows, new, episode_parameters, everything, columns, not varied)
        if self.channel is not None:  # each row's key is its episode's last draw
            self.channel.start(rows, generators, self.parameters)
            # from the float32 observation, as the single env corrupts it
            start = self._begun[self.compiled.layout.observation_rows][:, rows].T.astype(np.float32)
            if self._seen_start is None:
                self._seen_start = np.zeros((self.num_envs, start.shape[1]), dtype=np.float32)
            self._seen_start[rows] = self.channel.shown(rows, start)
        self.started = True
        self.elapsed[rows] = 0
        self._fresh[rows] = True

    def _generators(self, rows: np.ndarray, seeds: Sequence[int | None] | None) -> list:
        """The generators of ``rows``: reseeded where their seed is not None (as
        ``Env.reset(seed=...)`` does) or where a row has none yet."""
        rngs = self.rngs
        for j, row in enumerate(rows.tolist()):
            seed = None if seeds is None else seeds[j]
            if seed is not None or rngs[row] is None:
                rngs[row], _ = seeding.np_random(seed)
        return [rngs[row] for row in rows.tolist()]

    # ----- the rows' parameters ----------------------------------------------------------------
    def _draw(self, rng) -> dict:
        randomization = self.task.randomization
        return {} if randomization is None else randomization.draw(rng)

    def _values_of(self, row: int) -> dict:
        """A row's current argument values (those that vary)."""
        if self.values is None:
            return {}
        return {
            name: (float(v[row]) if v.ndim == 1 else tuple(v[row].tolist()))
            for name, v in self.values.items()
        }

    def _record(self, values: dict, column: np.ndarray):
        """A row's parameter record for its argument ``values``, written into ``column`` (the task's
        record to begin with), and the env its draws read: without a set-up where
        :class:`~mech_envs.variation.Randomization` finds that enough (the values in their own
        slots, the rest from the task's ``derived``), else a copy set up with them."""
        task = self.task
        randomization = task.randomization
        if (
            randomization is not None
            and randomization.direct
            and set(values) <= set(randomization.slots)
        ):
            _, attributes = randomization.fast_record(task, values, out=column)
            return randomization.bound(task, attributes)
        episode = variation.episode_env(task, values)
        column[:] = pack_record(episode)
        return episode

    def _as_arrays(self, row_values: list[dict]) -> dict[str, np.ndarray]:
        """Rows' values one dict a row as arrays with a leading row axis (nominal where a row does
        not vary a name)."""
        names = sorted({name for values in row_values for name in values})
        return {
            name: np.array(
                [values.get(name, self.task.nominal_value(name)) for values in row_values],
                dtype=np.float64,
            )
            for name in names
        }

    def _keep_values(self, rows, row_values: dict[str, np.ndarray], everything) -> None:
        """The rows' argument values for ``info["parameters"]`` (``row_values``: name -> an array
        with a leading axis of the rows reset): each reset row's own, the nominal value for a name
        it does not vary; none at all once no row varies any."""
        names = sorted(row_values)
        if not everything and self.values is not None:
            names = sorted(set(names) | set(self.values))
        if not names:
            self.values = None
            return
        if everything or self.values is None:
            self.values = {
                name: np.repeat(
                    np.asarray(self.task.nominal_value(name), dtype=np.float64)[None],
                    self.num_envs,
                    axis=0,
                )
                for name in names
            }
        for name in names:
            if name not in self.values:  # given for the first time: the others keep the nominal
                nominal = np.asarray(self.task.nominal_value(name), dtype=np.float64)
                self.values[name] = np.repeat(nominal[None], self.num_envs, axis=0)
        for name in names:
            if name in row_values:
                self.values[name][rows] = row_values[name]
            else:
                self.values[name][rows] = np.asarray(self.task.nominal_value(name))

    def parameter_info(self, rows=None) -> dict[str, np.ndarray] | None:
        """``info["parameters"]`` of every row (or of ``rows``): name -> (B,) or (B, width)."""
        if self.values is None:
            return None
        pick = slice(None) if rows is None else rows
        return {name: v[pick].copy() for name, v in self.values.items()}

    def episode_of(self, row: int) -> MechEnv:
        """The task as row ``row`` runs it: set up with the row's values, where they vary."""
        values = self._values_of(row)
        return variation.episode_env(self.task, values) if values else self.task

    def _begin_rows(self, rows, new, parameters, everything, columns, nominal=False):
        """The compiled start of ``rows``: their memory, invariants, and the observation and info that
        :meth:`observations` and :meth:`info` report for them until they step (``self._begun``).
        ``nominal``: ``columns`` are the compiled step's record, repeated."""
        compiled = self.compiled
        layout = compiled.layout
        memory = episode_memory(layout, parameters, rows.size)
        start = np.empty((rows.size, layout.start_width))
        out = np.empty((layout.width, rows.size))
        compiled.begin(new, memory, start, columns, out)
        if everything:  # self.memory and self.start_invariants are views of the packed arrays
            self.parameters = np.ascontiguousarray(columns)
            self._blocks = None  # made anew from these columns at the next step
            self._nominal_parameters = nominal and self.channel is None
            self.states, self._packed_memory, self._packed_start, self._begun = (
                new,
                memory,
                start,
                out,
            )
            self.memory, self.start_invariants = (
                layout.memory_views(memory),
                layout.start_views(start),
            )
        else:
            self.states[rows], self._packed_memory[rows] = new, memory
            self._packed_start[rows], self._begun[:, rows] = start, out
            if not (nominal and self._nominal_parameters):
                self.parameters[:, rows] = columns
                self._nominal_parameters = False
                if self._blocks is not None:
                    self._blocks.set_parameter_columns(rows, columns)

    def task_changed(self) -> None:
        """Read the task's parameters anew (after ``set_attr``): the driver takes them as numbers."""
        if self.compiled is not None:
            compiled = self.task.episode_step()
            if compiled.layout is not self.compiled.layout:
                raise RuntimeError(
                    "the task no longer has the layout it started with: reset every sub-env"
                )
            self.compiled = self.task._compiled = compiled
            self._blocks = None
            if self.values is None:  # rows whose values vary keep them until their next reset
                self.parameters = compiled.columns(self.num_envs)
                self._nominal_parameters = self.channel is None
            else:
                self._nominal_parameters = False

    # ----- step ----------------------------------------------------------------------------
    def check_actions(self, actions, rows_of_one: bool = False) -> np.ndarray:
        """Actions ``(B, m)`` as float64 in ``[-1, 1]``: a TypeError where they are not real numbers, a
        ValueError on a wrong shape or NaN/inf.  ``rows_of_one``: a ``(B,)`` array is taken as ``(B, 1)``
        where ``m == 1`` (as SB3's ``DummyVecEnv`` passes each sub-env a scalar)."""
        shape = (self.num_envs, self.task.action_dim)
        a = validation.real_array(
            "actions", actions, f"an array of shape {shape} of numbers in [-1, 1]"
        )
        if rows_of_one and a.shape == shape[:1] and shape[1] == 1:
            a = a.reshape(shape)
        if a.shape != shape:
            raise ValueError(f"actions must have shape {shape}, got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(
                "actions must be finite, got NaN or inf in rows "
                f"{np.flatnonzero(~np.all(np.isfinite(a), axis=-1)).tolist()[:10]}"
            )
        return a.clip(-1.0, 1.0)

    def step(self, actions: np.ndarray, resetting: np.ndarray | None = None):
        """Advance every row by one control step (clipped ``actions``): ``(reward, terminated,
        truncated, numerical_error, terms)``; the states and memory are updated in place.

        ``resetting``: rows that begin new episodes after this step (a next-step autoreset; their
        step's results are the caller's to discard).  Where other threads step the rows, this
        thread draws those rows' starts meanwhile (their generators, in the order
        :meth:`reset_rows` draws): the resets' Python, otherwise a serial part of every step
        (SlidingWedge-v0, N = 4096, random actions: ~275 resets a step, whose uniform draws alone
        took 0.43 ms of a 1.57 ms step on one thread)."""
        if not self.started:
            raise RuntimeError("call reset() before step()")
        meanwhile = None
        if resetting is not None and resetting.size and resetting.size < self.num_envs:

            def meanwhile():  # an error (Ctrl-C too) waits for the step to end, then is raised
                try:
                    return self.prepare_rows(resetting)
                except BaseException as error:  # noqa: BLE001
                    return error

        reward, terminated, bad, terms, starts = self._step_compiled(actions, meanwhile)
        self.elapsed += 1
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=bool)
        else:
            truncated = self.elapsed >= self.max_episode_steps
        if isinstance(starts, BaseException):  # where reset_rows after the step raised it
            raise starts
        if starts is not None:
            self.begin_prepared(starts)
        elif resetting is not None:
            self.reset_rows(resetting)
        return reward.astype(np.float64), terminated, truncated, bad, terms

    def _step_compiled(self, actions: np.ndarray, meanwhile=None):
        """The step's kernel on every row; where other threads run it, ``meanwhile()`` on this
        thread in the meantime (its result returned last; None where it did not run)."""
        compiled, channel = self.compiled, self.channel
        if compiled.stands_in_for is not None and compiled.stands_in_for.done():
            compiled = self.compiled = self.task._compiled = taken_over(self.task, compiled)
        delivered, push = (actions, None) if channel is None else channel.act(actions)
        push = NO_PUSH if push is None else push
        arrays = (self.states, self._packed_memory, self._packed_start, delivered, push)
        blocks = self._row_blocks()
        meanwhile_result = None
        if blocks is None:
            out = np.empty((compiled.layout.width, self.num_envs))
            compiled.step(*arrays, self.parameters, out)
        else:
            out, meanwhile_result = blocks.step(
                compiled.step, *arrays, compiled.layout.width, meanwhile
            )
        reward, terminated, bad, terms, info, observations = compiled.layout.batched(out)
        self._output = (terms, info, observations)
        self._fresh[:] = False
        if channel is not None:
            self._seen = channel.observe(observations)
            channel.drift(self.parameters)
            if blocks is not None and channel.drift_slots.size:
                blocks.set_parameters(self.parameters)
            channel.advance()
        return reward, terminated, bad, terms, meanwhile_result

    def _row_blocks(self) -> threads.RowBlocks | None:
        """The rows' blocks for the step's threads (None: one thread steps them all, as it does
        on the numpy reference driver, which holds the GIL)."""
        if self.num_threads == 1 or not self.compiled.releases_gil:
            return None
        if self._blocks is None:
            self._blocks = threads.RowBlocks(self.num_envs, self.num_threads)
            self._blocks.set_parameters(self.parameters)
        return self._blocks

    def observations(self) -> np.ndarray:
        """The observations every row shows: the latest step's, and for rows reset since, their
        start's (corrupted by the task's challenge, where it has one: :meth:`true_observations`)."""
        if self.channel is None:
            return self.true_observations()
        observations = self._seen_start.copy() if self._output is None else self._seen.copy()
        fresh = np.flatnonzero(self._fresh)
        if fresh.size:
            observations[fresh] = self._seen_start[fresh]
        return observations

    def true_observations(self) -> np.ndarray:
        """The observations of every row as the task computes them, before any challenge."""
        layout = self.compiled.layout
        if self._output is None:  # every row has only begun
            return np.ascontiguousarray(self._begun[layout.observation_rows].T, dtype=np.float32)
        observations = self._output[2].copy()
        fresh = np.flatnonzero(self._fresh)
        if fresh.size:
            observations[fresh] = self._begun[layout.observation_rows][:, fresh].T
        return observations

    def row_memory(self, row: int) -> dict[str, np.ndarray]:
        """The memory of one row (e.g. to draw that sub-env with its own episode parameters)."""
        return {k: v[row] for k, v in self.memory.items()}

    def frames(self, rows) -> list[np.ndarray]:
        """Pictures of ``rows``, each drawn with its own episode parameters bound."""
        if not self.started:
            raise RuntimeError("call reset() before render()")
        out = []
        for row in rows:
            memory = self.row_memory(row)
            episode = self.episode_of(row)
            episode.use_episode(memory)
            out.append(episode.picture(self.states[row], self.elapsed[row] * self.task.dt, memory))
        return out

    def info(
        self,
        terms: dict,
        terminated: np.ndarray,
        numerical_error: np.ndarray,
        rows: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """The info of every row (or of ``rows``), as the single env reports it, values with the batch axis first.

        For the latest step's ``terms``, the step's info, and for rows reset since, their start's; for
        a reset's (no terms), the start's of the rows that were reset and the driver's ``report`` of
        any other."""
        if (
            rows is None and self._output is not None and terms is self._output[0]
        ):  # after that step
            info = {
                "numerical_error": numerical_error,
                **{f"reward_{k}": v for k, v in terms.items()},
                **self._output[1],
            }
            fresh = np.flatnonzero(self._fresh)
            return self._with_starts(info, fresh, fresh)
        rows = self._all if rows is None else np.asarray(rows)
        fresh_rows = self._fresh[rows]
        if (
            fresh_rows.all()
        ):  # every row asked about has only begun (the terms, if any, are masked off)
            return {
                "numerical_error": numerical_error,
                **{f"reward_{k}": v for k, v in terms.items()},
                **self.compiled.layout.batched(self._begun[:, rows])[4],
            }
        # some rows stepped since their start (a partial reset): their info now, as a reset reports it
        info = self._reported(terms, numerical_error, rows)
        positions = np.flatnonzero(fresh_rows)
        return self._with_starts(info, positions, rows[positions])

    def unscored_terms(self, rows: int) -> dict[str, np.ndarray]:
        """The reward terms of ``rows`` rows that no step scored (a reset's): 0.0, as MechEnv.reset
        gives them."""
        return {name: np.zeros(rows) for name in self.compiled.layout.terms}

    def _reported(self, terms, numerical_error, rows):
        """The info of ``rows`` from their current states, as a start reports it (the compiled ``report``)."""
        compiled = self.compiled
        out = np.empty((compiled.layout.width, rows.size))
        compiled.report(
            self.states[rows],
            self._packed_memory[rows],
            self._packed_start[rows],
            np.ascontiguousarray(self.parameters[:, rows]),  # C order, as the kernels take it
            out,
        )
        return {
            "numerical_error": numerical_error,
            **{f"reward_{k}": v for k, v in terms.items()},
            **compiled.layout.batched(out)[4],
        }

    def _with_starts(
        self, info: dict[str, np.ndarray], positions: np.ndarray, rows: np.ndarray
    ) -> dict[str, np.ndarray]:
        """``info`` with its entries at ``positions`` those of the starts of ``rows``."""
        if rows.size:
            for k, v in self.compiled.layout.batched(self._begun[:, rows])[4].items():
                info[k] = info[k].copy()
                info[k][positions] = v
        return info


class MechVectorEnv(VectorEnv):
    """``num_envs`` copies of a mech_envs task stepped as one batch (Gymnasium ``VectorEnv``).

    Registered as the ``vector_entry_point`` of every id: ``gym.make_vec(id, num_envs=N)`` builds
    one.  Semantics are those of ``SyncVectorEnv`` over ``gym.make(id)`` with next-step autoreset:
    a sub-env that terminated or truncated is reset by the following ``step`` (its action ignored,
    reward 0, both flags False, the reset's info).  ``reset(seed=s)`` seeds sub-env ``i`` with
    ``s + i``, so it replays ``gym.make(id).reset(seed=s + i)`` bit for bit.

    ``info`` follows Gymnasium's vector convention: ``info[key]`` has the batch axis first and
    ``info["_" + key]`` marks the sub-envs that have the key (every key in every sub-env: the reward
    terms are 0.0 in a sub-env that was just reset or whose step failed numerically).

    Args:
        task: the :class:`MechEnv` subclass or its entry point (``"module:Class"``).
        num_envs: number of sub-envs B.
        max_episode_steps: truncation limit (the spec's, passed by ``gym.make_vec``); None: none.
        render_mode: ``"rgb_array"`` (a tuple of the first ``render_envs`` frames) or ``"human"``
            (those frames side by side in a window).
        render_envs: how many of the first sub-envs :meth:`render` draws.
        autoreset_mode: Gymnasium's ``AutoresetMode`` (or its value): ``NEXT_STEP`` (the default,
            above), ``SAME_STEP`` (an ended sub-env is reset within the step that ended it: the
            step returns the new episode's observation and reset info, the ended episode's last
            observation and info in ``info["final_obs"]`` and ``info["final_info"]``, as
            ``SyncVectorEnv`` does), or ``DISABLED`` (ended sub-envs wait for
            ``reset(options={"reset_mask": ...})``; stepping one first raises).
        num_threads: how many threads step the batch (None: every core this process may use),
            each a contiguous block of at least ``mech_envs.threads.MIN_ROWS_PER_THREAD`` rows
            (fewer threads where the batch is smaller); the results are the same for any number.
        **env_kwargs: the task's constructor arguments (inertia, dt, substeps, ...).
    """

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "render_fps": 30,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        task: type[MechEnv] | str,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        render_envs: int = 1,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        **env_kwargs,
    ):
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode must be one of {[m.value for m in AutoresetMode]} (or an "
                f"AutoresetMode), got {validation.shown(autoreset_mode)}"
            ) from None
        if render_mode is not None:
            validation.one_of("render_mode (or None)", render_mode, self.metadata["render_modes"])
        self.task = make_task(task, env_kwargs, max_episode_steps)
        self.episodes = BatchedEpisodes(self.task, num_envs, max_episode_steps, num_threads)
        self.num_envs = self.episodes.num_envs
        self.render_mode = render_mode
        self.render_envs = min(
            validation.integer_at_least("render_envs", render_envs, 1), self.num_envs
        )
        self.metadata = {
            **self.metadata,
            "render_fps": self.task.metadata.get("render_fps", 30),
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_observation_space = self.task.observation_space
        self.single_action_space = self.task.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._window = None

    @property
    def system(self):
        """The physics shared by all sub-envs."""
        return self.task.system

    @property
    def states(self) -> np.ndarray:
        """A float64 copy of the physical states, shape ``(B, n)``."""
        return self.episodes.states.copy()

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset all sub-envs, or those of ``options["reset_mask"]``; ``options["state"]`` (B, n) or
        (rows, n) starts them at given states, ``options["parameters"]`` (argument name -> value)
        runs their episodes with those values."""
        options = dict(reset_options(options, ("state", "reset_mask", "parameters")))
        seeds = self.episodes.seeds(seed)
        if isinstance(seed, (int, np.integer)):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        mask = options.pop("reset_mask", None)
        if mask is None:
            rows = np.arange(self.num_envs)
        else:
            expected = f'options["reset_mask"] must be a bool array of shape ({self.num_envs},)'
            try:
                mask = np.asarray(mask)
            except ValueError:  # ragged nesting
                raise TypeError(f"{expected}, got {validation.shown(mask)}") from None
            if mask.shape != (self.num_envs,) or mask.dtype != bool:
                raise ValueError(f"{expected}, got {mask.dtype} {mask.shape}")
            if not self.episodes.started and not mask.all():
                raise ValueError(
                    'the first reset must reset every sub-env: no options["reset_mask"]'
                )
            rows = np.flatnonzero(mask)
        self.episodes.reset_rows(
            rows,
            [seeds[r] for r in rows],
            options.pop("state", None),
            options.pop("parameters", None),
        )
        self._autoreset[rows] = False
        terms = self.episodes.unscored_terms(self.num_envs)
        info = self.episodes.info(
            terms, np.zeros(self.num_envs, dtype=bool), np.zeros(self.num_envs, dtype=bool)
        )
        if self.render_mode == "human":
            self.render()
        return self.episodes.observations(), self._vector_info(info, terms)

    def step(self, actions):
        episodes = self.episodes
        actions = episodes.check_actions(actions)
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._autoreset.any():
            raise RuntimeError(
                f"autoreset_mode=DISABLED: sub-env(s) {np.flatnonzero(self._autoreset).tolist()[:10]} "
                'ended; reset them first (reset(options={"reset_mask": mask}))'
            )
        # next-step autoreset: these rows begin a new episode instead of stepping (drawn while
        # the step's threads advance the others)
        resetting = self._autoreset
        rows = np.flatnonzero(resetting)
        reward, terminated, truncated, bad, terms = episodes.step(actions, resetting=rows)
        if rows.size:
            reward[rows], terminated[rows], truncated[rows], bad[rows] = 0.0, False, False, False
        done = terminated | truncated
        final = None
        if mode == AutoresetMode.SAME_STEP:  # the ended rows begin anew within this step
            self._autoreset = np.zeros(self.num_envs, dtype=bool)
            if done.any():
                final = (
                    episodes.observations(),
                    self._vector_info(episodes.info(terms, terminated, bad), terms, ~bad),
                )
                episodes.reset_rows(np.flatnonzero(done))
        else:
            self._autoreset = done
        info = self._vector_info(
            episodes.info(terms, terminated, bad),
            terms,
            ~(resetting | bad | (done if final is not None else False)),
        )
        if final is not None:  # as Gymnasium's SyncVectorEnv reports them
            info["final_obs"], info["_final_obs"] = final[0], done.copy()
            info["final_info"], info["_final_info"] = _only(final[1], done), done.copy()
        if self.render_mode == "human":
            self.render()
        return episodes.observations(), reward, terminated, truncated, info

    def _vector_info(
        self, info: dict[str, np.ndarray], terms: dict, term_mask: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        every = np.ones(self.num_envs, dtype=bool)
        term_mask = every if term_mask is None else term_mask
        for key, value in info.items():
            mask = (
                term_mask if key.startswith("reward_") and key[len("reward_") :] in terms else every
            )
            if mask is not every and not mask.all():  # an unscored row's terms are 0.0, as the
                # single env gives them (the same keys at a reset and a step: Minari's record_infos)
                value = np.where(
                    mask.reshape(mask.shape + (1,) * (value.ndim - 1)), value, np.zeros_like(value)
                )
            out[key], out["_" + key] = value, every.copy()
        channel = self.episodes.channel
        if channel is not None and channel.challenge.corrupts_observations:
            out["true_observation"] = self.episodes.true_observations()
            out["_true_observation"] = every.copy()
        parameters = self.episodes.parameter_info()
        if parameters is not None:  # a nested dict, as Gymnasium's vector envs batch one
            out["parameters"] = {
                **parameters,
                **{"_" + name: every.copy() for name in parameters},
            }
            out["_parameters"] = every.copy()
        return out

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                'render() called without a render_mode; pass render_mode="rgb_array" or "human"'
            )
            return None
        frames = tuple(self.episodes.frames(range(self.render_envs)))
        if self.render_mode == "rgb_array":
            return frames
        tiled = np.concatenate(frames, axis=1)
        if self._window is None:
            from mech_envs.render.canvas import Window

            self._window = Window(
                f"{type(self.task).__name__} x {self.num_envs}",
                tiled.shape[1],
                tiled.shape[0],
                self.metadata["render_fps"],
            )
        self._window.show(tiled)
        return None

    def close_extras(self, **kwargs):
        if self._window is not None:
            self._window.close()
            self._window = None


def _only(info: dict, rows: np.ndarray) -> dict:
    """A vector info whose masks (``"_" + key``, nested too) are true in ``rows`` alone."""
    out = {}
    for key, value in info.items():
        if key.startswith("_"):
            out[key] = value & rows
        else:
            out[key] = _only(value, rows) if isinstance(value, dict) else value
    return out


def vector_entry_point(task: str) -> str:
    """The ``vector_entry_point`` registered for the task entry point ``task``: a ``"module:attr"``
    string, as Gymnasium serialises a spec (``gym.spec(id).to_json()``, Minari's datasets), whose
    attr is the task's dotted path — ``"mech_envs.vector:mech_envs.envs.heavy_top.HeavyTopEnv"`` —
    which this module's ``__getattr__`` turns into the callable ``gym.make_vec`` calls."""
    return f"{__name__}:{task.replace(':', '.')}"


def __getattr__(name: str):
    # only a dotted name is a task's path (vector_entry_point); any other is an ordinary miss
    module, dot, attr = name.rpartition(".")
    if not dot:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return _VectorEntryPoint(f"{module}:{attr}")


class _VectorEntryPoint:
    def __init__(self, task: str):
        self.task = task

    def __call__(self, num_envs: int = 1, **kwargs) -> MechVectorEnv:
        return MechVectorEnv(self.task, num_envs=num_envs, **kwargs)

    def __repr__(self):
        return f"mech_envs.vector.vector_entry_point({self.task!r})"
