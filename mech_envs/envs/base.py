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
from collections.abc import Mapping

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation, variation
from mech_envs import fast as fast_path
from mech_envs.envs import task as task_layer
from mech_envs.envs.compiled import FIRST_TERM, NO_PUSH, CompiledStep
from mech_envs.systems.base import System


class MechEnv(gym.Env):
    """Base class of the mech_envs tasks (not registered itself).

    Finite actions outside ``[-1, 1]`` are clipped; NaN/inf or wrongly shaped actions raise
    ``ValueError``.  A step that leaves the state non-finite (or that a task flags as numerically
    untrustworthy), or whose reward is not finite, ends the episode with ``terminated=True``,
    ``info["numerical_error"]=True`` and reward 0.0, and keeps the last good state, so no NaN ever
    reaches an observation or a reward.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    #: simulated time per second of video: ``metadata["render_fps"] = playback_speed / dt``, so that
    #: a video of the frames (Gymnasium's RecordVideo) plays at real time (1.0) or this speed-up
    playback_speed: float = 1.0
    #: the unit of the time shown in a frame's caption
    time_unit: str = "s"

    #: how many of the episode's latest states :meth:`trail_states` keeps for the picture (kept only
    #: with a render_mode: a frame can be drawn only then)
    trail_length: int = 0

    #: the task's constructor arguments, generated into ``__init__`` and the docstring's
    #: ``{arguments}`` table (:mod:`mech_envs.envs.task`), and its records; its formulas are static methods
    arguments: tuple[task_layer.Argument, ...] = ()
    layout: task_layer.TaskLayout | None = None

    #: the randomised physics of each challenge preset (``randomize`` ranges: argument -> (low,
    #: high)), chosen per task to make physical sense; :mod:`mech_envs.challenges` adds the noise,
    #: delays, failures and pushes every task shares
    challenge_ranges: dict[str, dict] = {}

    #: ``split="test"``: argument name -> relative width ``w`` of its held-out box ``nominal (1 ± w)``,
    #: from which a test episode draws it outside its training range (mech_envs.variation.split_ranges)
    test_widths: dict[str, float] = {}

    #: names of the task attributes drawn anew each episode (e.g. ``("target",)``); see
    #: :meth:`sample_episode`.  They travel in the episode's memory, one value per row, where the
    #: formulas read them (``m[M.target]``); :meth:`use_episode` binds them as attributes for the picture.
    episode_parameters: tuple[str, ...] = ()

    #: ``(e, d)`` where the episode parameters are a formula of the generator's next ``e`` uniform
    #: numbers and the start's draws of the ``d`` after them (:meth:`episode_of_uniforms`,
    #: :meth:`draws_of_uniforms`, on arrays of rows): a vector env then takes each resetting row's
    #: numbers in one call and maps every row at once, and :meth:`sample_episode` and :meth:`draw`
    #: are derived from them.  None: those two are the task's own Python, called per row.
    uniform_draws: tuple[int, int] | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "arguments" in cls.__dict__:
            _generate_constructor(cls)

    def __new__(cls, *args, **kwargs):
        # the one place where arguments choose a task's class (a layout of its own: an asymmetric
        # top's invariants, other masses' in the three-body tasks, a user's model); positional
        # arguments count as their names, as the constructor takes them
        named = cls.resolve(dict(zip((a.name for a in cls.arguments), args)) | kwargs)
        chosen = cls.variant(named)
        return super().__new__(chosen if issubclass(chosen, cls) else cls)

    @classmethod
    def resolve(cls, arguments: dict) -> dict:
        """The constructor's arguments by name as the task reads them: as given, unless the task
        takes a reference that stands for some of them (a user system's importable definition,
        which keeps a registered spec serialisable: :class:`~mech_envs.envs.lagrangian_env.LagrangianEnv`)."""
        return arguments

    @classmethod
    def variant(cls, arguments: dict) -> type:
        """The class whose layout the constructor's ``arguments`` (by name, as given) need: this
        one, unless a task has variants (a different set of invariants, say)."""
        return cls

    def setup(self, render_mode: str | None) -> None:
        """Build ``self.system`` from the arguments (already attributes), call :meth:`start_env`,
        then set the observation space and the record's derived values."""
        raise NotImplementedError

    def start_env(self, system: System, render_mode: str | None) -> None:
        """The part of the construction every task shares (``dt`` and ``substeps`` are its arguments)."""
        self.system = system
        self.dt = validation.positive("dt", self.dt)
        self.substeps = validation.integer_at_least("substeps", self.substeps, 1)
        if render_mode is not None:
            validation.one_of("render_mode (or None)", render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        # an instance's own rate: it follows this env's dt (class metadata stays the default)
        self.metadata = {**type(self).metadata, "render_fps": self.playback_speed / self.dt}
        self._render_steps = 0
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.action_dim,), dtype=np.float32)
        self._state: np.ndarray | None = None
        self._memory: dict[str, np.ndarray] = {}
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
        if self.uniform_draws is None:
            raise NotImplementedError
        return self.draws_of_uniforms(rng.random((1, self.uniform_draws[1])))[0]

    def sample_episode(self, rng: np.random.Generator) -> dict[str, float]:
        """Draw the episode parameters, before the initial state; none by default."""
        if self.uniform_draws is None:
            return {}
        units = rng.random((1, self.uniform_draws[0]))
        return {name: float(v[0]) for name, v in self.episode_of_uniforms(units).items()}

    def episode_of_uniforms(self, units: np.ndarray) -> dict[str, np.ndarray]:
        """The episode parameters of ``k`` episodes (name -> ``(k,)``) from their uniform numbers
        ``units`` ``(k, e)`` (:attr:`uniform_draws`)."""
        raise NotImplementedError

    def draws_of_uniforms(self, units: np.ndarray) -> np.ndarray:
        """The draws ``(k, d')`` of ``k`` starts (as :meth:`draw` returns one) from their uniform
        numbers ``units`` ``(k, d)`` (:attr:`uniform_draws`)."""
        raise NotImplementedError

    def check_episode_parameter(self, name: str, value) -> float:
        """Validate an episode parameter given as ``reset(options={name: value})``: by default any
        finite number."""
        return validation.in_range(f'options["{name}"]', value, -np.inf, np.inf)

    def use_episode(self, memory: dict[str, np.ndarray]) -> None:
        """Bind the episode parameters held in ``memory`` as the task's attributes (for the picture)."""
        for name in self.episode_parameters:
            setattr(self, name, memory[name])

    # ----- what may vary per episode (mech_envs.variation, mech_envs.challenges) ----------------
    def new_channel(self, rows: int) -> challenges.Channel:
        """The challenge's per-step state of ``rows`` episodes of this env; its drifting slots are
        the randomised scalar arguments held in the record as themselves."""
        randomization = self.randomization
        slots = []
        if randomization is not None:
            slots = [
                int(s[0]) for s in randomization.slots.values() if s is not None and s.size == 1
            ]
        return challenges.Channel(
            self.challenge, rows, self.action_dim, self.observation_space, slots
        )

    def variable_arguments(self) -> dict[str, int]:
        """The names ``randomize`` and ``options["parameters"]`` may vary, each with its width (1 for
        a number): the numeric arguments but ``dt`` and ``substeps``."""
        return variation.numeric_arguments(type(self))

    #: optional: ``derived(arguments) -> {name: value}``, a static method giving the record's
    #: entries (and attributes) that the set-up derives from the arguments (a dict name -> value);
    #: where a task has it, a vector env's rows that draw those arguments need no set-up each
    derived = None

    def set_derived(self) -> None:
        """Set the entries :attr:`derived` gives from the arguments as attributes (a task's
        ``setup`` calls it).  An entry that is not a finite number is the arguments' fault (extreme
        but valid values overflow or underflow together, as 1e300 m of length squared): the
        constructor refuses them naming them, not a step later."""
        values = self.derived(self.__dict__)
        for name, value in values.items():
            numbers = np.asarray(value)
            if numbers.dtype.kind not in "fiuc":  # None, a string: nothing to overflow
                continue
            if not np.all(np.isfinite(numbers)):
                shown = numbers.item() if numbers.ndim == 0 else validation.shown(value)
                raise FloatingPointError(f"{name}, derived from them, is {shown}")
        self.__dict__.update(values)

    def episode_arguments(self, values: Mapping) -> dict:
        """The constructor arguments of an episode whose varied names have ``values`` (the names are
        the arguments themselves by default; a task may vary finer names, a model's symbols say)."""
        return dict(values)

    def nominal_value(self, name: str):
        """The constructor's value of a name :meth:`variable_arguments` lists."""
        return self.nominal[name]

    def render_frame(self, state: np.ndarray) -> np.ndarray:
        """An ``(H, W, 3) uint8`` picture of a state (without its caption: :meth:`picture`)."""
        raise NotImplementedError

    def caption_numbers(self, state: np.ndarray, memory: dict) -> list[str]:
        """The caption's lines after the task and time: the task's key numbers at ``state``, with
        the episode's ``memory`` (e.g. the Δv used so far; empty where none is at hand)."""
        return []

    def caption_title(self) -> str:
        """The caption's first words: the task's name (its class's, without ``Env``)."""
        return type(self).__name__.removesuffix("Env")

    def picture(
        self, state: np.ndarray, time: float | None = None, memory: dict | None = None
    ) -> np.ndarray:
        """What ``render()`` returns: :meth:`render_frame` with a caption on top — the task, the
        episode time ``time`` (omitted when None) and :meth:`caption_numbers`."""
        from mech_envs.render.text import draw_caption

        frame = self.render_frame(state)
        title = self.caption_title()
        if time is not None:
            title += f"   t = {time:.4g} {self.time_unit}".rstrip()
        draw_caption(frame, [title, *self.caption_numbers(state, memory or {})])
        return frame

    # ----- starts, the driver, the control ------------------------------------------------------
    def sample_state(self, rng: np.random.Generator) -> np.ndarray:
        """One initial state (float64): :meth:`sample_states` of one generator."""
        return self.sample_states([rng])[0]

    def sample_states(self, rngs) -> np.ndarray:
        """Initial states of several episodes, one generator each, ``(len(rngs), n)``: each row's
        :meth:`draw`, then the batch built at once by the ``initial_state`` formula, where there is one."""
        draws = np.array([self.draw(rng) for rng in rngs], dtype=np.float64).reshape(len(rngs), -1)
        return self.built_states(draws)

    def built_states(self, draws: np.ndarray, columns: np.ndarray | None = None) -> np.ndarray:
        """Initial states ``(k, n)`` from the draws ``(k, d)`` of :meth:`draw`, each row with its
        parameter record (``columns`` (P, k); default: this env's): the ``initial_state`` formula,
        where there is one, else the draws themselves."""
        step = self._compiled if self._compiled is not None else self.episode_step()
        if step.build is None:
            return draws
        # C order, as every kernel call takes it (a column pick p[:, rows] is F, a split of the
        # uniforms a view: each another compile)
        columns = step.columns(draws.shape[0]) if columns is None else np.ascontiguousarray(columns)
        return step.build(np.ascontiguousarray(draws), columns)

    def given_state(self, state) -> np.ndarray:
        """A start state given as ``options["state"]``, as a float64 copy, validated by the system.  A
        finite but huge state may overflow in the system's own checks (a quaternion's norm of 1e300):
        the check then refuses the inf it computes, without numpy's overflow warning."""
        with np.errstate(over="ignore"):
            return self.system.validate_state(state)

    def episode_step(self) -> CompiledStep:
        """The driver of the next episode(s), with the task's parameters as they are now: the
        compiled one, or the numpy reference driver without numba, with ``MECH_ENVS_FAST=0``,
        where the task's formulas do not compile, or standing in while they compile on their first
        use (:mod:`mech_envs.background`: the first step after they are ready runs them)."""
        step = task_layer.compiled_step(self) if fast_path.ENABLED else None
        if step is not None:
            return step
        return task_layer.reference_step(self, stands_in_for=task_layer.compiling(self))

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
        for name in ("_compiled", "_window", "_state_rows", "_memory"):
            state.pop(name, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._window, self._compiled = None, None
        self._memory = {}
        if (
            self._state is not None and "_memory_rows" in state
        ):  # an episode under way: its views again
            self._compiled = self.episode_step()
            layout = self._compiled.layout
            self._state_rows = self._state.reshape(1, -1)
            self._memory = layout.memory_views(self._memory_rows[0])

    # ----- the Gymnasium API ----------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A float64 copy of the physical state, shape ``(n,)``."""
        if self._state is None:
            raise RuntimeError("call reset() before reading the state")
        return self._state.copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = reset_options(options, ("state", "parameters", *self.episode_parameters))
        # a refused reset leaves the episode as it was: its values, attributes (which only the
        # episode's values change) and driver
        attributes = variation.public_state(self) if self._varies(options) else None
        before = (attributes, self._varied, self._episode_values, self._compiled)
        try:
            self._vary(options)
            if "state" in options and all(n in self._memory for n in self.episode_parameters):
                # a replayed state keeps the episode parameters (e.g. the target) it was reached with
                parameters = {name: float(self._memory[name]) for name in self.episode_parameters}
            else:
                parameters = self.sample_episode(self.np_random)
            for name in self.episode_parameters:
                if name in options:
                    parameters[name] = self.check_episode_parameter(name, options[name])
            # chosen first: the episode's driver also builds its initial state (initial_state)
            self._compiled = self.episode_step()
            compiled = self._compiled
            layout = compiled.layout
            memory_rows = episode_memory(layout, parameters, 1)
            if "state" in options:
                state = self.given_state(options["state"])
                check_starts(compiled, state.reshape(1, -1), memory_rows)
            else:
                state = self.sample_state(self.np_random)
        except Exception:
            attributes, self._varied, self._episode_values, self._compiled = before
            if attributes is not None:
                self.__dict__.update(attributes)
            raise
        # one-row batches that the kernels step in place: self._state, and the dicts of views below
        self._state = np.array(state, dtype=np.float64)
        self._state_rows = self._state.reshape(1, -1)
        self._memory_rows = memory_rows
        self._start_rows = np.empty((1, layout.start_width))
        out = np.empty((layout.width, 1))
        compiled.begin(
            self._state_rows, self._memory_rows, self._start_rows, compiled.parameters, out
        )
        self._memory = layout.memory_views(self._memory_rows[0])
        self.use_episode(self._memory)
        self._trail = deque(maxlen=self.trail_length)
        self._render_steps = 0
        self._shown()
        observation, _, _, info = layout.single(out, reset=True)
        if self._episode_values is not None:
            info["parameters"] = variation.as_info(self._episode_values)
        if self._channel is not None:  # its key is the episode's last draw
            self._channel.start([0], [self.np_random], compiled.parameters)
            seen = self._channel.shown([0], observation[None])[0]
            if self._channel.challenge.corrupts_observations:
                info["true_observation"] = observation
            observation = seen
        return observation, info

    def _varies(self, options: dict) -> bool:
        """Whether a reset with ``options`` sets argument values (:meth:`_vary`): randomize's, given
        ones, or the nominal ones again after an episode of other values."""
        return self.randomization is not None or "parameters" in options or self._varied

    def _vary(self, options: dict) -> None:
        """The episode's argument values (``randomize``'s draws, ``options["parameters"]``), set up on
        a copy of the env and, once that has succeeded, taken as this env's own attributes."""
        if not self._varies(options):
            return
        randomization = self.randomization
        replay = "state" in options and self._episode_values is not None
        if replay:  # a replayed state keeps the values its episode was reached with
            values = dict(self._episode_values)
        elif randomization is not None:
            values = randomization.draw(self.np_random)
        else:
            values = {}
        if "parameters" in options:
            values.update(variation.check_given(self, options["parameters"]))
        episode = variation.episode_env(self, values)  # raises before this env has changed
        if "parameters" in options:  # exact values are tried as the constructor's are
            check_arguments_run(episode, options["parameters"])
        self.__dict__.update(variation.public_state(episode))
        self._varied = bool(values)
        self._episode_values = values if (values or randomization is not None) else None

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        compiled = self._compiled
        if compiled.stands_in_for is not None and compiled.stands_in_for.done():
            compiled = self._compiled = task_layer.taken_over(self, compiled)
        try:  # the hot path is this conversion alone; what is not numbers raises, and is told why
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            a = self._checked_action(action)
        if a.shape != self.action_space.shape:
            a = self._checked_action(action)
        out = np.empty((compiled.layout.width, 1))
        channel = self._channel
        if channel is None:
            delivered, push = a.reshape(1, -1), NO_PUSH
        else:  # a refused action must leave the challenge's state as it was
            if not np.isfinite(a).all():
                raise ValueError(f"action must be finite, got {a}")
            delivered, push = channel.act(a.reshape(1, -1))
            push = NO_PUSH if push is None else push
        if compiled.step(
            self._state_rows,
            self._memory_rows,
            self._start_rows,
            delivered,
            push,
            compiled.parameters,
            out,
        ):
            raise ValueError(f"action must be finite, got {a}")
        observation, reward, terminated, info = compiled.layout.single(out)
        if self._episode_values is not None:
            info["parameters"] = variation.as_info(self._episode_values)
        if channel is not None:
            seen = channel.observe(observation[None])[0]
            if channel.challenge.corrupts_observations:
                info["true_observation"] = observation
            observation = seen
            channel.drift(compiled.parameters)
            channel.advance()
        if (
            self.render_mode is not None and not info["numerical_error"]
        ):  # a discarded step shows nothing new
            self._render_steps += 1
            self._shown()
        return observation, reward, terminated, False, info

    def linearize(
        self, state=None, action=None, step: float = 1e-4
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` of the env's discrete step about ``state`` (default: the current one) and
        ``action`` (default: zero): ``x' ≈ x'* + A (x - x*) + B (a - a*)``, the state in its own
        units (``state``'s labels: ``env.system.state_labels``), the action normalised to
        [-1, 1] as ``step`` takes it, over the episode's physics (its record and memory; no
        challenge).  The step's own Jacobian: central differences of the compiled step (its
        RK4 substeps and projections), Richardson-extrapolated (an error of order step⁴ times the
        state's scale), every perturbed step run at once in one batch.  LQR and iLQR designs
        start here (:func:`scipy.linalg.solve_discrete_are`)."""
        if self._state is None:
            raise RuntimeError("call reset() before linearize()")
        compiled = self._compiled
        x0 = self._state.copy() if state is None else self.given_state(state)
        n, m = x0.size, self.action_dim
        a0 = np.zeros(m) if action is None else self._checked_action(action).astype(np.float64)
        # rows: for each of two step sizes h and h/2, each state then each action component
        # perturbed up and down
        h = step * np.maximum(1.0, np.abs(np.concatenate([x0, np.ones(m)])))
        sizes = (h, 0.5 * h)
        k = 2 * (n + m)
        states = np.repeat(x0[None], 2 * k, axis=0)
        actions = np.repeat(a0[None], 2 * k, axis=0)
        for level, size in enumerate(sizes):
            for i in range(n + m):
                for sign, row in ((1.0, 2 * i), (-1.0, 2 * i + 1)):
                    r = level * k + row
                    if i < n:
                        states[r, i] += sign * size[i]
                    else:
                        actions[r, i - n] += sign * size[i]
        memory = np.repeat(self._memory_rows, 2 * k, axis=0)
        start = np.repeat(self._start_rows, 2 * k, axis=0)
        out = np.empty((compiled.layout.width, 2 * k))
        compiled.step(states, memory, start, actions, NO_PUSH, compiled.columns(2 * k), out)
        slopes = []
        for level, size in enumerate(sizes):
            after = states[level * k : (level + 1) * k]
            slopes.append((after[0::2] - after[1::2]) / (2 * size[:, None]))
        jacobian = (4 * slopes[1] - slopes[0]) / 3  # (n + m, n): one input's column per row
        return jacobian[:n].T.copy(), jacobian[n:].T.copy()

    def _checked_action(self, action) -> np.ndarray:
        """``action`` as float64 with the action space's shape (a scalar or flat array of the right size
        is reshaped); a TypeError where it is not real numbers, a ValueError where its shape is wrong."""
        shape = self.action_space.shape
        expected = f"an array of shape {shape} of numbers in [-1, 1]"
        a = validation.real_array("action", action, expected)
        if a.shape != shape and not (a.size == self.action_dim and a.ndim <= 1):
            raise ValueError(f"action must have shape {shape}, got shape {a.shape}")
        return a.reshape(shape)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn(
                'render() called without a render_mode; pass render_mode="rgb_array" or "human" to gym.make'
            )
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        frame = self.picture(self._state, self._render_steps * self.dt, self._memory)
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


def reset_options(options, known) -> dict:
    """``reset``'s ``options`` as a dict: None is no options; a TypeError for anything but a mapping
    with string keys, a ValueError naming the unknown ones and the ``known`` ones."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(
            f"reset options must be a dict with keys from {list(known)}, got {validation.shown(options)}"
        )
    unknown = [key for key in options if key not in known]
    if unknown:
        raise ValueError(f"unknown reset options {sorted(map(str, unknown))}; known: {list(known)}")
    return options


def episode_memory(layout, parameters: dict, rows: int) -> np.ndarray:
    """The packed memory ``(rows, M)`` of new episodes: zeros, and each episode parameter's values
    (one per row) in its column."""
    memory = np.zeros((rows, len(layout.memory)))
    for name, values in parameters.items():
        memory[:, layout.memory.index(name)] = values
    return memory


def check_starts(
    compiled: CompiledStep, states: np.ndarray, memory: np.ndarray, columns=None
) -> None:
    """Refuse given start states ``(k, n)`` (``options["state"]``) at which the task's observation is
    undefined: finite, but so large that it computes NaN there (inf - inf in an orbit's elements).
    A state merely too large for float32 (an observation of inf) is kept: its first step is then
    numerically bad, and ends the episode as such.  The start is tried on copies."""
    layout = compiled.layout
    start = np.empty((states.shape[0], layout.start_width))
    out = np.empty((layout.width, states.shape[0]))
    # the reference driver's numpy overflows on such states: the check below says what matters
    with np.errstate(over="ignore", invalid="ignore"):
        if columns is None:
            columns = compiled.columns(states.shape[0])
        compiled.begin(states.copy(), memory.copy(), start, np.ascontiguousarray(columns), out)
    undefined = np.any(np.isnan(out[layout.observation_rows]), axis=0)
    if undefined.any():
        raise ValueError(
            f'options["state"]: the task cannot start at state row(s) {np.flatnonzero(undefined).tolist()[:10]}: '
            "its observation is NaN there (entries too large)"
        )


def check_arguments_run(env: MechEnv, given: dict) -> None:
    """Refuse arguments (``given``, by name) that each pass their own check but at which the task
    cannot run: extreme values can break the formulas together (a subnormal spin rate, an incline of
    5e-324 m divide an observation or reward into inf).  One start, drawn with a generator of its
    own (seed 0), and one zero-action step, both on copies, must give a finite observation and
    reward, or a step the driver flags as numerically bad for its state (not for a non-finite
    reward: its terms must be finite).  Nothing of the env's own is consumed."""
    if not given:  # the declared defaults: the tests hold them
        return
    try:
        with np.errstate(all="ignore"):  # the reference driver's numpy, at such values
            compiled = env.episode_step()
            layout = compiled.layout
            rng = np.random.default_rng(0)
            memory = episode_memory(layout, env.sample_episode(rng), 1)
            states = env.sample_states([rng])
            start = np.empty((1, layout.start_width))
            out = np.empty((layout.width, 1))
            compiled.begin(states, memory, start, compiled.parameters, out)
            usable = bool(np.all(np.isfinite(out[layout.observation_rows])))
            if usable:
                action = np.zeros((1, env.action_dim))
                compiled.step(states, memory, start, action, NO_PUSH, compiled.parameters, out)
                # the terms as the reward formula gave them: a non-finite reward is a bad step
                # to the driver (reward 0.0), but at a start it says the arguments break it
                terms = out[FIRST_TERM : FIRST_TERM + len(layout.terms), 0]
                observation, reward, _, info = layout.single(out)
                scored = bool(np.all(np.isfinite(terms)))
                usable = scored and (
                    info["numerical_error"]
                    or (bool(np.all(np.isfinite(observation))) and np.isfinite(reward))
                )
    except (ArithmeticError, ValueError) as error:  # numpy's uniform over a range beyond float64
        raise ValueError(
            f"{type(env).__name__}: the arguments {validation.shown(given, 200)} cannot start an "
            f"episode: {error}"
        ) from None
    if not usable:
        raise ValueError(
            f"{type(env).__name__}: the arguments {validation.shown(given, 200)} give a non-finite "
            "observation or reward at a start: a value out of the range the task can run in"
        )


def _generate_constructor(cls) -> None:
    """``cls.__init__`` from ``cls.arguments``: each checked and set as an attribute, then
    :meth:`MechEnv.setup`; its signature (for ``help``) and the docstring's ``{arguments}`` table."""
    declared = cls.arguments
    names = [a.name for a in declared]

    def __init__(
        self,
        *args,
        render_mode: str | None = None,
        randomize=None,
        challenge="none",
        split="train",
        **kwargs,
    ):
        if len(args) > len(declared):
            raise TypeError(
                f"{cls.__name__}() takes at most {len(declared)} positional arguments, got {len(args)}"
            )
        for name, value in zip(names, args):
            if name in kwargs:
                raise TypeError(f"{cls.__name__}() got multiple values for argument {name!r}")
            kwargs[name] = value
        kwargs = type(self).resolve(kwargs)
        unknown = [name for name in kwargs if name not in names]
        if unknown:  # Python's own wording first: libraries match it (TorchRL's GymEnv retries
            # gym.make without frameskip= on "unexpected keyword argument 'frameskip'")
            also = f" (and {', '.join(map(repr, unknown[1:]))})" if unknown[1:] else ""
            raise TypeError(
                f"{cls.__name__}.__init__() got an unexpected keyword argument {unknown[0]!r}"
                f"{also}; its arguments: {names + ['render_mode', 'randomize', 'challenge', 'split']}"
            )
        self.randomization, self._varied, self._episode_values = None, False, None
        self._channel = None
        try:  # numpy's overflow in a check or in setup is the arguments' fault, not the task's
            with np.errstate(over="raise"):
                for argument in declared:
                    setattr(
                        self,
                        argument.name,
                        argument.check(argument.name, kwargs.get(argument.name, argument.default)),
                    )
                # the constructor's values, before setup derives from them: each episode's start
                self.nominal = {a.name: getattr(self, a.name) for a in declared}
                self.setup(render_mode)
        except ArithmeticError as error:
            raise ValueError(
                f"{cls.__name__}: the arguments {validation.shown(kwargs, 200)} are out of the range "
                f"the task can be set up in ({error})"
            ) from None
        check_arguments_run(self, kwargs)
        self.challenge_name, self.challenge = challenges.resolve(challenge)
        if isinstance(randomize, str):  # a preset's physics alone, without its noise
            validation.one_of("randomize", randomize, challenges.PRESET_NAMES)
            chosen = variation.preset_ranges(self, randomize)
        elif randomize is None or isinstance(randomize, Mapping):
            chosen = randomize or {}
        else:
            raise TypeError(
                "randomize must be None, a preset's name or a dict of argument name -> (low, high), "
                f"got {validation.shown(randomize)}"
            )
        ranges = {**variation.preset_ranges(self, self.challenge_name), **chosen}
        self.randomize, self.split = randomize, validation.one_of("split", split, variation.SPLITS)
        exclude = None
        if self.split == "test":
            ranges, exclude = variation.split_ranges(self, ranges)
        if ranges:
            self.randomization = variation.Randomization(
                self, ranges, check_arguments_run, exclude=exclude
            )
        if self.challenge.active:
            self._channel = self.new_channel(1)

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
    parameters.append(
        inspect.Parameter(
            "randomize",
            inspect.Parameter.KEYWORD_ONLY,
            default=None,
            annotation="dict | str | None",
        )
    )
    parameters.append(
        inspect.Parameter(
            "challenge", inspect.Parameter.KEYWORD_ONLY, default="none", annotation="str | dict"
        )
    )
    parameters.append(
        inspect.Parameter(
            "split", inspect.Parameter.KEYWORD_ONLY, default="train", annotation="str"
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
