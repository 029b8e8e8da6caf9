"""An SB3 ``VecEnv`` for every mech_envs id over the same batched core as :mod:`mech_envs.vector`.

SB3 treats a Gymnasium ``VectorEnv`` as one env, so it gets its own adapter with SB3's semantics,
those of ``DummyVecEnv`` over ``gym.make(id)`` (tests/test_vector.py compares the two step for step):
same-step autoreset (the returned observation of a finished sub-env is already the next episode's
first; the last one is in ``info["terminal_observation"]``), ``info["TimeLimit.truncated"]``,
float32 rewards, one info dict per sub-env, seeds from :meth:`seed` applied at the next reset.

    >>> import mech_envs
    >>> venv = mech_envs.make_sb3_vec_env("mech_envs/NutationDamping-v0", n_envs=4, seed=0)
    >>> venv.reset().shape
    (4, 3)
    >>> obs, rewards, dones, infos = venv.step(venv.action_space.sample()[None].repeat(4, 0))
    >>> rewards.dtype, len(infos), "TimeLimit.truncated" in infos[0]
    (dtype('float32'), 4, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from mech_envs import validation
from mech_envs.envs.base import MechEnv, reset_options
from mech_envs.vector import BatchedEpisodes, make_task


class MechSB3VecEnv(VecEnv):
    """``num_envs`` sub-envs of one mech_envs task as an SB3 ``VecEnv`` (all in one batch).

    All sub-envs share one task instance, so :meth:`get_attr` returns that instance's attribute
    for every index, :meth:`set_attr` sets it for all (a per-sub-env value is refused), and
    :meth:`env_method` calls the method once and returns its result for every index.

    Args:
        task: the :class:`MechEnv` subclass or its entry point (``"module:Class"``).
        num_envs: number of sub-envs.
        max_episode_steps: truncation limit (None: none).
        num_threads: how many threads step the batch (None: every core, where the batch is large
            enough to pay: :class:`~mech_envs.vector.MechVectorEnv`).
        **env_kwargs: the task's constructor arguments (including ``render_mode``).
    """

    def __init__(
        self,
        task: type[MechEnv] | str,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        **env_kwargs,
    ):
        self.task = make_task(task, env_kwargs, max_episode_steps)
        self.episodes = BatchedEpisodes(self.task, num_envs, max_episode_steps, num_threads)
        super().__init__(
            self.episodes.num_envs, self.task.observation_space, self.task.action_space
        )
        # SB3's VecVideoRecorder reads the rate here: the task's, which follows its dt
        self.metadata = {**self.metadata, "render_fps": self.task.metadata["render_fps"]}
        self._actions: np.ndarray | None = None
        self._window = None

    @property
    def system(self):
        return self.task.system

    # ----- the VecEnv API ---------------------------------------------------------------------
    def reset(self):
        if not (isinstance(self._options, Sequence) and len(self._options) == self.num_envs):
            raise TypeError(
                f"reset options (set_options) must be a dict or a list of {self.num_envs} dicts, "
                f"got {validation.shown(self._options)}"
            )
        options = [reset_options(o, ("state",)) for o in self._options]
        given = [o.get("state") for o in options]
        self.episodes.reset_rows(
            np.arange(self.num_envs),
            list(self._seeds),
            given if any(s is not None for s in given) else None,
        )
        n = self.num_envs
        self.reset_infos = self._info_dicts(
            self.episodes.info(
                self.episodes.unscored_terms(n), np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
            ),
            {},
            None,
        )
        self._reset_seeds()
        self._reset_options()
        return self.episodes.observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        episodes = self.episodes
        actions = episodes.check_actions(self._actions, rows_of_one=True)
        reward, terminated, truncated, bad, terms = episodes.step(actions)
        infos = self._info_dicts(episodes.info(terms, terminated, bad), terms, bad)
        obs = episodes.observations()
        done = terminated | truncated
        for i, (term, trunc) in enumerate(zip(terminated.tolist(), truncated.tolist())):
            infos[i]["TimeLimit.truncated"] = trunc and not term
        if done.any():
            rows = np.flatnonzero(done)
            for i in rows.tolist():
                infos[i]["terminal_observation"] = obs[i]
            episodes.reset_rows(rows)
            n = rows.size
            reset_info = episodes.info(
                self.episodes.unscored_terms(n),
                np.zeros(n, dtype=bool),
                np.zeros(n, dtype=bool),
                rows=rows,
            )
            for i, info in zip(rows.tolist(), self._info_dicts(reset_info, {}, None, n, rows)):
                self.reset_infos[i] = info
            obs = obs.copy()
            obs[rows] = episodes.observations()[rows]
        return obs, reward.astype(np.float32), done, infos

    def _info_dicts(
        self,
        info: dict[str, np.ndarray],
        terms: dict,
        bad: np.ndarray | None,
        n: int | None = None,
        rows: np.ndarray | None = None,
    ) -> list[dict[str, Any]]:
        """Per-sub-env info dicts, scalars as Python floats and bools as the single env gives them."""
        n = self.num_envs if n is None else n
        keys, columns = [], []
        for key, value in info.items():
            keys.append(key)
            columns.append(value.tolist() if value.ndim == 1 else list(value))
        dicts = [dict(zip(keys, row)) for row in zip(*columns)] if keys else [{} for _ in range(n)]
        if bad is not None and bad.any():  # a failed step's terms are 0.0, as in MechEnv.step
            for i in np.flatnonzero(bad).tolist():
                for k in terms:
                    dicts[i][f"reward_{k}"] = 0.0
        channel = self.episodes.channel
        if channel is not None and channel.challenge.corrupts_observations:
            true = self.episodes.true_observations()
            for i, info in zip(range(n) if rows is None else rows.tolist(), dicts):
                info["true_observation"] = true[i]
        parameters = self.episodes.parameter_info(rows)
        if parameters is not None:  # each sub-env's own values, as its single env reports them
            for i, info in enumerate(dicts):
                info["parameters"] = {
                    name: (float(v[i]) if v.ndim == 1 else v[i]) for name, v in parameters.items()
                }
        return dicts

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None
        self.task.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return self.episodes.frames(range(self.num_envs))

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """The sub-envs' pictures tiled into one (``"rgb_array"``), or shown in one window (``"human"``)."""
        from stable_baselines3.common.vec_env.base_vec_env import tile_images

        mode = mode or self.render_mode
        if mode is None:
            gym.logger.warn(
                'render() called without a render_mode; pass render_mode="rgb_array" or "human"'
            )
            return None
        tiled = tile_images(self.episodes.frames(range(self.num_envs)))
        if mode == "rgb_array":
            return tiled
        if self._window is None:
            from mech_envs.render.canvas import Window

            self._window = Window(
                f"{type(self.task).__name__} x {self.num_envs}",
                tiled.shape[1],
                tiled.shape[0],
                self.task.metadata["render_fps"],
            )
        self._window.show(tiled)
        return None

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.task, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if sorted(self._indices(indices)) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr({attr_name!r}): the sub-envs share one task, so an attribute can only be set for all of them (indices=None)"
            )
        setattr(self.task, attr_name, value)
        self.episodes.task_changed()

    def env_method(
        self, method_name: str, *method_args, indices=None, **method_kwargs
    ) -> list[Any]:
        result = getattr(self.task, method_name)(*method_args, **method_kwargs)
        self.episodes.task_changed()
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]


def make_sb3_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    monitor: bool = False,
    max_episode_steps: int | None = None,
    num_threads: int | None = None,
    **env_kwargs,
) -> VecEnv:
    """The SB3 vec env of a registered mech_envs id, as ``make_vec_env`` would give with
    ``DummyVecEnv``: the id's task and ``max_episode_steps``, sub-env ``i`` seeded ``seed + i`` at the
    first reset.  ``monitor=True`` wraps it in ``VecMonitor`` (episode returns for SB3's logger);
    ``max_episode_steps`` overrides the spec's, as in ``gym.make``; ``num_threads`` as in
    :class:`~mech_envs.vector.MechVectorEnv` (None: every core, for batches large enough)."""
    spec = gym.spec(env_id)
    if not isinstance(spec.entry_point, str):
        raise ValueError(f"{env_id} has no string entry point to build a batched env from")
    kwargs = {**spec.kwargs, **env_kwargs}
    steps = (
        max_episode_steps or kwargs.pop("max_episode_steps", None) or spec.max_episode_steps
    )  # a task's own count, if any
    venv = MechSB3VecEnv(
        spec.entry_point,
        num_envs=n_envs,
        max_episode_steps=steps,
        num_threads=num_threads,
        **kwargs,
    )
    if seed is not None:
        venv.action_space.seed(seed)
    venv.seed(seed)
    return VecMonitor(venv) if monitor else venv
