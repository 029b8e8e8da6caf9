"""What every mech_envs task shares: the Gymnasium API of one env over the task's drivers.

A task (a subclass) is written once (:mod:`mech_envs.envs.task`): declared arguments and records,
random draws in Python, and formulas that the drivers run — compiled, or on numpy columns.  This
class turns a driver's one-row output into Gymnasium's ``reset`` and ``step``, and adds seeding,
action checks, episode parameters, rendering and pickling.  The vector envs
(:mod:`mech_envs.vector`, :mod:`mech_envs.sb3`) run the very same driver on all their rows.
"""

from __future__ import annotations

import inspect
from collections import deque

import gymnasium as gym
import numpy as np

from mech_envs import fast as fast_path
from mech_envs import validation
from mech_envs.envs import task as task_layer
from mech_envs.envs.compiled import CompiledStep
from mech_envs.systems.base import System


class MechEnv(gym.Env):
    """Base class of the mech_envs tasks (not registered itself).

    Finite actions outside ``[-1, 1]`` are clipped; NaN/inf or wrongly shaped actions raise
    ``ValueError``.  A step that leaves the state non-finite (or that a task flags as numerically
    untrustworthy) ends the episode with ``terminated=True`` and ``info["numerical_error"]=True``
    and keeps the last good state, so no NaN ever reaches an observation.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    #: how many of the episode's latest states :meth:`trail_states` keeps for the picture (kept only
    #: with a render_mode: a frame can be drawn only then)
    trail_length: int = 0

    #: the task's constructor arguments, generated into ``__init__`` and the docstring's
    #: ``{arguments}`` table (:mod:`mech_envs.envs.task`), and its records; its formulas are static methods
    arguments: tuple[task_layer.Argument, ...] = ()
    layout: task_layer.TaskLayout | None = None

    #: names of the task attributes drawn anew each episode (e.g. ``("target",)``); see
    #: :meth:`sample_episode`.  They travel in the episode's memory, one value per row, where the
    #: formulas read them (``m[M.target]``); :meth:`use_episode` binds them as attributes for the picture.
    episode_parameters: tuple[str, ...] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "arguments" in cls.__dict__:
            _generate_constructor(cls)

    def setup(self, render_mode: str | None) -> None:
        """Build ``self.system`` from the arguments (already attributes), call :meth:`start_env`,
        then set the observation space and the record's derived values."""
        raise NotImplementedError

    def start_env(self, system: System, render_mode: str | None) -> None:
        """The part of the construction every task shares (``dt`` and ``substeps`` are its arguments)."""
        self.system = system
        self.dt = validation.positive("dt", self.dt)
        self.substeps = validation.integer_at_least("substeps", self.substeps, 1)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.action_dim,), dtype=np.float32)
        self._state: np.ndarray | None = None
        self._memory: dict[str, np.ndarray] = {}
        self._start_invariants: dict[str, np.ndarray] = {}
        self._window = None
        self._compiled: CompiledStep | None = (
            None  # the driver of the current episode, chosen at reset
        )
        self._trail: deque = deque()

    # ----- what a task supplies besides its formulas ---------------------------------------------
    @property
    def action_dim(self) -> int:
        """Number of action components: the layout's action record where it has one, else the
        system's control dimension."""
        return self.system.control_dim

    def draw(self, rng: np.random.Generator):
        """The random numbers of one start: the state itself where the task has no ``initial_state``
        formula, else its draws record ``layout.draws``."""
        raise NotImplementedError

    def sample_episode(self, rng: np.random.Generator) -> dict[str, float]:
        """Draw the episode parameters, before the initial state; none by default."""
        return {}

    def check_episode_parameter(self, name: str, value) -> float:
        """Validate an episode parameter given as ``reset(options={name: value})``."""
        return float(value)

    def use_episode(self, memory: dict[str, np.ndarray]) -> None:
        """Bind the episode parameters held in ``memory`` as the task's attributes (for the picture)."""
        for name in self.episode_parameters:
            setattr(self, name, memory[name])

    def render_frame(self, state: np.ndarray) -> np.ndarray:
        """An ``(H, W, 3) uint8`` picture of a state."""
        raise NotImplementedError

    # ----- starts, the driver, the control ------------------------------------------------------
    def sample_state(self, rng: np.random.Generator) -> np.ndarray:
        """One initial state (float64): :meth:`sample_states` of one generator."""
        return self.sample_states([rng])[0]

    def sample_states(self, rngs) -> np.ndarray:
        """Initial states of several episodes, one generator each, ``(len(rngs), n)``: each row's
        :meth:`draw`, then the batch built at once by the ``initial_state`` formula, where there is one."""
        draws = np.array([self.draw(rng) for rng in rngs], dtype=np.float64).reshape(len(rngs), -1)
        step = self._compiled if self._compiled is not None else self.episode_step()
        return draws if step.build is None else step.build(draws, step.parameters)

    def episode_step(self) -> CompiledStep:
        """The driver of the next episode(s), with the task's parameters as they are now: the
        compiled one, or the numpy reference driver without numba, with ``MECH_ENVS_FAST=0``, or
        where the task's formulas do not compile."""
        step = task_layer.compiled_step(self) if fast_path.ENABLED else None
        return step if step is not None else task_layer.reference_step(self)

    def physical_control(self, action: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The physical control (..., c) the task applies for clipped action(s) (..., m) at state(s)
        (..., n): its ``control`` formula on numpy columns (e.g. for a thrust's impulse)."""
        return task_layer.physical_control(self, action, state)

    # ----- the picture's trail -------------------------------------------------------------------
    def trail_states(self) -> np.ndarray:
        """The episode's latest states (k, n), oldest first, up to :attr:`trail_length`: what a picture
        draws as the trail; empty without a render_mode, or where a frame is drawn from a state alone."""
        return np.array(self._trail) if self._trail else np.zeros((0, self.system.state_dim))

    def _shown(self) -> None:
        """After a reset or step: keep the state for the trail and show it in the window."""
        if self.render_mode is None:
            return
        if self.trail_length:
            self._trail.append(self._state.copy())
        if self.render_mode == "human":
            self.render()

    # ----- pickling ------------------------------------------------------------------------------
    def __getstate__(self):
        # the episode's driver is rebuilt on unpickling (the reference driver's closures do not pickle),
        # and the one-row batches the kernels step in place are views that pickling would copy apart
        state = self.__dict__.copy()
        for name in ("_compiled", "_window", "_state_rows", "_memory", "_start_invariants"):
            state.pop(name, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._window, self._compiled = None, None
        self._memory, self._start_invariants = {}, {}
        if (
            self._state is not None and "_memory_rows" in state
        ):  # an episode under way: its views again
            self._compiled = self.episode_step()
            layout = self._compiled.layout
            self._state_rows = self._state.reshape(1, -1)
            self._memory, self._start_invariants = (
                layout.memory_views(self._memory_rows[0]),
                layout.start_views(self._start_rows[0]),
            )

    # ----- the Gymnasium API ----------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A float64 copy of the physical state, shape ``(n,)``."""
        if self._state is None:
            raise RuntimeError("call reset() before reading the state")
        return self._state.copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"state", *self.episode_parameters}
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; known: {['state', *self.episode_parameters]}"
            )
        if "state" in options and all(name in self._memory for name in self.episode_parameters):
            # a replayed state keeps the episode parameters (e.g. the target) it was reached with
            parameters = {name: float(self._memory[name]) for name in self.episode_parameters}
        else:
            parameters = self.sample_episode(self.np_random)
        for name in self.episode_parameters:
            if name in options:
                parameters[name] = self.check_episode_parameter(name, options[name])
        # chosen first: the episode's driver also builds its initial state (the initial_state formula)
        previous, self._compiled = self._compiled, self.episode_step()
        try:
            state = (
                self.system.validate_state(options["state"])
                if "state" in options
                else self.sample_state(self.np_random)
            )
        except Exception:
            self._compiled = previous  # a refused reset leaves the episode as it was
            raise
        compiled = self._compiled
        layout = compiled.layout
        # one-row batches that the kernels step in place: self._state, and the dicts of views below
        self._state = np.array(state, dtype=np.float64)
        self._state_rows = self._state.reshape(1, -1)
        self._memory_rows = np.zeros((1, len(layout.memory)))
        for name, value in parameters.items():
            self._memory_rows[0, layout.memory.index(name)] = value
        self._start_rows = np.empty((1, layout.start_width))
        out = np.empty((layout.width, 1))
        compiled.begin(
            self._state_rows, self._memory_rows, self._start_rows, compiled.parameters, out
        )
        self._memory, self._start_invariants = (
            layout.memory_views(self._memory_rows[0]),
            layout.start_views(self._start_rows[0]),
        )
        self.use_episode(self._memory)
        self._trail = deque(maxlen=self.trail_length)
        self._shown()
        observation, _, _, info = layout.single(out, reset=True)
        return observation, info

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        compiled = self._compiled
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            a = self._shaped_action(a)
        out = np.empty((compiled.layout.width, 1))
        if compiled.step(
            self._state_rows,
            self._memory_rows,
            self._start_rows,
            a.reshape(1, -1),
            compiled.parameters,
            out,
        ):
            raise ValueError(f"action must be finite, got {a}")
        observation, reward, terminated, info = compiled.layout.single(out)
        if (
            self.render_mode is not None and not info["numerical_error"]
        ):  # a discarded step shows nothing new
            self._shown()
        return observation, reward, terminated, False, info

    def _shaped_action(self, a: np.ndarray) -> np.ndarray:
        """``a`` with the action space's shape (a scalar or flat array of the right size is reshaped)."""
        if a.shape != self.action_space.shape and not (a.size == self.action_dim and a.ndim <= 1):
            raise ValueError(
                f"action must have shape {self.action_space.shape}, got shape {a.shape}"
            )
        return a.reshape(self.action_space.shape)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                'render() called without a render_mode; pass render_mode="rgb_array" or "human" to gym.make'
            )
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        frame = self.render_frame(self._state)
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            from mech_envs.render.canvas import Window

            self._window = Window(
                type(self).__name__, frame.shape[1], frame.shape[0], self.metadata["render_fps"]
            )
        self._window.show(frame)
        return None

    def close(self):
        if self._window is not None:
            self._window.close()
            self._window = None


def _generate_constructor(cls) -> None:
    """``cls.__init__`` from ``cls.arguments``: each checked and set as an attribute, then
    :meth:`MechEnv.setup`; its signature (for ``help``) and the docstring's ``{arguments}`` table."""
    declared = cls.arguments
    names = [a.name for a in declared]

    def __init__(self, *args, render_mode: str | None = None, **kwargs):
        if len(args) > len(declared):
            raise TypeError(
                f"{cls.__name__}() takes at most {len(declared)} positional arguments, got {len(args)}"
            )
        for name, value in zip(names, args):
            if name in kwargs:
                raise TypeError(f"{cls.__name__}() got multiple values for argument {name!r}")
            kwargs[name] = value
        unknown = sorted(set(kwargs) - set(names))
        if unknown:
            raise TypeError(
                f"{cls.__name__}() got unexpected keyword arguments {unknown}; its arguments: {names + ['render_mode']}"
            )
        for argument in declared:
            setattr(
                self,
                argument.name,
                argument.check(argument.name, kwargs.get(argument.name, argument.default)),
            )
        self.setup(render_mode)

    parameters = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    parameters += [
        inspect.Parameter(a.name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=a.default)
        for a in declared
    ]
    parameters.append(
        inspect.Parameter(
            "render_mode", inspect.Parameter.KEYWORD_ONLY, default=None, annotation="str | None"
        )
    )
    __init__.__signature__ = inspect.Signature(parameters)
    __init__.__qualname__ = f"{cls.__qualname__}.__init__"
    __init__.__doc__ = f"The arguments of {cls.__name__} (the Arguments table of its docstring)."
    cls.__init__ = __init__
    if cls.__doc__ and "{arguments}" in cls.__doc__:
        cls.__doc__ = cls.__doc__.replace(
            "{arguments}", task_layer.arguments_table(declared).replace("\n", "\n    ")
        )
