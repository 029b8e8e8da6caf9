"""Lagrange's method as code: symbolic T and V -> equations of motion.

The method is the textbook one (Goldstein, *Classical Mechanics*, 3rd ed., §1.3-1.6; Arnold,
*Mathematical Methods of Classical Mechanics*, §13).  Choosing the degrees of freedom and their
generalised coordinates and writing the kinetic and potential energies (so ``L = T - V``) is the
user's part: ``T`` and ``V`` as sympy expressions in coordinate functions ``q(t)`` and their
derivatives.  Differentiating L and writing Lagrange's equations, with the generalised forces
``Q_i`` of the forces V does not account for (the controls) on the right (Goldstein §1.4-1.5), is
:class:`LagrangianModel`'s::

    d/dt (∂L/∂q_i') - ∂L/∂q_i = Q_i,   i.e.   M(q, t) q'' + b(q, q', t) = Q

with the mass matrix ``M_ij = ∂²L/∂q_i'∂q_j'`` and ``b_i = Σ_j (∂²L/∂q_i'∂q_j) q_j' + ∂²L/∂q_i'∂t
- ∂L/∂q_i`` (the chain rule applied to ``d/dt ∂L/∂q_i'``).  The model also finds the cyclic
coordinates (absent from L) and their conserved conjugate momenta ``∂L/∂q_i'`` (Goldstein §2.6
and §8.2; Arnold §20, Noether's theorem), the Hamiltonian by the Legendre transform of L in the
velocities and Hamilton's 2n first-order equations (Goldstein §8.1; Arnold §14-15), and turns
all of it into a numerically fast :class:`~mech_envs.systems.base.System`
(:meth:`LagrangianModel.to_system`) batched over leading axes.

Two kinds of force beyond V and the controls (Goldstein §1.5):

* a **velocity-dependent potential** ``U(q, q', t)``, at most linear in the velocities, so that
  ``L = T - V - U`` and ``Q_i = -∂U/∂q_i + d/dt ∂U/∂q_i'``: the Lorentz force on a charge e in the
  fields ``E = -∇φ - ∂A/∂t``, ``B = ∇ × A`` is ``U = e φ - e v·A``.  The energy is then
  ``T + V + U₀`` (``U₀`` the velocity-free part: a magnetic force does no work);
* **Rayleigh's dissipation function** ``F(q, q') = ½ Σ c_ij(q) q_i' q_j'`` (``c`` positive
  semi-definite: friction and damping proportional to the velocities), ``Q_i = -∂F/∂q_i'``; the
  energy then falls at the rate ``2F`` (less the controls' power).

:class:`~mech_envs.systems.hamiltonian_model.HamiltonianModel` starts from H instead; both are a
:class:`MechanicalModel`, which holds what they share: the coordinates, the parameters, the
dissipation function, the generated formulas, the checks and the numpy
:class:`LagrangianSystem`.

Only sympy expressions are accepted, never strings: nothing here calls ``eval`` or
``sympify`` on text, so a model cannot smuggle in code.

Two kinds of time dependence are supported, and they enter the state differently:

* **explicit time** (a constraint that moves on a schedule, a rheonomous one in Goldstein §1.3:
  e.g. a block sliding on a wedge that moves at constant velocity, ``x = v t + q cos α``): L depends on ``t`` itself, so the system's state gets ``t``
  appended as its last component, with ``t' = 1``.  The state stays a complete description and
  the derivative stays a function of the state alone, as the integrators require.
* **driven coordinates** (a constraint moved by an actuator, e.g. a wedge whose acceleration the
  agent chooses): a coordinate listed in ``driven`` has no equation of motion of its own; its
  acceleration is a control input, ``x_d'' = u_d``, and its position and velocity are states.
  Lagrange's equations are then written only for the free coordinates, with ``M_fd u_d`` moved
  to the right-hand side.

Example (the spherical pendulum, θ = 0 upright)::

    t = sp.symbols("t"); m, l, g = sp.symbols("m l g", positive=True)
    theta, phi = sp.Function("theta")(t), sp.Function("phi")(t)
    T = m * (l**2 * theta.diff(t)**2 + l**2 * phi.diff(t)**2 * sp.sin(theta)**2) / 2
    V = m * g * l * (1 + sp.cos(theta))
    model = LagrangianModel(T=T, V=V, coordinates=[theta, phi], time=t)
    model.cyclic_coordinates                          # [phi(t)]
    system = model.to_system(parameters={m: 1.0, l: 1.0, g: 9.81})
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from functools import cached_property

import numpy as np
import sympy as sp
from sympy.core.function import AppliedUndef

from mech_envs.systems.base import System


def _expression(name: str, value) -> sp.Expr:
    """A sympy expression; strings are refused (they would have to be parsed, i.e. evaluated)."""
    if isinstance(value, str):
        raise TypeError(
            f"{name} must be a sympy expression, not a string: build it with sympy objects (strings are never evaluated)"
        )
    if isinstance(value, (int, float)):
        return sp.Float(value) if isinstance(value, float) else sp.Integer(value)
    if not isinstance(value, sp.Expr):
        raise TypeError(f"{name} must be a sympy expression, got {type(value).__name__}")
    return value


def _functions_of_time(name: str, functions: Iterable, time: sp.Symbol) -> list:
    """``functions`` as a list of distinct undefined functions of ``time`` alone, else a ValueError."""
    out = list(functions)
    if not out:
        raise ValueError(f"{name} must name at least one generalised {name[:-1]}")
    for f in out:
        if not (isinstance(f, AppliedUndef) and f.args == (time,)):
            raise ValueError(
                f"each {name[:-1]} must be an undefined function of time alone, like sp.Function('q')({time}); got {f!r}"
            )
    if len(set(out)) != len(out):
        raise ValueError(f"{name} must be distinct, got {out}")
    return out


def _vanishes(expr: sp.Expr) -> bool:
    """Whether ``expr`` is zero everywhere: evaluated at three random points (every symbol uniform in
    [0.3, 1.7]) first, simplified symbolically only if it vanishes at all three (L written in
    Cartesian components keeps a cyclic angle in ``sin²φ + cos²φ``: its symbols alone would say
    it is there)."""
    if expr == 0:
        return True
    symbols = sorted(expr.free_symbols, key=str)
    function = sp.lambdify(symbols, expr, "numpy")
    rng = np.random.default_rng(0)
    for _ in range(3):
        with np.errstate(all="ignore"):
            value = complex(function(*rng.uniform(0.3, 1.7, len(symbols))))
        if np.isfinite(value) and abs(value) > 1e-9:
            return False
    return sp.simplify(expr) == 0


class MechanicalModel:
    """What :class:`LagrangianModel` and :class:`~mech_envs.systems.hamiltonian_model.HamiltonianModel`
    share: generalised coordinates and their symbols, the parameters, Rayleigh's dissipation
    function, the cyclic coordinates' conserved momenta, the generated formulas (:meth:`generated`),
    the checks of a start state and of a ``terminate`` condition, and :meth:`to_system`.

    A model's state is ``(q, s, [t])``: the coordinates, then the second half ``s`` (the velocities
    of a LagrangianModel, the momenta of a HamiltonianModel), then time where the model depends on
    it explicitly.  A subclass gives ``_second`` (the symbols of s), ``second_labels``,
    ``_defining`` (the expressions whose symbols are the parameters), ``_mass_matrix_symbols``,
    ``_energy_symbols``, ``_conserved_symbols``, ``cyclic_coordinates``, ``_key_parts`` and
    ``_rates_lines``.
    """

    #: how the mass matrix is named in the refusals, and what it means for it to fail
    _mass_label = "∂²T/∂q'∂q'"
    _mass_owner = "T"
    _mass_meaning = "T must grow with every velocity"
    #: what the second half of the state is, in the refusals
    _second_what = "their velocities"
    _second_one = "velocity"
    #: the model's expressions, in the refusals ("T and V", "H")
    described = "T and V"

    def _start(self, time, coordinates: Iterable, driven: Iterable = ()) -> None:
        """The shared checks and symbols: ``time``, the coordinates, the driven ones."""
        if not isinstance(time, sp.Symbol):
            raise TypeError(f"time must be a sympy Symbol, got {time!r}")
        self.time = time
        self.coordinates = _functions_of_time("coordinates", coordinates, time)
        self.driven = list(driven)
        for q in self.driven:
            if q not in self.coordinates:
                raise ValueError(
                    f"driven coordinate {q!r} is not one of the coordinates {self.coordinates}"
                )
        self.free = [q for q in self.coordinates if q not in self.driven]
        if not self.free:
            raise ValueError("at least one coordinate must be free (not driven)")
        # Plain symbols stand in for q, q', q'' while differentiating (sympy cannot take ∂/∂q' of a
        # Derivative object directly in every version); Dummy symbols never clash with parameters.
        self._q = {q: sp.Dummy(q.func.__name__) for q in self.coordinates}
        self._qd = {q: sp.Dummy(q.func.__name__ + "_dot") for q in self.coordinates}
        self._qdd = {q: sp.Dummy(q.func.__name__ + "_ddot") for q in self.coordinates}

    # ----- Rayleigh's dissipation function (Goldstein §1.5) ----------------------------------
    def _take_dissipation(self, F) -> None:
        """``F`` checked as Rayleigh's dissipation function: a quadratic form in the velocities
        (of the coordinates, parameters and time), not provably negative."""
        self.F = sp.Integer(0) if F is None else _expression("F", F)
        stray = {f for f in self.F.atoms(AppliedUndef) if f not in self.coordinates}
        if stray:
            raise ValueError(
                f"F contains functions {sorted(map(str, stray))} that are not coordinates: "
                "Rayleigh's dissipation function F(q, q') is written in the coordinates and their velocities"
            )
        self._F = self._to_symbols(self.F)
        if any(s in self._F.free_symbols for s in self._qdd.values()):
            raise ValueError(
                "F may depend on coordinates and velocities only, not on accelerations"
            )
        velocities = [self._qd[q] for q in self.coordinates]
        hessian = sp.hessian(self._F, velocities)
        form = "F must be a quadratic form in the velocities, F = ½ Σ c_ij(q) q_i' q_j' (Rayleigh's dissipation function, Goldstein §1.5)"
        if any(set(velocities) & entry.free_symbols for entry in hessian):
            raise ValueError(form + ": its Hessian in q' depends on q'")
        velocity = sp.Matrix(velocities)
        rest = sp.expand(self._F - (velocity.T * hessian * velocity)[0, 0] / 2)
        if rest != 0 and sp.simplify(rest) != 0:
            raise ValueError(
                form + f": F - ½ q'ᵀ (∂²F/∂q'∂q') q' = {self._to_functions(rest)} "
                "(a term without a velocity or linear in one)"
            )
        for q, entry in zip(self.coordinates, hessian.diagonal()):
            if entry.is_negative:
                raise ValueError(
                    f"F must be >= 0 (2F is the power the friction forces take out): ∂²F/∂{q.func.__name__}'² = "
                    f"{self._to_functions(entry)} is negative"
                )
        self._dissipation_matrix = hessian

    @cached_property
    def _dissipative_forces(self) -> dict:
        """``{q: -∂F/∂q'}`` over the free coordinates, in the velocity symbols (0 without F)."""
        return {q: -sp.diff(self._F, self._qd[q]) for q in self.free}

    @cached_property
    def dissipated(self) -> list:
        """The free coordinates a friction force acts on (``∂F/∂q' ≠ 0``)."""
        return [q for q, force in self._dissipative_forces.items() if not _vanishes(force)]

    @cached_property
    def _dissipation_function(self):
        arguments = [*(self._q[q] for q in self.coordinates), self.time]
        arguments += list(self._parameters_by_name.values())
        return sp.lambdify(arguments, self._dissipation_matrix, "numpy")

    def check_dissipation(self, parameters: Mapping) -> None:
        """Refuse parameters with which F is negative somewhere: ``∂²F/∂q'∂q'`` (constant in q' for a
        quadratic form) is looked at at three random coordinate values (uniform in [-3, 3], t = 0),
        and must be positive semi-definite.  ``parameters``: ``{symbol: value}``."""
        if self.F == 0:
            return
        values = [float(parameters[s]) for s in self._parameters_by_name.values()]
        rng = np.random.default_rng(0)
        for _ in range(3):
            q = rng.uniform(-3.0, 3.0, len(self.coordinates))
            with np.errstate(all="ignore"):
                matrix = np.asarray(
                    self._dissipation_function(*q, 0.0, *values), dtype=np.float64
                ).reshape(len(q), len(q))
            if not np.all(np.isfinite(matrix)):
                continue
            lowest = float(np.linalg.eigvalsh(matrix).min())
            if lowest < -1e-12 * max(1.0, float(np.abs(matrix).max())):
                shown = {str(k): v for k, v in parameters.items()}
                raise ValueError(
                    f"F is negative with the parameters {shown}: ∂²F/∂q'∂q' has the eigenvalue "
                    f"{lowest:.3g} at q = {np.round(q, 3).tolist()} (a dissipation function is >= 0: "
                    "its damping coefficients must be >= 0; declare them sp.Symbol('c', nonnegative=True))"
                )

    # ----- the mass matrix ---------------------------------------------------------------------
    @staticmethod
    def _identically_singular(mass: sp.Matrix) -> bool:
        """Whether det M vanishes everywhere: M evaluated at random points (coordinates, parameters and
        time uniform in [0.3, 1.7]), then, only if every point is singular, simplified symbolically
        (``simplify(det M)`` of a 3-link system took ~1.5 s, this ~10 ms)."""
        symbols = sorted(mass.free_symbols, key=str)
        rng = np.random.default_rng(0)
        function = sp.lambdify(symbols, mass, "numpy")
        for _ in range(3):
            value = np.asarray(function(*rng.uniform(0.3, 1.7, len(symbols))), dtype=np.float64)
            if (
                abs(np.linalg.det(value))
                > 1e-9 * max(1.0, float(np.abs(value).max())) ** value.shape[0]
            ):
                return False
        return sp.simplify(mass.det()) == 0

    def __getstate__(self):
        # a lambdified function does not pickle: it is made again on first use
        lambdified = ("_mass_function", "_dissipation_function")
        return {k: v for k, v in self.__dict__.items() if k not in lambdified}

    @cached_property
    def _mass_function(self):
        """The mass matrix as a numpy function of (coordinates..., second half..., time, parameters
        in name order)."""
        arguments = [*(self._q[q] for q in self.coordinates)]
        arguments += [self._second[q] for q in self.coordinates]
        arguments += [self.time, *self._parameters_by_name.values()]
        return sp.lambdify(arguments, self._mass_matrix_symbols, "numpy")

    def check_mass_matrix(self, state, parameters: Mapping, where: str) -> None:
        """Refuse parameters and a state (the start's: the coordinates, optionally followed by the
        second half) at which the mass matrix (of a HamiltonianModel: ``∂²H/∂p∂p``) is not positive
        definite, naming the cause: a negative or zero parameter it contains (a mass, an inertia), a
        degeneracy at every state with these parameters, or singular coordinates at this one (a
        pole of spherical coordinates).  ``parameters``: ``{symbol: value}``."""
        n = len(self.coordinates)
        state = [float(v) for v in state]
        second = state[n : 2 * n] if len(state) >= 2 * n else [0.0] * n
        values = [float(parameters[s]) for s in self._parameters_by_name.values()]
        mass = self._mass_function

        def smallest_eigenvalue(q):
            with np.errstate(all="ignore"):
                matrix = np.asarray(mass(*q, *second, 0.0, *values), dtype=np.float64)
            if not np.all(np.isfinite(matrix)):
                return np.nan, matrix
            return float(np.linalg.eigvalsh(matrix).min()), matrix

        lowest, matrix = smallest_eigenvalue(state[:n])
        scale = max(1.0, float(np.nanmax(np.abs(matrix)))) if matrix.size else 1.0
        if lowest > 1e-12 * scale:
            return
        shown = {str(k): v for k, v in parameters.items()}
        head = (
            f"the mass matrix {self._mass_label} is {'singular' if abs(lowest) <= 1e-12 * scale else 'not positive definite'} "
            f"at {where} {state} with the parameters {shown} "
            f"(smallest eigenvalue {lowest:.3g}): "
        )
        in_mass = self._mass_matrix_symbols.free_symbols
        culprits = [
            f"{name} = {value:g}"
            for (name, symbol), value in zip(self._parameters_by_name.items(), values)
            if symbol in in_mass and value <= 0
        ]
        owner = self._mass_owner
        if culprits:
            raise ValueError(
                head
                + f"the parameter {', '.join(culprits)} in {owner} leaves {owner} without a positive "
                f"{self._second_one} term (a zero or negative mass or inertia)"
            )
        rng = np.random.default_rng(0)
        elsewhere = [
            smallest_eigenvalue(rng.uniform(-3.0, 3.0, len(self.coordinates)))[0] for _ in range(3)
        ]
        if all(not (e > 1e-12 * scale) for e in elsewhere):
            raise ValueError(
                head
                + f"{owner} is not positive definite at other states either with these parameters: "
                f"choose other parameters ({self._mass_meaning})"
            )
        raise ValueError(
            head + "the coordinates are singular there (a pole of spherical coordinates, say): "
            "move initial_state or choose other coordinates"
        )

    # ----- symbols <-> functions ------------------------------------------------------------
    def _to_symbols(self, expr: sp.Expr) -> sp.Expr:
        t = self.time
        expr = expr.subs({q.diff(t, 2): self._qdd[q] for q in self.coordinates})
        expr = expr.subs({q.diff(t): self._qd[q] for q in self.coordinates})
        return expr.subs({q: self._q[q] for q in self.coordinates})

    def _to_functions(self, expr: sp.Expr) -> sp.Expr:
        t = self.time
        back = {}
        for q in self.coordinates:
            back[self._qdd[q]] = q.diff(t, 2)
            back[self._qd[q]] = q.diff(t)
            back[self._q[q]] = q
        return expr.xreplace(back)

    @cached_property
    def generalized_forces(self) -> dict:
        """The symbol ``Q_<name>`` of the generalised force on each free coordinate."""
        return {q: sp.Symbol(f"Q_{q.func.__name__}") for q in self.free}

    def momentum_label(self, q) -> str:
        """The name of the momentum conjugate to ``q``: ``p_<name>``."""
        return f"p_{q.func.__name__}"

    def _hamilton_rates(self, h: sp.Expr, p_sym: Mapping) -> list:
        """Hamilton's equations with friction, in the symbols of q, p and t: ``q_i' = ∂H/∂p_i`` for
        each free coordinate, then ``p_i' = -∂H/∂q_i - ∂F/∂q_i'`` with the velocities ``∂H/∂p``
        in F (Goldstein §8.1; the controls' ``Q_i`` are added to ``p_i'`` by the caller)."""
        velocities = [sp.diff(h, p_sym[q]) for q in self.free]
        friction = {self._qd[q]: v for q, v in zip(self.free, velocities)}
        forces = [
            -sp.diff(h, self._q[q]) + self._dissipative_forces[q].xreplace(friction)
            for q in self.free
        ]
        return velocities + forces

    # ----- numerics ---------------------------------------------------------------------------
    @cached_property
    def explicitly_time_dependent(self) -> bool:
        """Whether the model contains ``t`` itself (not only through the coordinates)."""
        return any(self.time in e.free_symbols for e in self._defining)

    def parameter_symbols(self) -> set:
        """Symbols other than time and the state's that the model's expressions contain: its parameters."""
        return set(self._parameter_symbols)

    @cached_property
    def _parameter_symbols(self) -> frozenset:
        # found once: every set-up of a system (each episode's, where the parameters vary) reads them
        own = {self.time, *self._q.values(), *self._qd.values(), *self._second.values()}
        found = set().union(*(e.free_symbols for e in self._defining))
        return frozenset(s for s in found if s not in own)

    def parameter_names(self) -> list[str]:
        """The parameter symbols' names, sorted: the order of their slots in a generated record."""
        return list(self.parameters_by_name())

    def parameters_by_name(self) -> dict[str, sp.Symbol]:
        """The parameter symbols by name, in :meth:`parameter_names` order."""
        return dict(self._parameters_by_name)

    @cached_property
    def _parameters_by_name(self) -> dict:
        return {str(s): s for s in sorted(self._parameter_symbols, key=str)}

    def state_labels(self) -> list[str]:
        """The state's components by name: the coordinates, the second half, ``t`` if explicit."""
        names = [q.func.__name__ for q in self.coordinates]
        return names + list(self.second_labels) + (["t"] if self.explicitly_time_dependent else [])

    def generated(self, actuated: Iterable | None = None, terminate=None):
        """The model's formulas as a generated module (:mod:`mech_envs.codegen`), cached on disk by a
        hash of the model's expressions, the coordinates, ``actuated`` and ``terminate``:

        * ``rates(x, u, p, dx)``: ``x' = f(x, u)``, state ``(q, q', [t])`` for a LagrangianModel
          (the mass matrix solved by an elimination printed out for its size: it is symmetric
          positive definite, so no pivoting is needed), ``(q, p, [t])`` for a HamiltonianModel
          (Hamilton's equations); control the actuated generalised forces then the driven
          accelerations; friction ``-∂F/∂q'`` included;
        * ``energy(x, p)``: T + V (+ U's velocity-free part), or H;
        * ``momenta(x, p, v)``: the conjugate momenta of the cyclic coordinates that no force acts
          on (no control, no friction), conserved along every controlled motion, into ``v`` in order;
        * ``terminate(x, p)``: the sympy condition ``terminate`` (False if None).

        The model's parameters are ``p[0..k)``, in :meth:`parameter_names` order.
        """
        from mech_envs import codegen

        actuated = list(self.free if actuated is None else actuated)
        self.check_terminate(terminate)
        names = self.parameter_names()
        key = codegen.key_of(
            *self._key_parts(),
            tuple(actuated),
            terminate if terminate is not None else "none",
            tuple(names),
            *self._key_tail(),
        )
        return codegen.load(key, lambda: self._formula_source(actuated, terminate, names, key))

    def _key_tail(self) -> tuple:
        """What the key holds beyond the parts every model has: F where there is one."""
        return () if self.F == 0 else ("F", self.F)

    def check_terminate(self, terminate) -> None:
        """Refuse a ``terminate`` that is not a relation of the state: not a sympy condition (an
        expression such as ``sp.Abs(x)`` would end every episode at its first step), one that reads
        no component of the state, or one naming a function or symbol that is not the model's (a
        coordinate, its velocity or momentum, a parameter, or ``time`` where the model depends on it)."""
        if terminate is None or isinstance(terminate, bool):
            return
        example = "e.g. sp.Abs(x) > 2.4"
        if not isinstance(terminate, sp.logic.boolalg.Boolean):
            kind = (
                f"the expression {terminate}"
                if isinstance(terminate, sp.Basic)
                else type(terminate).__name__
            )
            raise TypeError(
                f"terminate must be a sympy condition, a relation of the state ({example}), got {kind}"
            )
        t = self.time
        known = [*self.coordinates, *self._second_functions]
        stray = sorted(str(f) for f in terminate.atoms(AppliedUndef) if f not in known)
        # in the state's symbols: t left over is time itself, not the coordinates' argument
        state = {*self._q.values(), *self._second.values()}
        allowed = (
            state | self.parameter_symbols() | ({t} if self.explicitly_time_dependent else set())
        )
        symbols = self._to_symbols(terminate).free_symbols
        if not stray:  # (a stray function's own argument t is no further stray)
            stray = sorted(str(self._to_functions(s)) for s in symbols - allowed)
        if stray:
            raise ValueError(
                f"terminate {terminate} names {', '.join(stray)}, not the model's: its coordinates "
                f"{[str(q) for q in self.coordinates]} and {self._second_what}, its parameters "
                f"{self.parameter_names()}"
                + (f" and time {t}" if self.explicitly_time_dependent else "")
            )
        if not (symbols & state) and terminate is not sp.false:
            raise ValueError(
                f"terminate {terminate} reads no coordinate or {self._second_one}: a relation of the state ({example})"
            )

    def conserved_under(self, actuated: Iterable) -> list:
        """The cyclic coordinates whose momentum no force changes: not actuated and not dissipated (a
        driven coordinate's imposed acceleration does not enter a cyclic coordinate's equation)."""
        actuated = list(actuated)
        return [
            q for q in self.cyclic_coordinates if q not in actuated and q not in self.dissipated
        ]

    def _formula_source(self, actuated, terminate, names, key) -> str:
        from mech_envs import codegen

        n, t = len(self.coordinates), self.time
        x = sp.symbols(f"x_0:{2 * n + 1}")  # q, q' (or p), t
        u = sp.symbols(f"u_0:{len(actuated) + len(self.driven) + 1}")
        p = {sp.Symbol(name): sp.Symbol(f"p_{k}") for k, name in enumerate(names)}
        to_slots = {
            **{self._q[q]: x[i] for i, q in enumerate(self.coordinates)},
            **{self._second[q]: x[n + i] for i, q in enumerate(self.coordinates)},
            t: x[2 * n],
        }
        to_slots.update({s: p[sp.Symbol(str(s))] for s in self.parameter_symbols()})

        def slots(expr):
            return sp.sympify(expr).xreplace(to_slots)

        # every generated formula opens by reading the whole state and parameter record
        reads = [f"    x_{i} = x[{i}]" for i in range(2 * n)]
        reads.append(
            f"    x_{2 * n} = x[{2 * n}]"
            if self.explicitly_time_dependent
            else f"    x_{2 * n} = 0.0"
        )
        reads += [f"    p_{k} = p[{k}]" for k in range(len(names))]
        lines = self._rates_lines(actuated, slots, u, reads, key)
        if self.explicitly_time_dependent:
            lines.append(f"    dx[{2 * n}] = 1.0")
        lines += ["", ""]
        lines += [
            "@formula",
            "def energy(x, p):",
            f'    """{self._energy_what} of the state record."""',
        ] + reads
        lines += codegen.straight_line([("e", slots(self._energy_symbols))]) + [
            "    return e",
            "",
            "",
        ]
        conserved = self.conserved_under(actuated)
        lines += [
            "@formula",
            "def momenta(x, p, v):",
            '    """The momenta of the cyclic coordinates no control acts on."""',
        ] + reads
        if conserved:
            lines += codegen.straight_line(
                [(f"v[{k}]", slots(self._conserved_symbols[q])) for k, q in enumerate(conserved)]
            )
        lines += ["", ""]
        lines += [
            "@formula",
            "def terminate(x, p):",
            '    """The user\'s termination condition."""',
        ] + reads
        if terminate is None or terminate is sp.false or terminate is False:
            lines.append("    return False")
        else:
            condition = self._to_symbols(sp.sympify(terminate))
            lines += codegen.straight_line([("stop", slots(condition))]) + ["    return stop"]
        return (
            codegen.HEADER.format(what=f"{type(self).__name__}.generated", key=key)
            + "\n\n"
            + "\n".join(lines)
            + "\n"
        )

    def to_system(
        self,
        parameters: Mapping | None = None,
        actuated: Iterable | None = None,
        form: str = "lagrangian",
    ) -> LagrangianSystem:
        """A lambdified :class:`~mech_envs.systems.base.System` with numeric ``parameters``.
        Args:
            parameters: ``{symbol: value}`` for every parameter symbol of the model; a value must
                agree with the symbol's declared assumptions (:data:`ASSUMPTIONS`: > 0 for
                ``sp.Symbol("m", positive=True)``, ...), else a ValueError names the symbol.
            actuated: free coordinates that receive a generalised force (the control); all free
                coordinates by default, ``[]`` for none.  Driven coordinates are always controlled
                (by their acceleration).
            form: ``"lagrangian"``, state ``(q..., q'..., [t])``; or ``"hamiltonian"``, state
                ``(q..., p..., [t])`` integrated by Hamilton's equations.
        """
        return LagrangianSystem(self, parameters or {}, actuated, form)


class LagrangianModel(MechanicalModel):
    """A mechanical system given by its kinetic and potential energy in generalised coordinates.

    Args:
        T: kinetic energy, a sympy expression in the coordinates ``q(t)``, their derivatives
            ``q(t).diff(t)``, parameters and (for moving constraints) ``time`` itself.  It must be at
            most quadratic in the velocities with a positive-definite velocity part, as every
            kinetic energy is.
        V: potential energy, a sympy expression in the coordinates, parameters and ``time``.
        coordinates: the generalised coordinates, each an undefined function of ``time`` alone,
            e.g. ``sp.Function("theta")(t)``.
        time: the time symbol.
        driven: coordinates (a subset of ``coordinates``) whose acceleration is prescribed by the
            control instead of following from Lagrange's equations (see the module docstring).
        U: a velocity-dependent potential ``U(q, q', t)``, at most linear in the velocities
            (Goldstein §1.5): ``L = T - V - U``; a charge e in a magnetic field of vector potential
            A has ``U = -e v·A`` (plus ``e φ`` in an electric potential φ).
        F: Rayleigh's dissipation function ``F = ½ Σ c_ij(q) q_i' q_j'``, ``c`` positive
            semi-definite (Goldstein §1.5): the friction forces ``Q_i = -∂F/∂q_i'`` join Lagrange's
            equations, and take energy out at the rate 2F.
    """

    _energy_what = "T + V"

    def __init__(
        self,
        T,
        V,
        coordinates: Iterable,
        time: sp.Symbol,
        driven: Iterable = (),
        *,
        U=None,
        F=None,
    ):
        self._start(time, coordinates, driven)
        self.T = _expression("T", T)
        self.V = _expression("V", V)
        self.U = sp.Integer(0) if U is None else _expression("U", U)
        self._second = self._qd
        self._second_functions = [q.diff(time) for q in self.coordinates]
        self.second_labels = tuple(f"{q.func.__name__}_dot" for q in self.coordinates)
        self.described = "T and V" + "".join(
            f", {name}" for name, e in (("U", self.U), ("F", F)) if e is not None and e != 0
        )
        for name, expr in (("T", self.T), ("V", self.V), ("U", self.U)):
            stray = {f for f in expr.atoms(AppliedUndef) if f not in self.coordinates}
            if stray:
                raise ValueError(
                    f"{name} contains functions {sorted(map(str, stray))} that are not coordinates"
                )
        self._L = self._to_symbols(self.T - self.V - self.U)
        if any(s in self._L.free_symbols for s in self._qdd.values()):
            raise ValueError(
                "T, V and U may depend on coordinates and velocities only, not on accelerations"
                if self.U != 0
                else "T and V may depend on coordinates and velocities only, not on accelerations"
            )
        self._take_dissipation(F)
        self._U = self._to_symbols(self.U)
        if self.U != 0:
            for q in self.coordinates:
                for r in self.coordinates:
                    second = sp.diff(self._U, self._qd[q], self._qd[r])
                    if sp.simplify(second) != 0:
                        raise ValueError(
                            "U must be at most linear in the velocities, U = U0(q, t) - Σ a_i(q, t) q_i' "
                            f"(the Lorentz force's e φ - e v·A; Goldstein §1.5): ∂²U/∂{q.func.__name__}'∂{r.func.__name__}' = "
                            f"{self._to_functions(second)}; a part quadratic in the velocities is kinetic: put it in T"
                        )
        mass = self._mass_matrix_symbols
        velocities = set(self._qd.values())
        if any(velocities & set(entry.free_symbols) for entry in mass):
            raise ValueError(
                "T must be at most quadratic in the velocities (its Hessian in q' depends on q')"
            )
        for q, entry in zip(self.free, mass.diagonal()):
            # a diagonal entry of a positive-definite matrix is > 0: refuse what sympy proves is not
            # (a zero one is a missing velocity, told below)
            if entry.is_nonpositive and not entry.is_zero:
                raise ValueError(
                    f"T must be positive definite in the velocities: ∂²T/∂{q.func.__name__}'² = "
                    f"{self._to_functions(entry)} is never positive (a kinetic energy grows with every velocity)"
                )
        if self._identically_singular(mass):
            missing = [
                q.func.__name__ for q in self.free if self._qd[q] not in self._L.free_symbols
            ]
            raise ValueError(
                "the mass matrix ∂²T/∂q'∂q' of the free coordinates is singular everywhere: "
                + (
                    f"T misses the velocity of {', '.join(missing)}"
                    if missing
                    else "the velocities enter T only in combination (as in (x' + y')²), so "
                    "fewer independent velocities than coordinates: drop a coordinate or use independent ones"
                )
            )

    @cached_property
    def _defining(self) -> tuple:
        return (self._L, self._F)

    # ----- steps 5-7 -------------------------------------------------------------------------
    @property
    def lagrangian(self) -> sp.Expr:
        """``L = T - V - U`` (step 5)."""
        return self.T - self.V - self.U

    @cached_property
    def _energy_symbols(self) -> sp.Expr:
        """``T + V + U₀``, U₀ the velocity-free part of U (``U - Σ q' ∂U/∂q'``, U being linear)."""
        energy = self._to_symbols(self.T + self.V)
        if self.U == 0:
            return energy
        return (
            energy
            + self._U
            - sum(self._qd[q] * sp.diff(self._U, self._qd[q]) for q in self.coordinates)
        )

    @property
    def energy(self) -> sp.Expr:
        """The energy ``T + V + U₀`` in coordinate functions (T + V without U), simplified."""
        return sp.simplify(self._to_functions(self._energy_symbols))

    @cached_property
    def _momenta_symbols(self) -> dict:
        return {q: sp.diff(self._L, self._qd[q]) for q in self.coordinates}

    @cached_property
    def _mass_matrix_symbols(self) -> sp.Matrix:
        """``M_ij = ∂²L/∂q_i'∂q_j'`` over the free coordinates."""
        return sp.Matrix(
            [[sp.diff(self._momenta_symbols[i], self._qd[j]) for j in self.free] for i in self.free]
        )

    @cached_property
    def _lagrange_terms(self):
        """``(M_ff, M_fd, b_f)``: Lagrange's equations read ``M_ff q_f'' + M_fd u_d + b_f = Q_f``
        (friction, ``-∂F/∂q'``, is a force on the right like Q)."""
        t = self.time
        m_fd = (
            sp.Matrix(
                [
                    [sp.diff(self._momenta_symbols[i], self._qd[j]) for j in self.driven]
                    for i in self.free
                ]
            )
            if self.driven
            else None
        )
        b = []
        for i in self.free:
            p = self._momenta_symbols[i]
            # the velocity-dependent part of d/dt (∂L/∂q_i'), then minus ∂L/∂q_i
            dp_dt = sum(sp.diff(p, self._q[j]) * self._qd[j] for j in self.coordinates) + sp.diff(
                p, t
            )
            b.append(dp_dt - sp.diff(self._L, self._q[i]))
        return self._mass_matrix_symbols, m_fd, sp.Matrix(b)

    @cached_property
    def equations_of_motion(self) -> list[sp.Eq]:
        """Lagrange's equations ``d/dt(∂L/∂q') - ∂L/∂q = Q - ∂F/∂q'``, one per free coordinate
        (Goldstein §1.4-1.5)."""
        t = self.time
        out = []
        for q in self.free:
            lhs = sp.diff(
                self._momenta_symbols[q], t
            )  # explicit part only; add the chain rule below
            lhs = (
                sum(
                    sp.diff(self._momenta_symbols[q], self._q[j]) * self._qd[j]
                    + sp.diff(self._momenta_symbols[q], self._qd[j]) * self._qdd[j]
                    for j in self.coordinates
                )
                + lhs
                - sp.diff(self._L, self._q[q])
            )
            rhs = self.generalized_forces[q] + self._to_functions(self._dissipative_forces[q])
            out.append(sp.Eq(sp.simplify(self._to_functions(lhs)), rhs))
        return out

    @cached_property
    def accelerations(self) -> dict:
        """Lagrange's equations solved for the free accelerations, ``{q: q''}``, with ``Q = 0``
        (friction included).

        Driven coordinates' accelerations appear as ``x_d(t).diff(t, 2)``.
        """
        m_ff, m_fd, b = self._lagrange_terms
        rhs = -b + sp.Matrix([self._dissipative_forces[q] for q in self.free])
        if m_fd is not None:
            rhs = rhs - m_fd * sp.Matrix([self._qdd[d] for d in self.driven])
        solution = m_ff.LUsolve(rhs)
        return {q: sp.simplify(self._to_functions(solution[k])) for k, q in enumerate(self.free)}

    # ----- symmetries: cyclic coordinates (Goldstein §2.6, §8.2) -------------------------------
    @cached_property
    def cyclic_coordinates(self) -> list:
        """Free coordinates absent from L (``∂L/∂q = 0``): their conjugate momenta are conserved (with
        Q = 0 and no friction on them)."""
        return [
            q
            for q in self.free
            if self._q[q] not in self._L.free_symbols or _vanishes(sp.diff(self._L, self._q[q]))
        ]

    @cached_property
    def conjugate_momenta(self) -> dict:
        """``{q: ∂L/∂q'}`` for every free coordinate (with U, the canonical momentum: m v + e A)."""
        return {q: sp.simplify(self._to_functions(self._momenta_symbols[q])) for q in self.free}

    @property
    def conserved_momenta(self) -> dict:
        """The conjugate momenta of the cyclic coordinates no friction acts on."""
        return {q: self.conjugate_momenta[q] for q in self.conserved_under([])}

    @property
    def _conserved_symbols(self) -> dict:
        return self._momenta_symbols

    @cached_property
    def _jacobi_symbols(self) -> sp.Expr:
        """``h = Σ_f q_f' ∂L/∂q_f' - L`` (the Hamiltonian in velocity form)."""
        return sum(self._qd[q] * self._momenta_symbols[q] for q in self.free) - self._L

    @cached_property
    def jacobi_integral_conserved(self) -> bool:
        """``dh/dt = -∂L/∂t - 2F``-like along free motion: h is conserved when L has no explicit time
        and no driven coordinate's position (driven ones move at constant velocity when
        uncontrolled), and no friction acts."""
        explicit = [self.time] + [self._q[d] for d in self.driven]
        return not self.dissipated and all(sp.simplify(sp.diff(self._L, s)) == 0 for s in explicit)

    # ----- the Hamiltonian: Legendre transform of L (Goldstein §8.1) ---------------------------
    @cached_property
    def momenta(self) -> dict:
        """The momentum function ``p_<name>(t)`` conjugate to each free coordinate."""
        return {q: sp.Function(f"p_{q.func.__name__}")(self.time) for q in self.free}

    @cached_property
    def _hamiltonian_symbols(self):
        """H(q, p, t) in symbols, and the momentum symbols; by Legendre transform of L."""
        if self.driven:
            raise ValueError("the Hamiltonian form is built for models without driven coordinates")
        p_sym = {q: sp.Dummy(f"p_{q.func.__name__}") for q in self.free}
        # p = M q' + c is linear in q' (T is at most quadratic): solve for the velocities
        velocities = [self._qd[q] for q in self.free]
        equations = [sp.Eq(p_sym[q], self._momenta_symbols[q]) for q in self.free]
        solution = sp.solve(equations, velocities, dict=True)[0]
        h = self._jacobi_symbols.subs(solution)
        return sp.simplify(h), p_sym

    @cached_property
    def hamiltonian(self) -> sp.Expr:
        """``H(q, p, t) = Σ p q' - L`` with q' eliminated, in coordinate and momentum functions."""
        h, p_sym = self._hamiltonian_symbols
        return self._to_functions(h).xreplace({p_sym[q]: self.momenta[q] for q in self.free})

    @cached_property
    def hamilton_equations(self) -> list[sp.Eq]:
        """The 2n first-order equations ``q' = ∂H/∂p``, ``p' = -∂H/∂q - ∂F/∂q' + Q`` (Goldstein §8.1; Arnold §15)."""
        h, p_sym = self._hamiltonian_symbols

        def back(e):
            return self._to_functions(e).xreplace({p_sym[q]: self.momenta[q] for q in self.free})

        rates = self._hamilton_rates(h, p_sym)
        nf, t = len(self.free), self.time
        out = [sp.Eq(q.diff(t), back(rates[k])) for k, q in enumerate(self.free)]
        out += [
            sp.Eq(self.momenta[q].diff(t), back(rates[nf + k]) + self.generalized_forces[q])
            for k, q in enumerate(self.free)
        ]
        return out

    # ----- generated formulas -------------------------------------------------------------------
    def _key_parts(self) -> tuple:
        return (
            "lagrangian formulas v6",
            self.T,
            self.V,
            tuple(self.coordinates),
            tuple(self.driven),
            self.time,
        )

    def _key_tail(self) -> tuple:
        return (() if self.U == 0 else ("U", self.U)) + super()._key_tail()

    def _rates_lines(self, actuated, slots, u, reads, key) -> list[str]:
        """``rates``: Lagrange's equations, the mass matrix solved by printed elimination."""
        from mech_envs import codegen

        n = len(self.coordinates)
        m_ff, m_fd, b = self._lagrange_terms
        nf = len(self.free)
        force = {q: u[k] for k, q in enumerate(actuated)}
        driven_acc = [u[len(actuated) + k] for k in range(len(self.driven))]
        outputs = [(f"m_{i}_{j}", slots(m_ff[i, j])) for i in range(nf) for j in range(i, nf)]
        for i, q in enumerate(self.free):
            rhs = force.get(q, 0) - slots(b[i])
            if q in self.dissipated:
                rhs += slots(self._dissipative_forces[q])
            if m_fd is not None:
                rhs -= sum(slots(m_fd[i, d]) * driven_acc[d] for d in range(len(self.driven)))
            outputs.append((f"r_{i}", rhs))
        lines = [
            "@formula",
            "def rates(x, u, p, dx):",
            f'    """q\' and q\'\' (and 1 for t) of the state record under the controls ({key})."""',
        ]
        lines += reads
        lines += [f"    u_{k} = u[{k}]" for k in range(len(actuated) + len(self.driven))]
        lines += codegen.straight_line(outputs)
        # M a = r, M symmetric positive definite: elimination without pivoting, printed for nf
        for i in range(nf):
            for j in range(i):
                lines.append(f"    m_{i}_{j} = m_{j}_{i}")
        for k in range(nf):
            for i in range(k + 1, nf):
                lines.append(f"    f_{i}_{k} = m_{i}_{k} / m_{k}_{k}")
                for j in range(k + 1, nf):
                    lines.append(f"    m_{i}_{j} = m_{i}_{j} - f_{i}_{k} * m_{k}_{j}")
                lines.append(f"    r_{i} = r_{i} - f_{i}_{k} * r_{k}")
        for i in reversed(range(nf)):
            known = " - ".join([f"r_{i}"] + [f"m_{i}_{j} * a_{j}" for j in range(i + 1, nf)])
            lines.append(f"    a_{i} = ({known}) / m_{i}_{i}")
        for i in range(n):
            lines.append(f"    dx[{i}] = x_{n + i}")
        for k, q in enumerate(self.free):
            lines.append(f"    dx[{n + self.coordinates.index(q)}] = a_{k}")
        for d, q in enumerate(self.driven):
            lines.append(f"    dx[{n + self.coordinates.index(q)}] = u_{len(actuated) + d}")
        return lines


#: the sympy assumptions a parameter's value is held to: (assumption, the value's test, what it says)
ASSUMPTIONS = (
    ("positive", lambda v: v > 0, "> 0"),
    ("negative", lambda v: v < 0, "< 0"),
    ("nonnegative", lambda v: v >= 0, ">= 0"),
    ("nonpositive", lambda v: v <= 0, "<= 0"),
    ("nonzero", lambda v: v != 0, "!= 0"),
    ("integer", lambda v: float(v).is_integer(), "an integer"),
)


def check_assumptions(symbol: sp.Symbol, value: float) -> None:
    """Refuse a value that contradicts what ``symbol`` is declared to be (``sp.Symbol("m",
    positive=True)`` and 0, say): a ValueError naming the symbol, its assumption and the value."""
    for assumption, holds, meaning in _assumptions_of(symbol):
        if not holds(value):
            raise ValueError(
                f"parameter {symbol} is declared {assumption} (sp.Symbol({str(symbol)!r}, "
                f"{assumption}=True)): it must be {meaning}, got {value!r}"
            )


def _declared(symbol: sp.Symbol) -> str:
    """How ``symbol`` was declared, as far as :data:`ASSUMPTIONS` go: ``sp.Symbol('m', positive=True)``."""
    declared = [entry[0] for entry in _assumptions_of(symbol)]
    implied = {"positive": ("nonnegative", "nonzero"), "negative": ("nonpositive", "nonzero")}
    shown = [a for a in declared if not any(a in implied.get(b, ()) for b in declared)]
    flags = "".join(f", {name}=True" for name in shown)
    return f"sp.Symbol({str(symbol)!r}{flags})"


@functools.lru_cache(maxsize=4096)
def _assumptions_of(symbol: sp.Symbol) -> tuple:
    """The entries of :data:`ASSUMPTIONS` that ``symbol`` is declared with (asked once per symbol:
    every episode's set-up checks its values)."""
    return tuple(entry for entry in ASSUMPTIONS if getattr(symbol, f"is_{entry[0]}"))


def _batched(function, batch_shape) -> np.ndarray:
    """Stack a lambdified list of expressions on a new last axis (constants broadcast)."""
    return np.stack(
        [np.broadcast_to(np.asarray(v, dtype=np.float64), batch_shape) for v in function], axis=-1
    )


class LagrangianSystem(System):
    """The :class:`~mech_envs.systems.base.System` of a :class:`MechanicalModel` (made by
    ``to_system``): of a :class:`LagrangianModel` in either form, of a
    :class:`~mech_envs.systems.hamiltonian_model.HamiltonianModel` in the Hamiltonian one.

    State ``(q_1..q_n, q_1'..q_n')`` in the order of ``model.coordinates`` (``p`` instead of ``q'``
    for the free coordinates in the Hamiltonian form), with ``t`` appended when the model depends
    on time explicitly.  Control: the generalised forces ``Q`` of the actuated free coordinates (N
    or N·m, whatever the coordinate's conjugate unit is), then the accelerations of the driven ones.
    Friction (Rayleigh's F) is part of the rates.  Invariants: ``energy`` (T + V + U₀, or H;
    always reported, conserved only without friction), the momenta ``p_<name>`` of the cyclic
    coordinates no friction acts on, and ``jacobi_integral`` h when it is conserved but differs
    from the energy.  Pickles by rebuilding the lambdified functions from the model.
    """

    def __init__(
        self, model: MechanicalModel, parameters: Mapping, actuated: Iterable | None, form: str
    ):
        if form not in ("lagrangian", "hamiltonian"):
            raise ValueError(f'form must be "lagrangian" or "hamiltonian", got {form!r}')
        self.model, self.form = model, form
        values = {}
        for symbol, value in dict(parameters).items():
            if not isinstance(symbol, sp.Symbol):
                raise TypeError(f"parameter keys must be sympy Symbols, got {symbol!r}")
            # float("1.0") would take a string: strings are never read
            if isinstance(value, (str, bytes)):
                raise TypeError(f"parameter {symbol} must be a number, got the string {value!r}")
            v = float(value)
            if not np.isfinite(v):
                raise ValueError(f"parameter {symbol} must be finite, got {value!r}")
            check_assumptions(symbol, v)
            values[symbol] = v
        unknown = set(values) - model.parameter_symbols()
        by_name = model.parameters_by_name()
        alike = sorted(str(s) for s in unknown if str(s) in by_name)
        if alike:  # sympy's symbols of one name but other assumptions are different symbols
            raise ValueError(
                f"parameters names {', '.join(alike)} with other assumptions than {model.described}'s "
                f"{', '.join(_declared(by_name[n]) for n in alike)}: sympy takes them for other "
                "symbols; key the values by the model's own"
            )
        if unknown:
            raise ValueError(
                f"parameters names symbols that {model.described} do not contain: {sorted(map(str, unknown))}; "
                f"the model's parameters: {sorted(map(str, model.parameter_symbols()))}"
            )
        missing = model.parameter_symbols() - set(values)
        if missing:
            raise ValueError(f"parameters lacks values for {sorted(map(str, missing))}")
        model.check_dissipation(values)
        self.parameters = values
        self.actuated = list(model.free if actuated is None else actuated)
        for q in self.actuated:
            if q not in model.free:
                raise ValueError(
                    f"actuated coordinate {q!r} is not a free coordinate of the model ({model.free})"
                )
        if form == "hamiltonian" and model.driven:
            raise ValueError("the Hamiltonian form is built for models without driven coordinates")
        self._build()

    def __getstate__(self):
        return {
            "model": self.model,
            "parameters": self.parameters,
            "actuated": self.actuated,
            "form": self.form,
        }

    def __setstate__(self, state):
        self.__init__(state["model"], state["parameters"], state["actuated"], state["form"])

    def _build(self) -> None:
        model = self.model
        names = [q.func.__name__ for q in model.coordinates]
        self.time_dependent = model.explicitly_time_dependent
        second = (
            [model.momentum_label(q) for q in model.coordinates]
            if self.form == "hamiltonian"
            else list(model.second_labels)
        )
        self.state_labels = tuple(names + second + (["t"] if self.time_dependent else []))
        self.control_labels = tuple(
            [f"Q_{q.func.__name__}" for q in self.actuated]
            + [f"{q.func.__name__}_ddot" for q in model.driven]
        )
        n, nf = len(model.coordinates), len(model.free)
        self._n, self._nf = n, nf
        self._free_index = [model.coordinates.index(q) for q in model.free]
        self._driven_index = [model.coordinates.index(q) for q in model.driven]
        self._actuated_index = [model.free.index(q) for q in self.actuated]
        self._lambdified = (
            False  # the numpy functions are made on first use (a registered env needs none)
        )

    def _lambdify(self) -> None:
        """The model's expressions as numpy functions (sympy's lambdify): the reference path."""
        if self._lambdified:
            return
        model, t = self.model, self.model.time
        q_sym = [model._q[q] for q in model.coordinates]
        qd_sym = [model._qd[q] for q in model.coordinates]
        subs = self.parameters

        def lam(args, exprs):
            return sp.lambdify(args, [sp.sympify(e).subs(subs) for e in exprs], "numpy", cse=True)

        if self.form == "lagrangian":
            args = q_sym + qd_sym + [t]
            m_ff, m_fd, b = model._lagrange_terms
            self._mass = lam(args, list(m_ff))
            # friction is a force on the right: b - (-∂F/∂q')
            friction = model._dissipative_forces
            self._bias = lam(args, [b[k] - friction[q] for k, q in enumerate(model.free)])
            self._coupling = lam(args, list(m_fd)) if m_fd is not None else None
            self._energy = lam(args, [model._energy_symbols])
            momenta = {q: model._momenta_symbols[q] for q in model.conserved_under([])}
            jacobi = model._jacobi_symbols
        else:
            h, p_sym = model._hamiltonian_symbols
            p_list = [p_sym[q] for q in model.free]
            args = q_sym + p_list + [t]
            self._hamilton = lam(args, model._hamilton_rates(h, p_sym))
            self._energy_h = lam(args, [h])
            momenta = {q: p_sym[q] for q in model.conserved_under([])}
            jacobi = None
        self._momenta = lam(args, list(momenta.values())) if momenta else None
        self._momentum_names = [model.momentum_label(q) for q in momenta]
        self._jacobi = None
        if self.form == "lagrangian" and model.jacobi_integral_conserved:
            if sp.simplify(jacobi - model._energy_symbols) != 0:
                self._jacobi = lam(args, [jacobi])
        self._lambdified = True

    # ----- helpers ------------------------------------------------------------------------------
    def _columns(self, state: np.ndarray) -> list:
        cols = [state[..., i] for i in range(2 * self._n)]
        cols.append(state[..., -1] if self.time_dependent else np.zeros(state.shape[:-1]))
        return cols

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(q', q'', [1])`` (or ``(q', p', [1])``) of shape (..., n) for controls (..., m)."""
        self._lambdify()
        state = np.asarray(state, dtype=np.float64)
        control = np.asarray(control, dtype=np.float64)
        batch = state.shape[:-1]
        cols = self._columns(state)
        n, nf = self._n, self._nf
        forces = np.zeros(batch + (nf,))
        na = len(self.actuated)
        if na:
            forces[..., self._actuated_index] = control[..., :na]
        if self.form == "hamiltonian":
            rates = _batched(self._hamilton(*cols), batch)
            rates = np.concatenate([rates[..., :nf], rates[..., nf:] + forces], axis=-1)
            parts = [rates]
        else:
            rhs = forces - _batched(self._bias(*cols), batch)
            if self._coupling is not None:
                driven_acc = control[..., na:]
                coupling = _batched(self._coupling(*cols), batch).reshape(
                    batch + (nf, len(self.model.driven))
                )
                rhs = rhs - np.einsum("...ij,...j->...i", coupling, driven_acc)
            mass = _batched(self._mass(*cols), batch).reshape(batch + (nf, nf))
            free_acc = (
                rhs / mass[..., 0] if nf == 1 else np.linalg.solve(mass, rhs[..., None])[..., 0]
            )
            acc = np.zeros(batch + (n,))
            acc[..., self._free_index] = free_acc
            if self.model.driven:
                acc[..., self._driven_index] = control[..., na:]
            parts = [state[..., n : 2 * n], acc]
        if self.time_dependent:
            parts.append(np.ones(batch + (1,)))
        return np.concatenate(parts, axis=-1)

    def mass_matrix(self, state: np.ndarray) -> np.ndarray:
        """``M_ff = ∂²L/∂q_f'∂q_f'`` of the free coordinates at state(s) (..., n) -> (..., nf, nf) (Lagrangian form)."""
        self._lambdify()
        state = np.asarray(state, dtype=np.float64)
        batch = state.shape[:-1]
        return _batched(self._mass(*self._columns(state)), batch).reshape(
            batch + (self._nf, self._nf)
        )

    def energy(self, state: np.ndarray) -> np.ndarray:
        """T + V + U₀ (J) in the Lagrangian form; H in the Hamiltonian form (the same for natural systems)."""
        self._lambdify()
        state = np.asarray(state, dtype=np.float64)
        f = self._energy if self.form == "lagrangian" else self._energy_h
        return _batched(f(*self._columns(state)), state.shape[:-1])[..., 0]

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        self._lambdify()
        state = np.asarray(state, dtype=np.float64)
        cols, batch = self._columns(state), state.shape[:-1]
        out = {"energy": self.energy(state)}
        if self._momenta is not None:
            values = _batched(self._momenta(*cols), batch)
            out.update({name: values[..., k] for k, name in enumerate(self._momentum_names)})
        if self._jacobi is not None:
            out["jacobi_integral"] = _batched(self._jacobi(*cols), batch)[..., 0]
        return out
