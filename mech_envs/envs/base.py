"""What every mech_envs task shares: action mapping, substepped integration, reset, checks, render.

A task subclass supplies a :class:`~mech_envs.systems.base.System` and the task hooks
(:meth:`MechEnv.sample_state`, :meth:`MechEnv.observe`, :meth:`MechEnv.reward`, ...).  The hooks
that map states to observations, controls and rewards are batched over leading axes, so a
vector env can call the very same functions on ``(B, n)`` arrays.  A task may also provide its
whole step and reset compiled (:meth:`MechEnv.compiled_step`, :mod:`mech_envs.envs.compiled`),
which then runs instead of the hooks, with the hooks as its tested reference.
"""

from __future__ import annotations

import inspect
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np

from mech_envs import arrays, validation
from mech_envs import fast as fast_path
from mech_envs.envs import task as task_layer
from mech_envs.envs.compiled import CompiledStep
from mech_envs.systems.base import System, relative_drift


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

    #: a task written once (:mod:`mech_envs.envs.task`): its constructor arguments, generated into
    #: ``__init__`` and the docstring's ``{arguments}`` table, and its records; its formulas are
    #: static methods.  None: a task of hooks (below).
    arguments: tuple[task_layer.Argument, ...] | None = None
    layout: task_layer.TaskLayout | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "arguments" in cls.__dict__ and cls.arguments is not None:
            _generate_constructor(cls)

    def setup(self) -> None:
        """A task written once: build ``self.system`` from the arguments (already attributes),
        call :meth:`start_env`, then set the spaces and the record's derived values."""
        raise NotImplementedError

    def start_env(self, system: System, render_mode: str | None) -> None:
        """:meth:`__init__` of a task written once (its arguments give ``dt`` and ``substeps``)."""
        MechEnv.__init__(self, system, dt=self.dt, substeps=self.substeps, max_control=None, render_mode=render_mode)

    def __init__(self, system: System, *, dt: float, substeps: int, max_control, render_mode: str | None = None):
        self.system = system
        self.dt = validation.positive("dt", dt)
        self.substeps = validation.integer_at_least("substeps", substeps, 1)
        if max_control is not None:
            self.max_control = np.broadcast_to(np.asarray(max_control, dtype=np.float64), (self.action_dim,)).copy()
            if not np.all(np.isfinite(self.max_control) & (self.max_control >= 0)):
                raise ValueError(f"the control limit must be finite and >= 0, got {max_control!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.action_dim,), dtype=np.float32)
        self._state: np.ndarray | None = None
        self._memory: dict[str, np.ndarray] = {}
        self._start_invariants: dict[str, np.ndarray] = {}
        self._window = None
        self._derived: list[tuple[tuple, dict[str, np.ndarray]]] = []  # MechEnv.derived's memo
        self._compiled: CompiledStep | None = None  # the compiled step of the current episode(s), chosen at reset
        self._trail: deque = deque()

    # ----- task hooks ---------------------------------------------------------------------
    @property
    def action_dim(self) -> int:
        """Number of action components (defaults to the system's control dimension)."""
        return self.system.control_dim

    def sample_state(self, rng: np.random.Generator) -> np.ndarray:
        """The initial state distribution (one state, float64)."""
        if self.layout is not None:
            return self.sample_states([rng])[0]
        raise NotImplementedError

    def sample_states(self, rngs) -> np.ndarray:
        """Initial states of several episodes, one generator each, ``(len(rngs), n)``: :meth:`sample_state`
        of each by default.  A task written once draws each row (:meth:`draw`) and builds the
        batch at once with its ``initial_state`` formula, where it has one."""
        if self.layout is None:
            return np.stack([self.sample_state(rng) for rng in rngs])
        draws = np.array([self.draw(rng) for rng in rngs], dtype=np.float64).reshape(len(rngs), -1)
        step = self._compiled if self._compiled is not None else self.episode_step()
        return draws if step.build is None else step.build(draws, step.parameters)

    def draw(self, rng: np.random.Generator):
        """A task written once: the random numbers of one start (the state itself where the task has
        no ``initial_state`` formula, else its draws record ``layout.draws``)."""
        raise NotImplementedError

    def physical_control(self, action: np.ndarray, state: np.ndarray) -> np.ndarray:
        """The physical control (..., c) the task applies for clipped action(s) (..., m) at state(s)
        (..., n): its ``control`` formula on numpy columns (e.g. for a thrust's impulse)."""
        if self.layout is None:
            return self.control(action, state)
        return task_layer.physical_control(self, action, state)

    def episode_step(self) -> CompiledStep | None:
        """The step of the next episode(s): the compiled driver of a task written once (its numpy
        reference driver without numba, with ``MECH_ENVS_FAST=0``, or where its formulas do not
        compile); for a task of hooks its :meth:`compiled_step`, or None (the hooks)."""
        if self.layout is None:
            return self.compiled_step() if fast_path.ENABLED else None
        step = task_layer.compiled_step(self) if fast_path.ENABLED else None
        return step if step is not None else task_layer.reference_step(self)

    #: names of the task attributes drawn anew each episode (e.g. ``("target",)``); see
    #: :meth:`sample_episode`.  They travel in the episode's memory, one value per row, and
    #: :meth:`use_episode` binds them before the batched hooks run, so a vector env keeps one per
    #: sub-env while the hooks simply read ``self.target``.
    episode_parameters: tuple[str, ...] = ()

    def sample_episode(self, rng: np.random.Generator) -> dict[str, float]:
        """Draw the episode parameters, before the initial state; none by default."""
        return {}

    def check_episode_parameter(self, name: str, value) -> float:
        """Validate an episode parameter given as ``reset(options={name: value})``."""
        return float(value)

    def use_episode(self, memory: dict[str, np.ndarray]) -> None:
        """Bind the episode parameters held in ``memory`` as the task's attributes."""
        for name in self.episode_parameters:
            setattr(self, name, memory[name])

    def observe(self, state: np.ndarray) -> np.ndarray:
        """Observation(s) of state(s) (..., n) -> (..., d), before clipping to the space."""
        raise NotImplementedError

    def control(self, action: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Physical control from a clipped action: ``action * max_control`` by default."""
        return action * self.max_control

    def reward(self, previous: np.ndarray, state: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reward(s) of the transition and its named terms."""
        raise NotImplementedError

    def initial_memory(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Per-episode task bookkeeping at reset (e.g. the worst error so far); none by default.

        Memory is an explicit, batched value rather than attributes of the env, so that a vector
        env keeps one row per sub-env and resets rows independently.
        """
        return {}

    def update_memory(self, memory: dict[str, np.ndarray], state: np.ndarray) -> dict[str, np.ndarray]:
        """Bookkeeping after a step reached ``state``."""
        return memory

    def record_action(self, memory: dict[str, np.ndarray], action: np.ndarray) -> dict[str, np.ndarray]:
        """Bookkeeping of the clipped action(s) a step applies (e.g. the Δv or fuel it spends), before
        :meth:`update_memory`; none by default.  Batched like the other hooks, so that a vector env
        keeps it per row (an override of ``step`` would not be seen by the vector envs)."""
        return memory

    def is_terminal(self, state: np.ndarray, memory: dict[str, np.ndarray]) -> np.ndarray:
        """Task failure or completion (terminates the episode); never by default."""
        return np.zeros(state.shape[:-1], dtype=bool)

    def numerically_bad(self, state: np.ndarray) -> np.ndarray:
        """States the integrator cannot be trusted on; non-finite ones by default."""
        return ~arrays.all_finite(state)

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """The system's invariants of state(s), reported in ``info`` with their drift since reset:
        :meth:`System.invariants` (a task may hand it what it computed for the step already).  A
        function of the state alone: at reset it runs before the episode parameters are bound."""
        return self.system.invariants(state)

    def task_info(self, state: np.ndarray, memory: dict[str, np.ndarray], terminated: np.ndarray) -> dict[str, np.ndarray]:
        """Extra per-step information of the task (e.g. ``is_success``), batched."""
        return {}

    def render_frame(self, state: np.ndarray) -> np.ndarray:
        """An ``(H, W, 3) uint8`` picture of a state."""
        raise NotImplementedError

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

    def compiled_step(self) -> CompiledStep | None:
        """The fast path of the whole step — control, integration, reward, memory, termination,
        observation and info — and of a reset after its draws, as compiled calls
        (:mod:`mech_envs.envs.compiled`), built from the task's current parameters; None (the default)
        runs the hooks above, which are its reference.  The single env asks for it at every reset
        (a parameter changed mid-episode takes effect at the next), the vector envs at every reset of
        all rows and the SB3 adapter's ``set_attr``.  A subclass that overrides a hook gets None
        (:meth:`hooks_as_in`)."""
        return None

    #: the hooks a compiled step stands for: a subclass that overrides any of them gets the hooks, not
    #: its parent's kernel (see :meth:`hooks_as_in`)
    compiled_hooks = ("control", "reward", "record_action", "update_memory", "initial_memory", "is_terminal", "numerically_bad",
                      "invariants", "observe", "task_info", "use_episode", "transition", "batched_info", "_observation")

    def hooks_as_in(self, cls: type, *helpers: str) -> bool:
        """Whether this env runs ``cls``'s hooks and the task ``helpers`` they call (e.g. a reward's
        ``potential``), none of them overridden in a subclass or set on the instance: the condition for
        using ``cls``'s compiled step, which stands for them."""
        key = (type(self), cls, helpers)
        same = _SAME_HOOKS.get(key)
        if same is None:
            names = frozenset(self.compiled_hooks + helpers)
            same = _SAME_HOOKS[key] = names if all(getattr(type(self), n) is getattr(cls, n) for n in names) else frozenset()
        return bool(same) and self.__dict__.keys().isdisjoint(same)

    def derived(self, name: str, state: np.ndarray, compute) -> np.ndarray:
        """``compute(state)``, computed once per state: for a quantity that several hooks of one
        transition need (``reward``, ``is_terminal``, ``task_info`` and ``observe`` all see the new
        state; ``reward`` and ``control`` see the previous one too).  It must be a function of the
        state alone, not of episode parameters, and callers must not change the array in place (copy
        what leaves the env).

        Keyed on the state's bytes, not on the array object: a vector env resets rows of its state
        array in place between hooks.  The two latest states are kept — a transition's previous and
        new state — and compared byte for byte (a memcmp; hashing 200 kB would cost more).
        """
        key = (state.shape, state.tobytes())
        for entry_key, values in self._derived:
            if entry_key == key:
                break
        else:
            values = {}
            self._derived = [self._derived[-1], (key, values)] if self._derived else [(key, values)]
        value = values.get(name)
        if value is None:
            value = values[name] = compute(state)
        return value

    def __getstate__(self):
        # the episode's step is rebuilt on unpickling (the reference driver's closures do not pickle),
        # and the one-row batches the kernels step in place are views that pickling would copy apart
        state = self.__dict__.copy()
        for name in ("_compiled", "_window", "_state_rows", "_memory", "_start_invariants"):
            state.pop(name, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._window, self._compiled = None, None
        self._memory, self._start_invariants = {}, {}
        if self._state is not None and "_memory_rows" in state:  # a compiled episode: its views again
            self._compiled = self.episode_step()
            layout = self._compiled.layout
            self._state_rows = self._state.reshape(1, -1)
            self._memory, self._start_invariants = layout.memory_views(self._memory_rows[0]), layout.start_views(self._start_rows[0])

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
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: {['state', *self.episode_parameters]}")
        if "state" in options and all(name in self._memory for name in self.episode_parameters):
            # a replayed state keeps the episode parameters (e.g. the target) it was reached with
            parameters = {name: self._memory[name] for name in self.episode_parameters}
        else:
            parameters = self.sample_episode(self.np_random)
        for name in self.episode_parameters:
            if name in options:
                parameters[name] = self.check_episode_parameter(name, options[name])
        # chosen first: the episode's compiled step also builds its initial state where a task's
        # sample_states has that arithmetic compiled (the gravitation tasks)
        previous, self._compiled = self._compiled, self.episode_step()
        try:
            state = self.system.validate_state(options["state"]) if "state" in options else self.sample_state(self.np_random)
        except Exception:
            self._compiled = previous  # a refused reset leaves the episode as it was
            raise
        if self._compiled is not None:
            return self._reset_compiled(state, parameters)
        self._trail = deque(maxlen=self.trail_length)
        self._state = state
        self._start_invariants = self.invariants(self._state)
        self._memory = {**{k: np.asarray(v, dtype=np.float64) for k, v in parameters.items()}, **self.initial_memory(self._state)}
        self.use_episode(self._memory)
        self._shown()
        return self._observation(self._state), self._info(self._state, {}, False)

    def _reset_compiled(self, state: np.ndarray, parameters: dict[str, float]):
        """The rest of :meth:`reset` through the task's compiled ``begin``: the hooks' results (to ~1e-15)."""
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
        compiled.begin(self._state_rows, self._memory_rows, self._start_rows, compiled.parameters, out)
        self._memory, self._start_invariants = layout.memory_views(self._memory_rows[0]), layout.start_views(self._start_rows[0])
        self.use_episode(self._memory)
        self._trail = deque(maxlen=self.trail_length)
        self._shown()
        observation, _, _, info = layout.single(out, reset=True)
        return observation, info

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        if self._compiled is not None:
            return self._step_compiled(action)
        action = self.check_action(action)
        state, memory, reward, terminated, bad, terms = self.transition(self._state, self._memory, action)
        self._state, self._memory = state, memory
        if bad:  # the step was discarded: no reward terms, the last good state stays
            return self._observation(state), 0.0, True, False, self._info(state, {}, True, numerical_error=True)
        self._shown()
        return self._observation(state), float(reward), bool(terminated), False, self._info(state, terms, terminated)

    def _step_compiled(self, action):
        """:meth:`step` through the task's compiled step: the same results as the hooks (to ~1e-15)."""
        compiled = self._compiled
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            a = self._shaped_action(a)
        out = np.empty((compiled.layout.width, 1))
        if compiled.step(self._state_rows, self._memory_rows, self._start_rows, a.reshape(1, -1), compiled.parameters, out):
            raise ValueError(f"action must be finite, got {a}")
        observation, reward, terminated, info = compiled.layout.single(out)
        if self.render_mode is not None and not info["numerical_error"]:  # a discarded step shows nothing new
            self._shown()
        return observation, reward, terminated, False, info

    # ----- the batched step core, shared with mech_envs.vector and mech_envs.sb3 --------------
    def transition(self, state: np.ndarray, memory: dict[str, np.ndarray], action: np.ndarray):
        """One control step of state(s) ``(..., n)`` under clipped action(s) ``(..., m)``.

        Returns ``(state, memory, reward, terminated, numerical_error, terms)``, all batched over the
        leading axes.  Where the step left the state numerically bad, that row keeps its previous
        state and memory, gets reward 0 and ``terminated = numerical_error = True``: no NaN escapes.
        """
        self.use_episode(memory)
        new = self.system.integrate(state, self.control(action, state), self.dt, self.substeps)
        bad = np.asarray(self.numerically_bad(new))
        any_bad = bool(bad.any())
        if any_bad:
            new = np.where(bad[..., None], state, new)
        reward, terms = self.reward(state, new, action)
        updated = self.update_memory(self.record_action(memory, action), new)
        if any_bad:
            updated = {k: np.where(_expand(bad, v), memory[k], v) for k, v in updated.items()}
            reward = np.where(bad, 0.0, reward)
        terminated = np.asarray(self.is_terminal(new, updated)) | bad
        return new, updated, reward, terminated, bad, terms

    def batched_info(self, state, memory, start_invariants, terms, terminated, numerical_error) -> dict[str, np.ndarray]:
        """The step information of state(s) ``(..., n)``, one array per key with the leading axes:
        ``numerical_error``, ``reward_<term>``, the invariants, their ``<name>_drift`` relative to
        ``start_invariants`` (the values at reset), then :meth:`task_info`."""
        self.use_episode(memory)
        info: dict[str, Any] = {"numerical_error": numerical_error}
        info.update({f"reward_{k}": v for k, v in terms.items()})
        now = self.invariants(state)
        drift = relative_drift(now, start_invariants, self.system.vector_invariants)
        # copies of what tasks hand over: their values may be the episode memory's or a memo's
        # (MechEnv.derived), and the caller owns what info holds (it may keep or change it)
        info.update({k: np.array(v) for k, v in now.items()})
        info.update({f"{k}_drift": v for k, v in drift.items()})
        info.update({k: np.array(v) for k, v in self.task_info(state, memory, terminated).items()})
        return info

    def check_action(self, action) -> np.ndarray:
        """The action as float64 in ``[-1, 1]``: ValueError on a wrong shape or NaN/inf."""
        a = self._shaped_action(np.asarray(action, dtype=np.float64))
        if not np.isfinite(a).all():  # the array methods: a third of np.all's and np.clip's call overhead
            raise ValueError(f"action must be finite, got {a}")
        return a.clip(-1.0, 1.0)

    def _shaped_action(self, a: np.ndarray) -> np.ndarray:
        """``a`` with the action space's shape (a scalar or flat array of the right size is reshaped)."""
        if a.shape != self.action_space.shape and not (a.size == self.action_dim and a.ndim <= 1):
            raise ValueError(f"action must have shape {self.action_space.shape}, got shape {a.shape}")
        return a.reshape(self.action_space.shape)

    def _observation(self, state: np.ndarray) -> np.ndarray:
        low, high = self._observation_bounds()
        return self.observe(state).clip(low, high).astype(np.float32)

    def _observation_bound(self) -> float:
        """The observation space's upper bound, as one number for a compiled step (its last component:
        the pendulum's unit vector takes ±1 before it)."""
        return float(self.observation_space.high[-1])

    def _observation_bounds(self):
        """The observation space's bounds, as two numbers where they are the same for every component:
        clipping a (B, d) batch to (d,) bounds runs B inner loops of d, to numbers one loop."""
        low, high = self.observation_space.low, self.observation_space.high
        if np.all(low == low.flat[0]) and np.all(high == high.flat[0]):
            return low.flat[0], high.flat[0]
        return low, high

    def _info(self, state: np.ndarray, terms: dict, terminated, numerical_error: bool = False) -> dict[str, Any]:
        """:meth:`batched_info` of the one state, scalars as Python floats and bools."""
        info = self.batched_info(state, self._memory, self._start_invariants, terms, np.asarray(terminated), np.asarray(numerical_error))
        return {k: _scalar(v) for k, v in info.items()}

    def render(self):
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; pass render_mode="rgb_array" or "human" to gym.make')
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        frame = self.render_frame(self._state)
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            from mech_envs.render.canvas import Window

            self._window = Window(type(self).__name__, frame.shape[1], frame.shape[0], self.metadata["render_fps"])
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
            raise TypeError(f"{cls.__name__}() takes at most {len(declared)} positional arguments, got {len(args)}")
        for name, value in zip(names, args):
            if name in kwargs:
                raise TypeError(f"{cls.__name__}() got multiple values for argument {name!r}")
            kwargs[name] = value
        unknown = sorted(set(kwargs) - set(names))
        if unknown:
            raise TypeError(f"{cls.__name__}() got unexpected keyword arguments {unknown}; its arguments: {names + ['render_mode']}")
        for argument in declared:
            setattr(self, argument.name, argument.check(argument.name, kwargs.get(argument.name, argument.default)))
        self.setup(render_mode)

    parameters = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    parameters += [inspect.Parameter(a.name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=a.default) for a in declared]
    parameters.append(inspect.Parameter("render_mode", inspect.Parameter.KEYWORD_ONLY, default=None, annotation="str | None"))
    __init__.__signature__ = inspect.Signature(parameters)
    __init__.__qualname__ = f"{cls.__qualname__}.__init__"
    __init__.__doc__ = f"The arguments of {cls.__name__} (the Arguments table of its docstring)."
    cls.__init__ = __init__
    if cls.__doc__ and "{arguments}" in cls.__doc__:
        cls.__doc__ = cls.__doc__.replace("{arguments}", task_layer.arguments_table(declared).replace("\n", "\n    "))


# MechEnv.hooks_as_in, once per (class, task class, helpers): the names to check on the instance, or
# an empty set where the class overrides one
_SAME_HOOKS: dict[tuple, frozenset] = {}


def _scalar(value):
    """A 0-d array or numpy scalar as the Python float/bool/int it holds; arrays unchanged."""
    if isinstance(value, np.ndarray):
        return value.item() if value.ndim == 0 else value
    return value.item() if isinstance(value, np.generic) else value


def _expand(mask: np.ndarray, value: np.ndarray) -> np.ndarray:
    """``mask`` (leading axes) with trailing unit axes to broadcast against ``value``."""
    return mask.reshape(mask.shape + (1,) * (np.ndim(value) - mask.ndim))
