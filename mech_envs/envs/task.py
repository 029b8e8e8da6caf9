"""A task written once: its declarations, its formulas, and the two drivers that run them.

A task (a :class:`~mech_envs.envs.base.MechEnv` subclass) declares

* its **arguments** (:class:`Argument`: name, default, meaning, check) — the constructor, its
  validation and the docstring's Arguments table are generated from them;
* its **records** (:func:`fields`): the state components (the system's labels), the parameter
  record ``P`` the formulas read (every name an attribute of the env, packed at each reset), the
  episode memory ``M``, the invariants ``V``, the reward terms ``T``, the info entries ``I``, the
  observation ``O``, and optionally the random draws ``D`` an initial state is built from — all
  in one :class:`TaskLayout`;
* its **formulas**, static methods of plain arithmetic on records (:mod:`mech_envs.formula`):

  =====================================  ========================================================
  ``control(x, a, p, u)``                 physical control ``u`` from the clipped action ``a``
  ``rates(x, u, p, dx)``                  ``x' = f(x, u)``: the substeps are RK4 of it (the reference
                                          driver's on numpy columns, the compiled one's per row)
  ``project(x, p)``                       the state put back on its constraints after a control
                                          step's substeps (|q| = 1, say; default: none)
  ``advance(x, u, p)``                    optional: the substeps as the system's own compiled RK4
                                          kernel on columns (n, B), where one is faster
  ``numerically_bad(x, p) -> bool``       a state the integrator cannot be trusted on (default:
                                          not finite); a step whose reward is not finite is
                                          treated as bad too, by both drivers
  ``remember(x0, x, a, m, p)``            the memory after a step from ``x0`` to ``x`` (default:
                                          unchanged)
  ``reward(x0, x, a, m, p, terms)``       the reward terms; the reward is their sum, in order
  ``terminal(x, m, p) -> bool``           failure or completion
  ``invariants(x, p, v)``                 the system's invariants (their drift is the driver's)
  ``info(x, m, terminated, p, i)``        the task's info entries
  ``observe(x, m, p, o)``                 the observation, before clipping to its space
  ``begin(x, m, p)``                      the memory at a start, beyond the episode parameters
  ``initial_state(d, p, x)``              a state from the draws of :meth:`MechEnv.draw`
  =====================================  ========================================================

Two drivers run the formulas under one contract (:mod:`mech_envs.envs.compiled`: ``step``,
``begin``, ``build`` over packed arrays):

* :func:`reference_step`, numpy: every formula once on columns ``(k, B)``, the system's numpy
  ``integrate`` for the substeps.  It needs no numba and is the reference the compiled one is held
  to (tests/test_task.py, whole episodes of every id, every info value to 1e-12).
* :func:`compiled_step`, numba: one generic per-row loop that inlines the very same formulas and
  calls the system's RK4 kernel (``advance``) on the whole batch, compiled once per task class and
  cached on disk.  A subclass that overrides a formula gets its own kernel; where the override
  does not compile, the reference driver runs it (with a warning).

Why this shape (measured on SlidingWedge, docs/architecture.md): the per-row scalar loop is
what numba compiles best (LLVM keeps a row in registers), numpy columns are the fastest plain
Python form (a per-row loop in plain Python costs ~4 µs a row), and the same source serves both.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import inspect
import operator
import sys
import types
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from mech_envs import background
from mech_envs import fast as fast_path
from mech_envs import formula as formula_module
from mech_envs.envs.compiled import (
    FIRST_TERM,
    NO_PUSH,
    NUMERICAL_ERROR,
    REWARD,
    TERMINATED,
    CompiledStep,
    Layout,
)
from mech_envs.formula import all_finite, formula
from mech_envs.integrators import rk4


# ----- declarations ------------------------------------------------------------------------------
def fields(*entries, name: str = "Fields"):
    """Named slots of a record: ``fields("q", "q_dot")`` has ``.q == 0``, ``.q_dot == 1``; an entry
    ``(name, width)`` takes ``width`` slots from its index on.  A namedtuple instance, so a compiled
    formula reads its indices as constants; ``._widths`` and ``._size`` tell the rest."""
    names, widths = [], []
    for entry in entries:
        entry_name, width = (entry, 1) if isinstance(entry, str) else entry
        names.append(entry_name)
        widths.append(int(width))
    offsets = np.concatenate([[0], np.cumsum(widths)]).astype(int).tolist()
    cls = collections.namedtuple(name, names)
    cls = type(
        name, (cls,), {"__slots__": (), "_widths": dict(zip(names, widths)), "_size": offsets[-1]}
    )
    return cls(*offsets[:-1])


def state_fields(system_class) -> Any:
    """:func:`fields` of a system's state labels."""
    return fields(*system_class.state_labels, name="State")


@dataclasses.dataclass(frozen=True)
class Argument:
    """A constructor argument of a task: its default, what it means (with units), and ``check(name,
    value) -> value`` (a :mod:`mech_envs.validation` function), which the constructor applies."""

    name: str
    default: Any
    meaning: str
    check: Callable[[str, Any], Any]
    shown: str | None = None  # the default as the Arguments table shows it, where repr is unclear

    def table_row(self) -> str:
        default = self.shown if self.shown is not None else repr(self.default)
        return f"| {self.name} | {default} | {self.meaning} |"


#: the most RK4 steps a control step may take
MAX_SUBSTEPS = 10**6


def timing(
    dt: float, period: str = "control period, s", substeps: int = 10
) -> tuple[Argument, Argument]:
    """The two arguments every task has: ``dt`` (its control period, meaning ``period``) and
    ``substeps`` (RK4 steps per control step)."""
    from mech_envs import validation

    return (
        Argument("dt", dt, period, validation.greater_than_zero),
        # bounded: 10**9 substeps made one step take 5 s (a typo, not a finer integration)
        Argument(
            "substeps", substeps, "RK4 steps per control step", validation.integer(1, MAX_SUBSTEPS)
        ),
    )


def arguments_table(arguments) -> str:
    """The docstring's Arguments table, generated from the declarations (plus ``render_mode``)."""
    rows = ["| Argument | Default | Meaning |", "|----------|---------|---------|"]
    rows += [a.table_row() for a in arguments]
    rows.append('| render_mode | None | ``"rgb_array"`` or ``"human"`` |')
    rows.append(
        "| randomize | None | ``{argument: (low, high)}``: drawn uniformly at every reset, "
        '``info["parameters"]`` (docs: Variation and challenges) |'
    )
    rows.append(
        '| challenge | "none" | ``"easy"``, ``"medium"``, ``"hard"`` or a dict of knobs: noise, '
        "delays, failures, pushes, drift, and the task's randomised physics |"
    )
    return "\n".join(rows)


@dataclasses.dataclass(frozen=True)
class TaskLayout:
    """The records of a task (:func:`fields` each).  ``booleans`` and ``integers`` name the info
    entries reported as bool or int (the rest are floats)."""

    state: Any
    record: Any
    memory: Any
    invariants: Any
    terms: Any
    info: Any
    observation: Any
    draws: Any = None
    booleans: tuple[str, ...] = ()
    integers: tuple[str, ...] = ()

    def output_layout(self) -> Layout:
        """The :class:`~mech_envs.envs.compiled.Layout` of the drivers' output rows."""
        kinds = {name: bool for name in self.booleans} | {name: int for name in self.integers}
        info = [(name, self.invariants._widths[name], float) for name in self.invariants._fields]
        info += [(name + "_drift", 1, float) for name in self.invariants._fields]
        info += [
            (name, self.info._widths[name], kinds.get(name, float)) for name in self.info._fields
        ]
        return Layout(
            memory=self.memory._fields,
            start=tuple(self.invariants._widths.items()),
            terms=self.terms._fields,
            info=info,
            observation_dim=self.observation._size,
        )


FORMULAS = (
    "control",
    "advance",
    "rates",
    "project",
    "numerically_bad",
    "remember",
    "reward",
    "terminal",
    "invariants",
    "info",
    "observe",
    "begin",
    "initial_state",
)
OPTIONAL = ("advance", "rates", "initial_state")  # advance or rates: a task needs one of the two


class Formulas:
    """The default formulas (a task's static methods override them)."""

    @staticmethod
    @formula
    def numerically_bad(x, p):
        return np.logical_not(all_finite(x))

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        pass

    @staticmethod
    @formula
    def terminal(x, m, p):
        return False

    @staticmethod
    @formula
    def begin(x, m, p):
        pass

    @staticmethod
    @formula
    def project(x, p):
        pass


# ----- the parameter record ----------------------------------------------------------------------
def pack_record(env) -> np.ndarray:
    """The env's parameter record: each name of ``layout.record`` read from the env's attribute of
    that name, then the observation space's bounds (the drivers clip to them)."""
    space, record = env.observation_space, env.layout.record
    if record._size == len(record._fields):
        values = [getattr(env, name) for name in record._fields]
        return np.array(values + space.low.tolist() + space.high.tolist(), dtype=np.float64)
    # vector entries: the numbers written in place, the single ones at once (a single env packs its
    # record at every reset: LyapunovOrbit-v0's, with tables of 64 samples, took 123-170 µs of a
    # 206 µs reset as a list of every number, 7 µs so; timeit at load 4-5)
    single, slots, vectors = _record_plan(record)
    packed = np.empty(record._size + 2 * space.low.size)
    try:
        packed[slots] = single(env)
    except (TypeError, ValueError):  # not all plain numbers: each on its own, as below
        for name, i in zip(record._fields, (getattr(record, n) for n in record._fields)):
            if record._widths[name] == 1:
                packed[i : i + 1] = np.broadcast_to(getattr(env, name), (1,))
    for name, i, width in vectors:
        value = getattr(env, name)
        packed[i : i + width] = (
            value if np.shape(value) == (width,) else np.broadcast_to(value, (width,))
        )
    packed[record._size :] = np.concatenate((space.low.ravel(), space.high.ravel()))
    return packed


_RECORD_PLANS: dict = {}


def _record_plan(record):
    """How :func:`pack_record` packs a record with vector entries: a getter of its single entries'
    attributes (a tuple), their slots, and each vector entry's name, slot and width."""
    plan = _RECORD_PLANS.get(type(record))
    if plan is None:
        widths = record._widths
        single = [name for name in record._fields if widths[name] == 1]
        plan = _RECORD_PLANS[type(record)] = (
            (lambda env: ()) if not single else _attributes(single),
            np.array([getattr(record, name) for name in single], dtype=np.intp),
            tuple(
                (name, getattr(record, name), widths[name])
                for name in record._fields
                if widths[name] != 1
            ),
        )
    return plan


def _attributes(names):
    """``env -> tuple`` of the env's attributes ``names`` (a tuple even of one)."""
    getter = operator.attrgetter(*names)
    return getter if len(names) > 1 else (lambda env: (getter(env),))


def physical_control(env, action, state) -> np.ndarray:
    """``env``'s control formula on numpy columns: clipped action(s) (..., m) at state(s) (..., n)."""
    action, state = np.asarray(action, dtype=np.float64), np.asarray(state, dtype=np.float64)
    lead = np.broadcast_shapes(action.shape[:-1], state.shape[:-1])
    a = np.broadcast_to(action, lead + action.shape[-1:]).reshape(-1, action.shape[-1]).T
    x = np.broadcast_to(state, lead + state.shape[-1:]).reshape(-1, state.shape[-1]).T
    u = np.empty((env.system.control_dim, x.shape[1]))
    _formulas(type(env)).control(x, a, pack_record(env), u)
    return u.T.reshape(lead + (env.system.control_dim,))


# ----- the reference driver (numpy) --------------------------------------------------------------
def reference_step(env, integrate=None, stands_in_for=None) -> CompiledStep:
    """The numpy driver of ``env``'s formulas; ``integrate(states, controls, p)`` (B, n), (B, c), (P, B)
    -> (B, n) does the substeps (default: RK4 of the task's ``rates`` formula on columns, each row
    with its own parameters, then its ``project``; a task with only an ``advance`` kernel: the
    system's ``integrate``, with the env's parameters for every row).  ``stands_in_for``: the
    compilation of the kernels it stands in for (:func:`compiling`); it then integrates on the
    system's numpy reference, which needs nothing compiled."""
    f = _formulas(type(env))
    layout = env.layout
    rows = _Rows(layout)
    system, dt, substeps = env.system, env.dt, env.substeps
    if integrate is None and f.rates is not None:  # RK4 of the task's rates formula, on columns

        def integrate(states, controls, p):
            def derivative(x, u):
                dx = np.empty_like(x)
                f.rates(x, u, p, dx)
                return dx

            x = rk4(derivative, np.array(states.T), np.array(controls.T), dt, substeps)
            f.project(x, p)
            return x.T
    elif integrate is None:
        numpy_integrate = system.integrate if stands_in_for is None else system.integrate_reference

        def integrate(states, controls, p):
            return numpy_integrate(states, controls, dt, substeps)

    control_dim = system.control_dim

    def report(x, m, start, terminated, p, out):
        v = out[rows.invariants]
        f.invariants(x, p, v)
        for k, (name, width) in enumerate(layout.invariants._widths.items()):
            i = getattr(layout.invariants, name)
            now, then = v[i : i + width], start[i : i + width]
            if width == 1:
                change, size = np.abs(now[0] - then[0]), np.abs(then[0])
            else:
                change, size = _norm(now - then), _norm(then)
            out[rows.drifts + k] = change / np.maximum(size, 1e-12)
        f.info(x, m, terminated, p, out[rows.info])
        o = out[rows.observation]
        f.observe(x, m, p, o)
        d = layout.observation._size
        np.clip(
            o, p[rows.bounds : rows.bounds + d], p[rows.bounds + d : rows.bounds + 2 * d], out=o
        )

    def step(states, memory, start, actions, push, p, out):
        finite = np.isfinite(actions).all(axis=1)
        if not finite.all():
            return int((~finite).sum())
        a = np.clip(actions, -1.0, 1.0).T
        x0 = np.array(states.T)
        u = np.empty((control_dim, states.shape[0]))
        f.control(x0, a + push.T if push.shape[0] else a, p, u)
        x = np.array(integrate(states, np.ascontiguousarray(u.T), p).T)
        bad = np.broadcast_to(f.numerically_bad(x, p), (states.shape[0],))
        x = np.where(bad, x0, x)
        m0 = memory.T
        m = m0.copy()
        f.remember(x0, x, a, m, p)
        m = np.where(bad, m0, m)
        terms = out[rows.terms]
        f.reward(x0, x, a, m, p, terms)
        total = terms[0] if terms.shape[0] else np.zeros(states.shape[0])
        for j in range(1, terms.shape[0]):
            total = total + terms[j]
        # a finite state that scores a non-finite reward is a bad step too: the step is undone
        unscored = np.logical_and(np.logical_not(bad), np.logical_not(np.isfinite(total)))
        if unscored.any():
            x, m = np.where(unscored, x0, x), np.where(unscored, m0, m)
            bad = np.logical_or(bad, unscored)
        out[REWARD] = np.where(bad, 0.0, total)
        terminated = np.logical_or(bad, f.terminal(x, m, p))
        out[TERMINATED], out[NUMERICAL_ERROR] = terminated, bad
        report(x, m, start.T, terminated, p, out)
        states[:] = x.T
        memory[:] = m.T
        return 0

    def begin(states, memory, start, p, out):
        x, m = np.array(states.T), np.array(memory.T)
        f.begin(x, m, p)
        memory[:] = m.T
        s = np.empty((layout.invariants._size, states.shape[0]))
        f.invariants(x, p, s)
        start[:] = s.T
        out[: rows.invariants.start] = 0.0
        report(x, m, s, np.zeros(states.shape[0], dtype=bool), p, out)
        if rows.success >= 0:
            out[rows.success] = 0.0

    def report_rows(states, memory, start, p, out):
        out[: rows.invariants.start] = 0.0
        report(
            np.array(states.T),
            np.array(memory.T),
            np.array(start.T),
            np.zeros(states.shape[0], dtype=bool),
            p,
            out,
        )
        if rows.success >= 0:
            out[rows.success] = 0.0

    def build(draws, p):
        x = np.empty((layout.state._size, draws.shape[0]))
        f.initial_state(draws.T, p, x)
        return np.ascontiguousarray(x.T)

    return CompiledStep(
        _quiet(step),
        _quiet(begin),
        pack_record(env),
        f.output_layout,
        _quiet(build) if f.initial_state is not None else None,
        _quiet(report_rows),
        stands_in_for=stands_in_for,
    )


def _quiet(function):
    """``function`` under numpy's silence on overflow and invalid values, as the compiled driver
    computes (numpy's error model without warnings): a step that overflows is a numerically bad
    step, which the driver reports, not a warning."""

    def quiet(*args):
        with np.errstate(all="ignore"):
            return function(*args)

    return quiet


# ----- the compiled driver (numba) ---------------------------------------------------------------
def compiled_step(env) -> CompiledStep | None:
    """The numba driver of ``env``'s formulas (None without numba, where a formula does not
    compile, or while the kernels compile in the background on their first use: the caller then
    runs :func:`reference_step`, which :func:`compiling` tells to stand in)."""
    if fast_path.numba is None:
        return None
    f = _formulas(type(env))
    if f.kernels is None:  # once per task class
        f.kernels = _first_kernels(f, env)
    if not f.kernels:
        return None
    step, begin, build, report_rows = f.kernels
    return CompiledStep(
        step, begin, pack_record(env), f.output_layout, build, report_rows, releases_gil=True
    )


def compiling(env):
    """The :class:`~mech_envs.background.Compilation` of the kernels of ``env``'s task class until
    they have taken over (None otherwise, or where none was started): a stand-in holds it even if
    it ends in between, and its next step takes over."""
    f = _formulas(type(env))
    return f.compilation if f.kernels is None else None


def taken_over(env, stand_in: CompiledStep) -> CompiledStep:
    """The driver that takes over from the numpy one that stood in while the kernels compiled (the
    compiled one; the numpy one again where they do not compile), with the stand-in's parameter
    column (a challenge's drift included)."""
    compiled = env.episode_step()
    compiled.parameters = stand_in.parameters
    return compiled


def _first_kernels(f, env):
    """The kernels of a task class's first use, or None while they compile in the background
    (:mod:`mech_envs.background`: started where numba's disk cache does not hold them yet and a
    fresh interpreter can make the class, :func:`_recipe`, where
    :data:`~mech_envs.background.ENABLED`)."""
    cls = type(env)
    arguments = (env.layout, env.system.control_dim, pack_record(env), env.action_dim)
    compilation = f.compilation
    if compilation is None:
        recipe = _recipe(cls) if background.ENABLED else None
        if recipe is not None and not _cached(f, cls, *arguments):
            try:
                f.compilation = background.Compilation(
                    f"{__name__}:compile_kernels", (*recipe, *arguments[1:]), cls.__name__
                )
                return None
            except OSError:  # no process to be had: compile here
                pass
    elif not compilation.done():
        return None
    elif compilation.failure() is not None:
        warnings.warn(
            f"{cls.__name__}: compiling its kernels in the background failed; compiling them "
            f"here\n{compilation.failure()}",
            RuntimeWarning,
            stacklevel=5,
        )
    return _compile(f, cls, *arguments)


def compile_kernels(recipe: str, ingredients: tuple, control_dim, record, action_dim) -> None:
    """Compile the kernels of the task class that ``recipe(*ingredients)`` returns (``recipe`` a
    ``"module:name"`` reference, :func:`_recipe`) into numba's disk cache: the background
    compilation's work (:mod:`mech_envs.background`)."""
    cls = background.resolve(recipe)(*ingredients)
    _compile(_formulas(cls), cls, cls.layout, control_dim, record, action_dim)


def _recipe(cls) -> tuple[str, tuple] | None:
    """How a fresh interpreter makes task class ``cls``: a ``"module:name"`` reference to a function
    and its arguments (picklable), or None where it cannot (then the kernels compile in the
    caller).  The package's own classes are found by module and name; a class made at run time
    says how through its ``compile_recipe`` class method (a user's system's:
    :mod:`mech_envs.envs.lagrangian_env`).  Not a user's own class: its module may do work when
    imported, which would run in the compiling process too."""
    made = getattr(cls, "compile_recipe", None)
    if made is not None:
        return made()
    target = sys.modules.get(cls.__module__)
    if target is None or not cls.__module__.startswith("mech_envs."):
        return None
    for name in cls.__qualname__.split("."):
        target = getattr(target, name, None)
    return (
        (f"{__name__}:class_named", (cls.__module__, cls.__qualname__)) if target is cls else None
    )


def class_named(module: str, qualified_name: str) -> type:
    """The class ``module.qualified_name``."""
    return background.resolve(f"{module}:{qualified_name}")


def _cached(f, cls, layout, control_dim, record, action_dim) -> bool:
    """Whether numba's disk cache holds the step kernel for its first call (read from numba's cache
    index without loading it; False where that cannot be read)."""
    step = _uncompiled_kernels(f, cls, layout, control_dim)[0]
    arguments = _trial_arguments(layout, record, action_dim)
    try:
        signature = tuple(fast_path.numba.typeof(a) for a in arguments["step"])
        key = step._cache._index_key(signature, step.targetctx.codegen())
        return key in step._cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 (numba's internals moved: compile in the background)
        return False


def _trial_arguments(layout, record, action_dim) -> dict[str, tuple]:
    """The arguments of each kernel's first call: one row of zeros with the parameter ``record``,
    in the C order every caller passes."""
    record = np.ascontiguousarray(record, dtype=np.float64)[:, None]
    out = np.zeros((layout.output_layout().width, 1))
    states = np.zeros((1, layout.state._size))
    memory = np.zeros((1, layout.memory._size))
    start = np.zeros((1, layout.invariants._size))
    draws = None if layout.draws is None else np.zeros((1, layout.draws._size))
    return {
        "build": (draws, record),
        "begin": (states, memory, start, record, out),
        "step": (states, memory, start, np.zeros((1, action_dim)), NO_PUSH, record, out),
        "report": (states, memory, start, record, out),  # a vector env's partial reset
    }


def _uncompiled_kernels(f, cls, layout, control_dim):
    """The task class's kernels as numba dispatchers, made once (they compile on their first call)."""
    if f.dispatchers is None:
        f.dispatchers = _kernels(f, layout, control_dim, stamp_of(source_modules(f)), _name_of(cls))
    return f.dispatchers


def _compile(f, cls, layout, control_dim, record, action_dim):
    """The kernels of task class ``cls``, tried once on a row of a start with the parameter
    ``record`` (so that a formula that does not compile is found here, not in the middle of an
    episode)."""
    kernels = _uncompiled_kernels(f, cls, layout, control_dim)
    step, begin, build, report = kernels
    arguments = _trial_arguments(layout, record, action_dim)
    try:
        if build is not None:
            build(*arguments["build"])
        with np.errstate(all="ignore"):
            begin(*arguments["begin"])
            step(*arguments["step"])
            report(*arguments["report"])
    except fast_path.numba.core.errors.NumbaError as error:
        reason = " ".join(str(error).split())[:300]
        warnings.warn(
            f"{cls.__name__}: its formulas do not compile ({type(error).__name__}: {reason}); it runs on the "
            f"numpy reference driver",
            RuntimeWarning,
            stacklevel=2,
        )
        return ()
    return kernels


def _name_of(cls) -> str:
    """A task class's name as its kernels carry it (an identifier)."""
    return "".join(c if c.isalnum() else "_" for c in f"{cls.__module__}_{cls.__qualname__}")


def _kernels(f, layout, control_dim, cache_key, name="task"):
    """The generic per-row driver with ``f``'s formulas inlined (closures: numba keys the disk cache
    on their cells, ``cache_key`` among them, see :func:`mech_envs.fast.stamp`)."""
    rows = _Rows(layout)
    terms, invariants, drifts, info, observation = (
        rows.terms,
        rows.invariants,
        rows.drifts,
        rows.info,
        rows.observation,
    )
    bounds, width, success = rows.bounds, layout.observation._size, rows.success
    inv_index = np.array(
        [getattr(layout.invariants, n) for n in layout.invariants._fields], dtype=np.int64
    )
    inv_width = np.array(
        [layout.invariants._widths[n] for n in layout.invariants._fields], dtype=np.int64
    )
    control, numerically_bad, remember, reward = f.control, f.numerically_bad, f.remember, f.reward
    terminal, task_invariants, task_info, observe, task_begin = (
        f.terminal,
        f.invariants,
        f.info,
        f.observe,
        f.begin,
    )
    initial_state = f.initial_state
    advance = f.advance if f.advance is not None else _rk4_of(f.rates, f.project, layout)
    state_dim, first_term, last_term = layout.state._size, terms.start, terms.stop
    nan = np.nan

    # inlined: the driver's own bookkeeping, small, and a call here cost ~10 % of a vector step; a
    # formula, not a numba dispatcher: numba keys the disk cache on a pickle of the kernels' closure
    @formula(inline=True)
    def report(x, m, start, terminated, p, out):
        v = out[invariants]
        task_invariants(x, p, v)
        for k in range(inv_index.shape[0]):
            i, w = inv_index[k], inv_width[k]
            if w == 1:
                change, size = abs(v[i] - start[i]), abs(start[i])
            else:
                change = size = 0.0
                for j in range(i, i + w):
                    change += (v[j] - start[j]) * (v[j] - start[j])
                    size += start[j] * start[j]
                change, size = np.sqrt(change), np.sqrt(size)
            out[drifts + k] = change / max(size, 1e-12)
        task_info(x, m, terminated, p, out[info])
        o = out[observation]
        observe(x, m, p, o)
        for j in range(width):
            o[j] = min(max(o[j], p[bounds + j]), p[bounds + width + j])

    def step(states, memory, start, actions, push, p, out):
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key)
        count = states.shape[0]
        pushed = push.shape[0] > 0
        bad_actions = 0
        for r in range(count):
            for j in range(actions.shape[1]):
                if not np.isfinite(actions[r, j]):
                    bad_actions += 1
                    break
        if bad_actions:
            return bad_actions
        a = np.empty((actions.shape[1], count))
        x = np.empty(
            (state_dim, count)
        )  # columns for the RK4 kernel; ``states`` keeps the step's start
        u = np.empty((control_dim, count))
        c = np.empty(actions.shape[1])  # a pushed row's action as its control formula sees it
        for r in range(count):
            for j in range(actions.shape[1]):
                a[j, r] = min(max(actions[r, j], -1.0), 1.0)
            for j in range(state_dim):
                x[j, r] = states[r, j]
            if pushed:
                for j in range(actions.shape[1]):
                    c[j] = a[j, r] + push[r, j]
                control(states[r], c, p[:, r], u[:, r])
            else:
                control(states[r], a[:, r], p[:, r], u[:, r])
        advance(x, u, p)
        m0 = np.empty(memory.shape[1])  # a row's memory before the step, should it be undone
        for r in range(count):
            xr, mr, ar, x0r, pr = x[:, r], memory[r], a[:, r], states[r], p[:, r]
            bad = numerically_bad(xr, pr)
            if bad:
                xr[:] = x0r
            else:
                for j in range(m0.shape[0]):
                    m0[j] = mr[j]
                remember(x0r, xr, ar, mr, pr)
            o = out[:, r]
            reward(x0r, xr, ar, mr, pr, o[first_term:last_term])
            total = o[first_term] if last_term > first_term else 0.0
            for j in range(first_term + 1, last_term):
                total = total + o[j]
            if not bad and not np.isfinite(total):  # a non-finite reward: the step is undone
                bad = True
                xr[:] = x0r
                for j in range(m0.shape[0]):
                    mr[j] = m0[j]
            terminated = bad or terminal(xr, mr, pr)
            o[REWARD], o[TERMINATED], o[NUMERICAL_ERROR] = 0.0 if bad else total, terminated, bad
            report(xr, mr, start[r], terminated, pr, o)
            for j in range(state_dim):
                states[r, j] = xr[j]
        return 0

    def begin(states, memory, start, p, out):
        cache_key  # noqa: B018
        for r in range(states.shape[0]):
            xr, mr, o, pr = states[r], memory[r], out[:, r], p[:, r]
            task_begin(xr, mr, pr)
            task_invariants(xr, pr, start[r])
            for j in range(invariants.start):
                o[j] = 0.0
            report(xr, mr, start[r], False, pr, o)
            if success >= 0:
                o[success] = 0.0

    def report_rows(states, memory, start, p, out):
        cache_key  # noqa: B018
        for r in range(states.shape[0]):
            o = out[:, r]
            for j in range(invariants.start):
                o[j] = 0.0
            report(states[r], memory[r], start[r], False, p[:, r], o)
            if success >= 0:
                o[success] = 0.0

    def build(draws, p):
        cache_key  # noqa: B018
        states = np.full((draws.shape[0], state_dim), nan)
        for r in range(draws.shape[0]):
            initial_state(draws[r], p[:, r], states[r])
        return states

    def njit(kernel):
        # Each task class's kernels under names of their own: numba names a cached kernel's
        # environment after its qualified name, and kernels of two classes compiled in separate
        # processes and loaded into one shared an environment (a crash: 'descr' is NULL).
        kernel.__qualname__ = kernel.__name__ = f"{name}_{kernel.__name__}"
        return fast_path.njit(kernel)

    return (
        njit(step),
        njit(begin),
        (njit(build) if initial_state is not None else None),
        njit(report_rows),
    )


def _rk4_of(rates, project, layout):
    """The substeps of a task without a system kernel: classical RK4 of its ``rates`` formula, in
    :func:`mech_envs.integrators.rk4_step`'s order of operations, each row with its own parameters,
    then its ``project``; ``dt`` and ``substeps`` from the record (the same in every row).  Compiled
    as a kernel of its own (cached on disk), which the task's ``advance`` formula calls: inlined
    into the driver, the four stages of a generated ``rates`` multiplied its compile time."""
    dt_slot, substeps_slot, n = layout.record.dt, layout.record.substeps, layout.state._size
    cache_key = stamp_of(
        {sys.modules[rates.__module__], sys.modules[project.__module__], formula_module}
    )

    def integrate(x, u, p):
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key)
        substeps = int(p[substeps_slot, 0])
        h = p[dt_slot, 0] / substeps
        half, sixth = 0.5 * h, h / 6.0
        k = np.empty((4, n))
        y = np.empty(n)
        for r in range(x.shape[1]):
            xr, ur, pr = x[:, r], u[:, r], p[:, r]
            for _ in range(substeps):
                rates(xr, ur, pr, k[0])
                for j in range(n):
                    y[j] = xr[j] + half * k[0, j]
                rates(y, ur, pr, k[1])
                for j in range(n):
                    y[j] = xr[j] + half * k[1, j]
                rates(y, ur, pr, k[2])
                for j in range(n):
                    y[j] = xr[j] + h * k[2, j]
                rates(y, ur, pr, k[3])
                for j in range(n):
                    xr[j] = xr[j] + sixth * (k[0, j] + 2.0 * (k[1, j] + k[2, j]) + k[3, j])
            project(xr, pr)

    integrate.__qualname__ = integrate.__name__ = "rk4_of_" + "".join(
        c if c.isalnum() else "_" for c in f"{rates.__module__}_{rates.__qualname__}"
    )
    integrate = fast_path.njit(integrate)

    def advance(x, u, p):
        integrate(x, u, p)

    # The driver's kernels hold this formula in their closure, and numba keys their disk cache on a
    # pickle of it; named as a global of this module, it pickles by reference, not with the
    # kernel above (whose pickle carries a fresh uuid in every process).
    name = "_advance_" + "".join(
        c if c.isalnum() else "_" for c in f"{rates.__module__}_{rates.__qualname__}"
    )
    advance.__module__, advance.__name__, advance.__qualname__ = __name__, name, name
    globals()[name] = formula(advance)
    return advance


class _Rows:
    """Where a driver's output rows lie (:class:`~mech_envs.envs.compiled.Layout`'s order) and where
    the observation bounds start in the parameter record."""

    def __init__(self, layout: TaskLayout):
        first = FIRST_TERM + layout.terms._size
        self.terms = slice(FIRST_TERM, first)
        self.invariants = slice(first, first + layout.invariants._size)
        self.drifts = (
            self.invariants.stop
        )  # + the invariant's position (one drift each, whatever its width)
        info_start = self.drifts + len(layout.invariants._fields)
        self.info = slice(info_start, info_start + layout.info._size)
        self.observation = slice(self.info.stop, self.info.stop + layout.observation._size)
        self.bounds = layout.record._size
        # success is about an episode: False at its start, whatever the formula says of the state
        # (a "held all episode" criterion is trivially true there); -1 where the task has none
        fields_ = layout.info._fields
        self.success = info_start + layout.info.is_success if "is_success" in fields_ else -1


class _Formulas:
    """A task class's formulas, resolved once (the class's static methods, or the defaults)."""

    def __init__(self, cls):
        functions = []
        for name in FORMULAS:
            raw = next(
                (klass.__dict__[name] for klass in cls.__mro__ if name in klass.__dict__), None
            )
            if raw is None or getattr(raw, "__qualname__", "").startswith(
                "MechEnv."
            ):  # not a formula: the default
                raw = Formulas.__dict__.get(name)
            if name in OPTIONAL and raw is None:
                functions.append(None)
                setattr(self, name, None)
                continue
            if not isinstance(raw, staticmethod):
                raise TypeError(
                    f"{cls.__name__}.{name} must be a static method (a formula), got {raw!r}"
                )
            function = raw.__func__
            functions.append(function)
            setattr(self, name, function)
        if self.advance is None and self.rates is None:
            raise TypeError(
                f"{cls.__name__} needs an advance formula (its system's compiled RK4) or a rates formula (x' = f(x, u))"
            )
        self.functions = tuple(functions)
        self.output_layout = cls.layout.output_layout()
        #: the compiled driver's (step, begin, build, report), () where they do not compile
        self.kernels = None
        #: the kernels as numba dispatchers, before they have compiled
        self.dispatchers = None
        #: the background compilation of a first use (mech_envs.background), once started
        self.compilation = None


def _formulas(cls) -> _Formulas:
    found = cls.__dict__.get("_resolved_formulas")
    if found is None:
        found = _Formulas(cls)
        cls._resolved_formulas = found  # per class: a subclass resolves its own
    return found


def _norm(v):
    total = v[0] * v[0]
    for j in range(1, v.shape[0]):
        total = total + v[j] * v[j]
    return np.sqrt(total)


def source_modules(f) -> set:
    """Every module the kernels of ``f``'s formulas compile in: the formulas' modules, the modules of
    the functions and kernels they call (transitively, and of the mech_envs modules they name), this
    driver and the shims."""
    modules, seen, todo = (
        {sys.modules[__name__], formula_module},
        set(),
        [fn for fn in f.functions if fn is not None],
    )
    while todo:
        function = todo.pop()
        function = getattr(function, "py_func", function)
        if id(function) in seen or not isinstance(function, types.FunctionType):
            continue
        seen.add(id(function))
        module = sys.modules.get(function.__module__)
        if module is not None:
            modules.add(module)
        for name in function.__code__.co_names:
            value = function.__globals__.get(name)
            if isinstance(value, types.ModuleType) and value.__name__.startswith("mech_envs"):
                modules.add(value)
            elif value is not None:
                todo.append(value)
    return modules


def stamp_of(modules) -> int:
    """A hash of the modules' source: the compiled driver's cache key (:func:`mech_envs.fast.stamp`)."""
    sources = []
    for module in sorted(modules, key=lambda m: m.__name__):
        try:
            sources.append(inspect.getsource(module))
        except (OSError, TypeError):  # no source file (an interactive session's module)
            sources.append(module.__name__)
    return int.from_bytes(hashlib.sha256("\n".join(sources).encode()).digest()[:7], "little")
