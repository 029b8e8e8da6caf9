"""Hamilton's method as code: a symbolic H(q, p, t) -> Hamilton's equations.

Goldstein, *Classical Mechanics* (3rd ed.) §8.1; Arnold, *Mathematical Methods of Classical
Mechanics* §15.  The user gives the Hamiltonian as a sympy expression in coordinate functions
``q(t)`` and momentum functions ``p(t)`` (both undefined functions of time), and
:class:`HamiltonianModel` writes the 2n first-order equations, with the generalised forces of the
controls and of friction entering the momenta's::

    q_i' = ∂H/∂p_i,     p_i' = -∂H/∂q_i - ∂F/∂q_i' + Q_i

``F`` is Rayleigh's dissipation function in the velocities (Goldstein §1.5), read at the
velocities ``q' = ∂H/∂p``.  A velocity-dependent potential has no separate argument here: it is
part of H through the canonical momentum (Goldstein §8.1, the charged particle:
``H = |p - e A|² / 2m + e φ``).

The model is a :class:`~mech_envs.systems.lagrangian_model.MechanicalModel`, like
:class:`~mech_envs.systems.lagrangian_model.LagrangianModel`: the same parameters, checks,
generated formulas (``rates`` here prints Hamilton's equations), numpy
:class:`~mech_envs.systems.lagrangian_model.LagrangianSystem` (in its Hamiltonian form) and env
(:class:`~mech_envs.envs.lagrangian_env.LagrangianEnv`, state ``(q, p, [t])``).

Example (the spherical pendulum, θ = 0 upright)::

    t = sp.symbols("t"); m, l, g = sp.symbols("m l g", positive=True)
    theta, phi = sp.Function("theta")(t), sp.Function("phi")(t)
    p_theta, p_phi = sp.Function("p_theta")(t), sp.Function("p_phi")(t)
    H = p_theta**2 / (2*m*l**2) + p_phi**2 / (2*m*l**2*sp.sin(theta)**2) + m*g*l*(1 + sp.cos(theta))
    model = HamiltonianModel(H, [theta, phi], [p_theta, p_phi], t)
    model.cyclic_coordinates                          # [phi(t)]
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import cached_property

import sympy as sp
from sympy.core.function import AppliedUndef

from mech_envs.systems.lagrangian_model import (
    MechanicalModel,
    _expression,
    _functions_of_time,
    _vanishes,
)


class HamiltonianModel(MechanicalModel):
    """A mechanical system given by its Hamiltonian in generalised coordinates and momenta.

    Args:
        H: the Hamiltonian, a sympy expression in the coordinates, the momenta, parameters and
            (where it depends on it explicitly) ``time``; no velocities.  Its Hessian in the
            momenta (the inverse mass matrix) must be positive definite, as a kinetic energy's is.
        coordinates: the generalised coordinates, each an undefined function of ``time`` alone,
            e.g. ``sp.Function("theta")(t)``.
        momenta: the conjugate momenta, one per coordinate and in its order, undefined functions
            of time too, e.g. ``sp.Function("p_theta")(t)``; their names name the state's second
            half.
        time: the time symbol.
        F: Rayleigh's dissipation function ``½ Σ c_ij(q) q_i' q_j'`` in the coordinates' velocities
            ``q.diff(t)`` (Goldstein §1.5), evaluated at ``q' = ∂H/∂p``: its forces ``-∂F/∂q'``
            enter ``p'``.
    """

    _mass_label = "∂²H/∂p∂p"
    _mass_owner = "H"
    _mass_meaning = "H must grow with every momentum"
    _second_what = "their momenta"
    _second_one = "momentum"
    _energy_what = "H"

    def __init__(self, H, coordinates: Iterable, momenta: Iterable, time: sp.Symbol, *, F=None):
        self._start(time, coordinates)
        self.H = _expression("H", H)
        momenta = _functions_of_time("momenta", momenta, time)
        if len(momenta) != len(self.coordinates):
            raise ValueError(
                f"momenta must name one momentum per coordinate, in the coordinates' order: "
                f"{len(momenta)} momenta {momenta} for {len(self.coordinates)} coordinates {self.coordinates}"
            )
        both = [p for p in momenta if p in self.coordinates]
        if both:
            raise ValueError(f"{both} cannot be both a coordinate and a momentum")
        self.momenta = dict(zip(self.coordinates, momenta))
        self._second_functions = momenta
        self.second_labels = tuple(p.func.__name__ for p in momenta)
        self._p = {q: sp.Dummy(p.func.__name__) for q, p in self.momenta.items()}
        self._second = self._p
        self.described = "H" + (", F" if F is not None and F != 0 else "")
        stray = {f for f in self.H.atoms(AppliedUndef) if f not in self.coordinates + momenta}
        if stray:
            raise ValueError(
                f"H contains functions {sorted(map(str, stray))} that are neither coordinates nor momenta"
            )
        if self.H.atoms(sp.Derivative):
            raise ValueError(
                f"H is a function of the coordinates and momenta, not of velocities: it contains "
                f"{sorted(map(str, self.H.atoms(sp.Derivative)))} (write the velocities through the momenta)"
            )
        self._H = self._to_symbols(self.H)
        missing = [
            str(p) for q, p in self.momenta.items() if self._p[q] not in self._H.free_symbols
        ]
        if missing:
            raise ValueError(
                f"H is not a function of the momenta {', '.join(missing)}: q' = ∂H/∂p would vanish "
                "(each given momentum must be conjugate to its coordinate, in the coordinates' order)"
            )
        self._take_dissipation(F)
        mass = self._mass_matrix_symbols
        for q, entry in zip(self.coordinates, mass.diagonal()):
            if entry.is_nonpositive:
                raise ValueError(
                    f"H must be positive definite in the momenta: ∂²H/∂{self.momenta[q].func.__name__}² = "
                    f"{self._to_functions(entry)} is never positive (a kinetic energy grows with every momentum)"
                )
        if self._identically_singular(mass):
            raise ValueError(
                "∂²H/∂p∂p is singular everywhere: the momenta enter H only in combination (as in "
                "(p_x + p_y)²), so q' = ∂H/∂p cannot be solved for p: drop a coordinate or use independent ones"
            )

    # ----- symbols <-> functions ------------------------------------------------------------
    def _to_symbols(self, expr: sp.Expr) -> sp.Expr:
        expr = expr.subs({p: self._p[q] for q, p in self.momenta.items()})
        return super()._to_symbols(expr)

    def _to_functions(self, expr: sp.Expr) -> sp.Expr:
        return (
            super()._to_functions(expr).xreplace({self._p[q]: p for q, p in self.momenta.items()})
        )

    @cached_property
    def _defining(self) -> tuple:
        return (self._H, self._F)

    # ----- Hamilton's equations (Goldstein §8.1) ------------------------------------------------
    @property
    def hamiltonian(self) -> sp.Expr:
        """H, as given."""
        return self.H

    @cached_property
    def _hamiltonian_symbols(self):
        """H in symbols, and the momentum symbols (as a LagrangianModel's Legendre transform gives them)."""
        return self._H, self._p

    @cached_property
    def _mass_matrix_symbols(self) -> sp.Matrix:
        """``∂²H/∂p_i∂p_j``, the inverse of the mass matrix where H is quadratic in p."""
        return sp.hessian(self._H, [self._p[q] for q in self.coordinates])

    @cached_property
    def velocities(self) -> dict:
        """``{q: q' = ∂H/∂p}`` in coordinate and momentum functions."""
        return {q: self._to_functions(sp.diff(self._H, self._p[q])) for q in self.coordinates}

    @cached_property
    def hamilton_equations(self) -> list[sp.Eq]:
        """``q' = ∂H/∂p`` and ``p' = -∂H/∂q - ∂F/∂q' + Q`` (Goldstein §8.1; Arnold §15)."""
        rates = self._hamilton_rates(self._H, self._p)
        n, t = len(self.coordinates), self.time
        out = [
            sp.Eq(q.diff(t), self._to_functions(rates[k])) for k, q in enumerate(self.coordinates)
        ]
        out += [
            sp.Eq(p.diff(t), self._to_functions(rates[n + k]) + self.generalized_forces[q])
            for k, (q, p) in enumerate(self.momenta.items())
        ]
        return out

    @property
    def energy(self) -> sp.Expr:
        """H: conserved where it has no explicit time and no friction acts."""
        return self.H

    @property
    def _energy_symbols(self) -> sp.Expr:
        return self._H

    # ----- symmetries: cyclic coordinates (Goldstein §8.2) --------------------------------------
    @cached_property
    def cyclic_coordinates(self) -> list:
        """Coordinates absent from H: their momenta are conserved (with Q = 0 and no friction on them)."""
        return [
            q
            for q in self.coordinates
            if self._q[q] not in self._H.free_symbols or _vanishes(sp.diff(self._H, self._q[q]))
        ]

    @property
    def conserved_momenta(self) -> dict:
        """The momenta of the cyclic coordinates no friction acts on."""
        return {q: self.momenta[q] for q in self.conserved_under([])}

    @property
    def _conserved_symbols(self) -> dict:
        return self._p

    def momentum_label(self, q) -> str:
        """The name of the momentum conjugate to ``q``: the given function's."""
        return self.momenta[q].func.__name__

    # ----- numerics -----------------------------------------------------------------------------
    def _key_parts(self) -> tuple:
        return (
            "hamiltonian formulas v1",
            self.H,
            tuple(self.coordinates),
            tuple(self.momenta.values()),
            self.time,
        )

    def _rates_lines(self, actuated, slots, u, reads, key) -> list[str]:
        """``rates``: Hamilton's equations, the actuated forces added to their momenta's rates."""
        from mech_envs import codegen

        n = len(self.coordinates)
        rates = self._hamilton_rates(self._H, self._p)
        force = {q: u[k] for k, q in enumerate(actuated)}
        outputs = [(f"dx[{i}]", slots(rates[i])) for i in range(n)]
        outputs += [
            (f"dx[{n + i}]", slots(rates[n + i]) + force.get(q, 0))
            for i, q in enumerate(self.coordinates)
        ]
        lines = [
            "@formula",
            "def rates(x, u, p, dx):",
            f'    """q\' and p\' (and 1 for t) of the state record under the controls ({key})."""',
        ]
        lines += reads
        lines += [f"    u_{k} = u[{k}]" for k in range(len(actuated))]
        return lines + codegen.straight_line(outputs)

    def to_system(self, parameters=None, actuated=None, form: str = "hamiltonian"):
        """The numpy :class:`~mech_envs.systems.lagrangian_model.LagrangianSystem` in the Hamiltonian
        form, state ``(q..., p..., [t])`` (see :meth:`MechanicalModel.to_system`)."""
        if form != "hamiltonian":
            raise ValueError(
                f"a HamiltonianModel has the Hamiltonian form only (state (q, p)), got form={form!r}"
            )
        return super().to_system(parameters, actuated, form)


__all__ = ["HamiltonianModel"]
