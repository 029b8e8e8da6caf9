"""LagrangianEnv: a Gymnasium env from a :class:`~mech_envs.lagrangian.LagrangianModel` (or a
:class:`~mech_envs.lagrangian.HamiltonianModel`) and a task spec.

The user writes T and V (or H; sympy), says which coordinates are actuated and how hard, what state to
reach, what ends an episode and how to score it; the env is a task written once
(:mod:`mech_envs.envs.task`) like every registered one: the model's equations of motion, energy and
conserved momenta are generated as formulas (:meth:`LagrangianModel.generated`, cached on disk),
and the task's reward, termination, success and observation are formulas over the model's records.
So it runs on the compiled driver (single env, native vector env, SB3 adapter) and on the numpy
reference driver, as the built-in envs do.  ``mech_envs.lagrangian.register`` gives it an id.
Needs sympy (``pip install "mech_envs[lagrangian]"``); the registered built-in envs do not.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Mapping

import gymnasium as gym
import numpy as np
import sympy as sp

from mech_envs import validation
from mech_envs.envs.base import MechEnv
from mech_envs.envs.task import Argument, TaskLayout, fields, timing
from mech_envs.formula import formula, where
from mech_envs.render.canvas import Canvas
from mech_envs.render.lagrangian_family import draw_dials
from mech_envs.systems.lagrangian_model import (  # LagrangianModel: for the docstring's example
    LagrangianModel,  # noqa: F401
    MechanicalModel,
)

#: where the zero of an angular coordinate points in the picture (the angle grows counterclockwise)
ZERO_DIRECTIONS = {"down": -np.pi / 2, "up": np.pi / 2, "right": 0.0, "left": np.pi}
REWARDS = ("quadratic", "alive")
ENTRY_POINT = "mech_envs.envs.lagrangian_env:LagrangianEnv"
#: the task arguments that ``randomize`` and ``options["parameters"]`` may vary, beside the model's
#: symbols (not ``max_episode_steps``: a vector env truncates every row at the same length)
VARIABLE = (
    "max_force",
    "target",
    "state_cost",
    "action_cost",
    "tolerance",
    "success_tolerance",
    "initial_state",
    "initial_noise",
    "velocity_scale",
    "obs_bound",
)


_UNSET = object()


def _model(name, value):
    if not isinstance(value, MechanicalModel):
        raise TypeError(
            f"{name} must be a LagrangianModel or a HamiltonianModel, got {type(value).__name__}"
        )
    return value


def _as_is(name, value):
    return value


def _drawing(name, value):
    if value is None or callable(value):
        return value
    if isinstance(value, str):
        module, colon, attr = value.partition(":")
        if colon and module and attr:
            return value  # resolved when a frame is drawn: the spec stays JSON, the env pickles
    raise TypeError(
        f"{name} must be None, a function drawing(canvas, q, parameters) or a 'module:attr' "
        f"reference to one, got {value!r}"
    )


def _resolve_drawing(reference: str):
    module, _, attr = reference.partition(":")
    try:
        drawing = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"drawing: cannot import {reference!r} ({error})") from None
    if not callable(drawing):
        raise TypeError(f"drawing: {reference!r} is not a function, got {drawing!r}")
    return drawing


def _choice(options):
    def check(name, value):
        if value not in options:
            raise ValueError(f"{name} must be one of {list(options)}, got {value!r}")
        return value

    return check


def _per_component(name: str, value, length: int) -> np.ndarray:
    arr = (
        np.broadcast_to(np.asarray(value, dtype=np.float64), (length,)).copy()
        if np.ndim(value) == 0
        else np.array(value, dtype=np.float64)
    )
    if arr.shape != (length,) or not np.all(np.isfinite(arr)):
        raise ValueError(
            f"{name} must be a finite number or a sequence of {length} finite numbers, got {value!r}"
        )
    return arr


class LagrangianEnv(MechEnv):
    r"""Drive any Lagrangian system to a target state with bounded generalised forces.

    ## Description
    The equations of motion are Lagrange's, ``d/dt (∂L/∂q') - ∂L/∂q = Q - ∂F/∂q'``, derived
    symbolically from the model's T, V (and U, F) by :class:`~mech_envs.lagrangian.LagrangianModel`,
    generated as compiled formulas and integrated by RK4 in the state ``x = (q, q')`` (plus ``t`` if
    L depends on time explicitly, starting at 0).  For a
    :class:`~mech_envs.lagrangian.HamiltonianModel` they are Hamilton's, ``q' = ∂H/∂p``,
    ``p' = -∂H/∂q - ∂F/∂q' + Q``, in the state ``x = (q, p)``: read ``p`` for ``q'`` below.

    ## Action Space
    ``Box(-1, 1, (m,), float32)``: the generalised forces on the ``actuated`` coordinates (then the
    accelerations of driven coordinates), ``control = action * max_force`` in the coordinates'
    conjugate units (N for lengths, N·m for angles).

    ## Observation Space
    ``Box(-obs_bound, obs_bound, (d,), float32)`` (clipped): for each coordinate, ``(cos q, sin q)`` if it
    is in ``angular``, else ``q - q*``; then ``q' / velocity_scale`` (``p / velocity_scale``) for
    every coordinate.

    ## Rewards
    With ``e = x - x*`` (angle errors wrapped to (-π, π]) and ``W = diag(state_cost)``:

    * ``reward="quadratic"``: ``r = -(eᵀ W e + action_cost |action|²)``, for tasks without a failure state;
    * ``reward="alive"``: ``r = 1 - min(sqrt(eᵀ W e) / tolerance, 1) - action_cost |action|²``,
      CartPole's shape: positive while the episode lasts, so that failing early never pays.

    ## Starting State
    ``initial_state`` (default: the target) plus noise uniform in ``±initial_noise`` per component.

    ## Episode End
    Terminated when a coordinate leaves its ``bounds``, when the ``terminate`` condition (a sympy
    relation in the coordinates, e.g. ``sp.Abs(theta) > 0.2``) holds, or on numerical trouble;
    truncated after ``max_episode_steps``.  ``info["is_success"]``: ``|e_i| < success_tolerance_i`` for
    every state component at that step (and not terminated).

    ## Rendering
    ``render_mode="rgb_array"`` (or ``"human"``) draws one dial per coordinate, or, with
    ``drawing=``, the system's own picture: the function gets a 400 × 400
    :class:`~mech_envs.render.canvas.Canvas` whose world half-width is ``drawing_extent``, the
    coordinates by name and the parameters by symbol name, and draws with the canvas' ``line``,
    ``polyline``, ``polygon`` and ``disc``; the caption is added over it.  A pendulum of length
    ``l`` from the angle ``theta`` (zero hanging down)::

        def draw_pendulum(canvas, q, parameters):
            bob = parameters["l"] * np.array([np.sin(q["theta"]), -np.cos(q["theta"])])
            canvas.line((0.0, 0.0), bob, (60, 60, 60), 3)
            canvas.disc(bob, 10, (200, 70, 50))

    Given as ``"module:attr"`` it is imported when the first frame is drawn, and the spec stays
    JSON (``gym.spec(id).to_json()``).

    ## Info
    ``energy`` (T + V + U₀, or H: a force acts, so it is reported, not checked), the conserved
    momenta ``p_<q>`` (a HamiltonianModel's by their own names) of the cyclic coordinates no control
    or friction acts on (with their drift since reset), ``is_success``.

    ## Arguments
    {arguments}

    ``model`` aside, a sequence argument has one entry per state component (2n), per coordinate
    (``bounds``, ``zero_direction``: dicts keyed by coordinate) or per control (``max_force``).

    ``randomize`` and ``reset(options={"parameters": ...})`` vary the model's symbols by name
    (``randomize={"m": (0.8, 1.2)}`` for ``sp.Symbol("m")``; a value against the symbol's declared
    assumptions, ``m <= 0`` for ``positive=True`` say, is refused, a range reaching it at
    construction) and the numeric arguments
    ``max_force, target, state_cost, action_cost, tolerance, success_tolerance, initial_state,
    initial_noise, velocity_scale`` (a vector argument as wide as it was given; a range of
    ``obs_bound`` is refused: every episode shares the observation space).  A vector env writes a
    symbol's value into each row's record; the drawn values are ``info["parameters"]``.

    ## Version History
    * v1: compiled formulas generated from the model; termination, success, the alive reward,
      registration (``mech_envs.lagrangian.register``), the picture's zero directions.
    * v0: initial version (numpy hooks over a lambdified system).

    ## References
    Goldstein, *Classical Mechanics* (3rd ed.) §1.3-1.6 (constraints, generalised coordinates and
    forces, Lagrange's equations from T and V, velocity-dependent potentials and Rayleigh's
    dissipation function in §1.5), §2.6 (cyclic coordinates and their conserved
    momenta), §8.1 (the Legendre transform to H and Hamilton's equations); Arnold, *Mathematical
    Methods of Classical Mechanics* §13-15.

    >>> import sympy as sp
    >>> t = sp.symbols("t"); theta = sp.Function("theta")(t)
    >>> model = LagrangianModel(T=theta.diff(t)**2 / 2, V=-9.81 * sp.cos(theta), coordinates=[theta], time=t)
    >>> env = LagrangianEnv(model, max_force=2.0, angular=[theta], target=[np.pi, 0.0])
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((3,), (1,))
    """

    arguments = (
        Argument(
            "model",
            None,
            "a :class:`~mech_envs.lagrangian.LagrangianModel` or :class:`~mech_envs.lagrangian.HamiltonianModel`",
            _model,
            "-",
        ),
        Argument(
            "parameters", None, "``{symbol: value}`` for the model's parameters", _as_is, "{}"
        ),
        Argument(
            "actuated",
            None,
            "coordinates that receive a generalised force",
            _as_is,
            "all free coordinates",
        ),
        Argument(
            "max_force", 1.0, "force limit(s) at ``|action| = 1`` (scalar or per control)", _as_is
        ),
        Argument("target", None, "x* = (q*, q'*), length 2n", _as_is, "zeros"),
        Argument("state_cost", None, "diagonal of W, length 2n", _as_is, "1 on q, 0.1 on q'"),
        Argument("action_cost", 0.01, "weight of ``|action|²``", validation.at_least_zero),
        Argument(
            "reward",
            "quadratic",
            '``"quadratic"`` or ``"alive"`` (Rewards)',
            _choice(REWARDS),
            '"quadratic"',
        ),
        Argument(
            "tolerance",
            1.0,
            "the alive reward's scale of ``sqrt(eᵀ W e)``",
            validation.greater_than_zero,
        ),
        Argument(
            "bounds", None, "``{coordinate: (low, high)}``: leaving them terminates", _as_is, "none"
        ),
        Argument(
            "terminate",
            None,
            "a sympy condition in the coordinates that terminates",
            _as_is,
            "none",
        ),
        Argument(
            "success_tolerance",
            None,
            "per state component, for ``is_success``",
            _as_is,
            "0.1 on q, 0.5 on q'",
        ),
        Argument("angular", (), "coordinates that are angles", _as_is),
        Argument(
            "zero_direction",
            "down",
            "where an angle's zero points in the picture: one of "
            "``down, up, right, left``, or a dict per coordinate",
            _as_is,
            '"down"',
        ),
        Argument(
            "drawing",
            None,
            "the system's picture: ``drawing(canvas, q, parameters)`` draws the coordinates ``q``"
            " (a dict by name) with the parameters (a dict by symbol name) on a"
            " :class:`~mech_envs.render.canvas.Canvas` (world units, origin at the centre, y up), or"
            ' a ``"module:attr"`` reference to such a function (Rendering)',
            _drawing,
            "dials",
        ),
        Argument(
            "drawing_extent",
            1.0,
            "half-width of the drawing's view, in the model's length units",
            validation.greater_than_zero,
        ),
        Argument("initial_state", None, "the start's centre, length 2n", _as_is, "target"),
        Argument("initial_noise", 0.1, "the start's half-width, per state component", _as_is),
        Argument("velocity_scale", 1.0, "observation scale of q'", validation.greater_than_zero),
        Argument("obs_bound", 10.0, "observation clip", validation.greater_than_zero),
        Argument(
            "max_episode_steps",
            200,
            "episode length (the env truncates itself)",
            validation.integer(1),
        ),
        *timing(0.05),
    )

    @classmethod
    def resolve(cls, arguments: dict) -> dict:
        """``model`` given as a ``"module:attr"`` reference (:func:`referenced`) stands for the
        arguments it names; the other arguments given go over them."""
        model = arguments.get("model")
        if not isinstance(model, str):
            return arguments
        return {**referenced(model), **{k: v for k, v in arguments.items() if k != "model"}}

    @classmethod
    def variant(cls, arguments: dict) -> type:
        """The model's own task class (its records and generated formulas), chosen by the arguments
        that shape it: ``model``, ``actuated``, ``terminate`` and ``angular``, by name whether given
        by position or keyword (:meth:`MechEnv.__new__`); a model's class is itself."""
        if cls is not LagrangianEnv:
            return cls
        return _task_class(
            _model("model", arguments.get("model")),
            arguments.get("actuated"),
            arguments.get("terminate"),
            arguments.get("angular", ()),
        )

    def __reduce__(self):
        # the model's task class is made at run time: rebuild through LagrangianEnv, then the state
        return _rebuild, (self._given,), self.__dict__

    def __copy__(self):
        # a shallow copy (an episode's set-up copy, mech_envs.variation): the same task class and
        # attributes, not the rebuild that __reduce__ gives pickling (the model's key and a setup)
        episode = object.__new__(type(self))
        episode.__dict__.update(self.__dict__)
        return episode

    # ----- what may vary per episode (mech_envs.variation) ------------------------------------
    @property
    def parameters(self) -> dict:
        """The model's ``{symbol: value}``: as given until :meth:`setup`, then the system's (the
        episode's, where a reset varies the symbols: the env takes its set-up copy's system).  Not
        an entry of the instance's ``__dict__``: nothing derives from it but the system and the
        record's ``param_<name>`` slots, so that ``randomize`` writes a symbol into its slot per row
        (:class:`mech_envs.variation.Randomization`) instead of setting up a copy for each."""
        given = self.__dict__.get("_parameters", _UNSET)
        if given is not _UNSET:
            return given
        return dict(self.system.parameters)

    @parameters.setter
    def parameters(self, value) -> None:
        self.__dict__["_parameters"] = value

    def variable_arguments(self) -> dict[str, int]:
        """The names ``randomize`` and ``options["parameters"]`` may vary: the model's parameter
        symbols by name (``"m"`` for ``sp.Symbol("m")``, width 1) and the numeric task arguments
        (:data:`VARIABLE`; a vector one as wide as the constructor gave it, a default of None as wide as
        the default it stands for).  A symbol named like a task argument is not varied: the name is
        the argument's (rename the symbol)."""
        widths = {name: 1 for name in self._varied_symbols()}
        for name in VARIABLE:
            value = self.nominal_value(name)
            widths[name] = 1 if np.ndim(value) == 0 else int(np.size(value))
        return widths

    def _symbols(self) -> dict:
        """The model's parameter symbols by name, in the record's order."""
        return self.model.parameters_by_name()

    def _varied_symbols(self) -> dict:
        """The symbols :meth:`variable_arguments` names: those not named like a task argument."""
        return {k: v for k, v in self._symbols().items() if k not in _ARGUMENT_NAMES}

    def episode_arguments(self, values: Mapping) -> dict:
        """The constructor arguments of an episode: the symbols' values merged over the constructor's
        ``parameters``, the task arguments as themselves."""
        symbols = self._varied_symbols()
        out = {name: value for name, value in values.items() if name not in symbols}
        varied = {symbols[name]: float(value) for name, value in values.items() if name in symbols}
        if varied:
            out["parameters"] = {**dict(self.nominal["parameters"] or {}), **varied}
        return out

    def nominal_value(self, name: str):
        """A symbol's value in the constructor's ``parameters``; a task argument's constructor value
        (a vector one as a float array, a default of None as the array it stands for)."""
        symbols = self._varied_symbols()
        if name in symbols:
            return float(dict(self.nominal["parameters"] or {})[symbols[name]])
        value = self.nominal[name]
        if value is None:
            value = self._default(name, self.nominal)
        return float(value) if np.ndim(value) == 0 else np.asarray(value, dtype=np.float64)

    def _default(self, name: str, arguments: Mapping) -> np.ndarray:
        """What a vector argument of None stands for, given the other ``arguments``."""
        n = len(self.model.coordinates)
        if name == "target":
            return np.zeros(2 * n)
        if name == "state_cost":
            return np.concatenate([np.ones(n), np.full(n, 0.1)])
        if name == "success_tolerance":
            return np.concatenate([np.full(n, 0.1), np.full(n, 0.5)])
        if name == "initial_state":  # the target's
            target = arguments["target"]
            return self._default("target", arguments) if target is None else target
        raise KeyError(name)

    def setup(self, render_mode):
        model = self.model
        self._given = {a.name: getattr(self, a.name) for a in self.arguments} | {
            "render_mode": render_mode
        }
        system = model.to_system(self.parameters or {}, actuated=self.actuated)
        self.__dict__.pop(
            "_parameters", None
        )  # set up: `parameters` reads the system's from now on
        if system.control_dim == 0:
            raise ValueError(
                "actuated must name at least one coordinate (or the model must have a driven one): the env needs an action"
            )
        n = len(model.coordinates)
        self.n = n
        self.start_env(system, render_mode)
        for q in self.angular:
            if q not in model.coordinates:
                raise ValueError(
                    f"angular coordinate {q!r} is not one of the coordinates {model.coordinates}"
                )
        parameters = [system.parameters[symbol] for symbol in self._symbols().values()]
        for name, value in zip(self._symbols(), parameters):
            setattr(self, f"param_{name}", value)  # the record's first slots, in this order
        self.max_force = _per_component("max_force", self.max_force, system.control_dim)
        if np.any(self.max_force < 0):
            raise ValueError(f"the control limit must be finite and >= 0, got {self.max_force}")
        given = {
            name: getattr(self, name) for name in ("target", "state_cost", "success_tolerance")
        }
        for name, value in given.items():
            setattr(
                self,
                name,
                self._default(name, given) if value is None else _per_component(name, value, 2 * n),
            )
        if np.any(self.state_cost < 0):
            raise ValueError(f"state_cost must be >= 0, got {self.state_cost}")
        self.alive = float(self.reward == "alive")
        self.low, self.high = np.full(n, -np.inf), np.full(n, np.inf)
        for q, (low, high) in dict(self.bounds or {}).items():
            if q not in model.coordinates:
                raise ValueError(f"bounds: {q!r} is not one of the coordinates {model.coordinates}")
            if not float(low) < float(high):
                raise ValueError(
                    f"bounds of {q!r} must be (low, high) with low < high, got {(low, high)!r}"
                )
            i = model.coordinates.index(q)
            self.low[i], self.high[i] = float(low), float(high)
        self.initial_state = (
            self.target.copy()
            if self.initial_state is None
            else _per_component("initial_state", self.initial_state, 2 * n)
        )
        self.initial_noise = _per_component("initial_noise", self.initial_noise, 2 * n)
        if np.any(self.initial_noise < 0):
            raise ValueError(f"initial_noise must be >= 0, got {self.initial_noise}")
        lowest = self.initial_state[:n] - self.initial_noise[:n]
        highest = self.initial_state[:n] + self.initial_noise[:n]
        for i in np.flatnonzero((lowest < self.low) | (highest > self.high)).tolist():
            raise ValueError(  # else an episode would end at its first step
                f"bounds of {model.coordinates[i]} ({self.low[i]:g}, {self.high[i]:g}) must contain the "
                f"start: initial_state ± initial_noise spans [{lowest[i]:g}, {highest[i]:g}]"
            )
        model.check_mass_matrix(self.initial_state, system.parameters, "the start state")
        directions = (
            self.zero_direction
            if isinstance(self.zero_direction, Mapping)
            else {q: self.zero_direction for q in model.coordinates}
        )
        for q, direction in directions.items():
            if direction not in ZERO_DIRECTIONS:
                raise ValueError(
                    f"zero_direction must be one of {list(ZERO_DIRECTIONS)}, got {direction!r} for {q!r}"
                )
        self._zero_angles = np.array(
            [ZERO_DIRECTIONS[directions.get(q, "down")] for q in model.coordinates]
        )
        shape, space = (self.layout.observation._size,), getattr(self, "observation_space", None)
        if not (  # an episode's set-up copy keeps the env's space where its bound is the same
            isinstance(space, gym.spaces.Box)
            and space.shape == shape
            and np.all(space.high == np.float32(self.obs_bound))
            and np.all(space.low == -np.float32(self.obs_bound))
        ):
            self.observation_space = gym.spaces.Box(
                -self.obs_bound, self.obs_bound, shape, dtype=np.float32
            )
        centre = np.append(self.initial_state, 0.0)  # the time slot, whether or not L has one
        rates = np.empty(len(centre))
        with np.errstate(all="ignore"):  # a singular mass matrix divides by zero
            # the generated rates read the model's parameters alone, the record's first slots
            type(self).rates(centre, np.zeros(system.control_dim), np.array(parameters), rates)
        if not np.all(np.isfinite(rates[: 2 * n])):  # the mass matrix is regular (checked above)
            raise ValueError(
                f"the rates at the start state {self.initial_state.tolist()} with the "
                f"parameters {validation.shown({str(k): v for k, v in system.parameters.items()}, 120)} "
                f"are not finite: {model.described} is singular there (a 1/q, say); move initial_state or "
                "choose other parameters"
            )
        if (
            self.spec is None
        ):  # an env built directly: a spec that rebuilds it (env checkers make a second one)
            given = {k: v for k, v in self._given.items() if k != "render_mode"}
            self.spec = gym.envs.registration.EnvSpec(
                f"mech_envs/Lagrangian-{type(self).key}-v1",
                entry_point=ENTRY_POINT,
                max_episode_steps=self.max_episode_steps,
                kwargs=given,
            )

    def draw(self, rng):
        # arguments and the class alone: a vector env's row may bind the names it varies (a symbol
        # "n", say) as attributes of a copy of the env to draw its start
        x = (
            self.initial_state
            + rng.uniform(-1.0, 1.0, len(self.initial_state)) * self.initial_noise
        )
        return np.append(x, 0.0) if self._time_slot else x

    def error(self, state: np.ndarray) -> np.ndarray:
        """``x - x*`` over (q, q') with angle errors wrapped to (-π, π]; (..., 2n)."""
        e = np.asarray(state)[..., : 2 * self.n] - self.target
        wrapped = np.pi - np.mod(np.pi - e, 2 * np.pi)
        angular = np.array([q in self.angular for q in self.model.coordinates] + [False] * self.n)
        return np.where(angular, wrapped, e)

    def step(self, action):
        obs, reward, terminated, _, info = super().step(action)
        truncated = bool(self._memory["steps"] >= self.max_episode_steps) and not terminated
        return obs, reward, terminated, truncated, info

    def render_frame(self, state):
        """The ``drawing`` given (Rendering); else one dial per coordinate: a hand at angle q from the
        coordinate's zero direction for angles, a bar of length q - q* otherwise; the target in red."""
        if self.drawing is not None:
            drawing = (
                _resolve_drawing(self.drawing) if isinstance(self.drawing, str) else self.drawing
            )
            canvas = Canvas(400, 400, extent=self.drawing_extent)
            names = [q.func.__name__ for q in self.model.coordinates]
            parameters = {str(k): float(v) for k, v in self.system.parameters.items()}
            drawing(canvas, dict(zip(names, map(float, state[: self.n]))), parameters)
            return canvas.image
        return draw_dials(
            state[: self.n],
            self.target[: self.n],
            [q in self.angular for q in self.model.coordinates],
            self._zero_angles,
            [q.func.__name__ for q in self.model.coordinates],
        )

    def caption_title(self):
        return f"Lagrangian system ({', '.join(q.func.__name__ for q in self.model.coordinates)})"

    def caption_numbers(self, state, memory):
        error = self.error(state)[: self.n]
        return [
            "  ".join(
                f"{q.func.__name__} - target {e:+.2f}"
                for q, e in zip(self.model.coordinates, error)
            )
        ]


_ARGUMENT_NAMES = frozenset(a.name for a in LagrangianEnv.arguments)


@functools.cache  # one derivation per process: gym.make builds the env again for every sub-env
def _load_reference(reference: str) -> dict:
    module, colon, attr = reference.partition(":")
    if not (colon and module and attr):
        raise ValueError(f"model: a reference must look like 'module:attr', got {reference!r}")
    try:
        value = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"model: cannot import {reference!r} ({error})") from None
    if callable(value) and not isinstance(value, MechanicalModel):
        value = value()
    if isinstance(value, MechanicalModel):
        return {"model": value}
    if isinstance(value, Mapping) and isinstance(value.get("model"), MechanicalModel):
        unknown = sorted(set(value) - _ARGUMENT_NAMES)
        if unknown:
            raise ValueError(f"model: {reference!r} gives arguments LagrangianEnv lacks: {unknown}")
        return dict(value)
    raise TypeError(
        f"model: {reference!r} must name a LagrangianModel or HamiltonianModel, or a function returning one or "
        f"LagrangianEnv's arguments (a dict with 'model'), got {type(value).__name__}"
    )


def referenced(reference: str) -> dict:
    """The arguments a ``"module:attr"`` reference stands for: attr (or what calling it returns) is
    a :class:`LagrangianModel` or HamiltonianModel (the ``model``) or a dict of this env's arguments with ``model``
    among them.  A spec registered by reference holds that string, not sympy objects, so
    ``gym.spec(id).to_json()`` serialises it (Minari) and a worker re-imports the system by name."""
    return dict(_load_reference(reference))


def _rebuild(given):
    return LagrangianEnv(**given)


_CLASSES: dict[tuple, type] = {}  # (generated module, angular mask) -> the model's task class


def _task_class(model: MechanicalModel, actuated, terminate, angular) -> type:
    """The task class of one model: its records and the generated formulas, made once per process."""
    given_actuated = actuated
    generated = model.generated(actuated, terminate)
    coordinates = model.coordinates
    actuated = list(model.free if actuated is None else actuated)
    angular_mask = tuple(q in list(angular) for q in coordinates)
    key = (generated.__name__, angular_mask)
    cls = _CLASSES.get(key)
    if cls is None:
        cls = _CLASSES[key] = _make_task_class(model, generated, actuated, angular_mask)
        # a fresh interpreter makes it again from the model (a pickle of sympy expressions) and
        # the generated formulas in MECH_ENVS_CACHE: how its kernels compile in the background
        ingredients = (model, given_actuated, terminate, tuple(angular))
        cls.compile_recipe = classmethod(lambda c: (f"{__name__}:_task_class", ingredients))
    return cls


def _make_task_class(model, generated, actuated, angular_mask) -> type:
    n = len(model.coordinates)
    names = [q.func.__name__ for q in model.coordinates]
    controls = len(actuated) + len(model.driven)
    X = fields(*model.state_labels(), name="State")
    P = fields(
        *[f"param_{name}" for name in model.parameter_names()],
        "dt",
        "substeps",
        ("max_force", controls),
        ("target", 2 * n),
        ("state_cost", 2 * n),
        "action_cost",
        "alive",
        "tolerance",
        ("low", n),
        ("high", n),
        ("success_tolerance", 2 * n),
        "velocity_scale",
        name="Record",
    )
    conserved = model.conserved_under(actuated)
    M = fields("steps", name="Memory")
    V = fields(*[model.momentum_label(q) for q in conserved], name="Invariants")
    T = fields("tracking", "action", name="Terms")
    I = fields("energy", "is_success", name="Info")  # noqa: E741
    O = fields(
        *[
            part
            for name, a in zip(names, angular_mask)
            for part in ((f"cos_{name}", f"sin_{name}") if a else (name,))
        ],
        *model.second_labels,
        name="Observation",
    )
    # the formulas below close over plain ints, not the records: numba keys its disk cache on a pickle of
    # a kernel's closure, and these classes, made at run time, would pickle differently in every process
    nx, target, cost, tol, max_force, tolerance = (
        2 * n,
        P.target,
        P.state_cost,
        P.success_tolerance,
        P.max_force,
        P.tolerance,
    )
    alive_flag, action_cost, low, high, velocity_scale = (
        P.alive,
        P.action_cost,
        P.low,
        P.high,
        P.velocity_scale,
    )
    tracking, action, steps, energy_slot, success = (
        T.tracking,
        T.action,
        M.steps,
        I.energy,
        I.is_success,
    )
    rates, energy, momenta, terminate = (
        generated.rates,
        generated.energy,
        generated.momenta,
        generated.terminate,
    )

    @formula
    def error(x, p, i):
        """Component i of x - x*, an angle's wrapped to (-π, π]."""
        e = x[i] - p[target + i]
        return np.pi - np.mod(np.pi - e, 2.0 * np.pi) if i < n and angular_mask[i] else e

    @formula
    def weighted_error(x, p):
        total = 0.0 * x[0]
        for i in range(nx):
            e = error(x, p, i)
            total = total + p[cost + i] * (e * e)
        return total

    @formula
    def control(x, a, p, u):
        for k in range(controls):
            u[k] = a[k] * p[max_force + k]

    @formula
    def reward(x0, x, a, m, p, terms):
        w = weighted_error(x, p)
        alive = 1.0 - np.minimum(np.sqrt(w) / p[tolerance], 1.0)
        terms[tracking] = where(p[alive_flag] > 0.5, alive, -w)
        effort = 0.0
        for k in range(controls):
            effort = effort + a[k] * a[k]
        terms[action] = -p[action_cost] * effort

    @formula
    def terminal(x, m, p):
        out = terminate(x, p)
        for i in range(n):
            out = np.logical_or(out, np.logical_or(x[i] < p[low + i], x[i] > p[high + i]))
        return out

    @formula
    def remember(x0, x, a, m, p):
        m[steps] = m[steps] + 1.0

    @formula
    def begin(x, m, p):
        m[steps] = 0.0 * x[0]

    @formula
    def invariants(x, p, v):
        momenta(x, p, v)

    @formula
    def info(x, m, terminated, p, i):
        i[energy_slot] = energy(x, p)
        held = np.logical_not(terminated)
        for j in range(nx):
            held = np.logical_and(held, np.abs(error(x, p, j)) < p[tol + j])
        i[success] = held

    @formula
    def observe(x, m, p, o):
        j = 0
        for i in range(n):
            if angular_mask[i]:
                o[j], o[j + 1] = np.cos(x[i]), np.sin(x[i])
                j += 2
            else:
                o[j] = error(x, p, i)
                j += 1
        for i in range(n):
            o[j + i] = x[n + i] / p[velocity_scale]

    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        booleans=("is_success",),
    )
    namespace = {
        "layout": layout,
        "_time_slot": model.explicitly_time_dependent,
        "key": generated.__name__.rsplit("_", 1)[-1],
        "__module__": __name__,
        "__doc__": LagrangianEnv.__doc__,
    }
    for name, function in (
        ("control", control),
        ("rates", rates),
        ("reward", reward),
        ("terminal", terminal),
        ("remember", remember),
        ("begin", begin),
        ("invariants", invariants),
        ("info", info),
        ("observe", observe),
    ):
        namespace[name] = staticmethod(function)
    return type(f"LagrangianEnv_{namespace['key']}", (LagrangianEnv,), namespace)


__all__ = ["LagrangianEnv", "sp"]
