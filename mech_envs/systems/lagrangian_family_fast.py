"""Compiled fast paths of :class:`~mech_envs.systems.sliding_wedge.SlidingWedge` and
:class:`~mech_envs.systems.spherical_pendulum.SphericalPendulum` (numba, cached on disk).

No equation is written here: the kernels inline the family's equations
(:mod:`~mech_envs.systems.lagrangian_family_formulas`), the very functions the systems' numpy
``derivative`` and ``project`` call on arrays, and RK4 is :func:`mech_envs.integrators.rk4_step`
itself, compiled in.  What is here is the loops;
tests/test_fast.py holds each kernel to ``integrate_reference`` at 1e-12.

Layout as in :mod:`mech_envs.systems.rigid_body_fast`, for the same measured reason: the batch as
components x rows, the row loop innermost and branch-free, so that LLVM vectorises across rows.

Each kernel is a closure over :func:`mech_envs.fast.stamp` of the functions it inlines, so that an
edit of the physics compiles anew rather than loading a cached kernel with the old equations.
"""

from __future__ import annotations

import numpy as np

from mech_envs import integrators
from mech_envs.fast import inline, njit, stamp
from mech_envs.integrators import inlined_rk4_step
from mech_envs.systems import lagrangian_family_formulas as equations

_wedge_rates = inline(equations.wedge_rates)
_acceleration = inline(equations.pendulum_acceleration)
_onto_sphere = inline(equations.onto_sphere)


@inline
def _wedge_stage_rates(y, a):
    """:func:`~mech_envs.systems.lagrangian_family_formulas.wedge_rates` of the state tuple ``y`` with
    the row's wedge acceleration, g sin α and cos α ``a``."""
    return _wedge_rates(y[0], y[1], y[2], y[3], a[0], a[1], a[2])


@inline
def _pendulum_rates(y, a):
    """``(v, a(r, v))`` of the bob's state tuple ``y`` with the row's torques and parameters ``a``."""
    acceleration = _acceleration(
        y[0], y[1], y[2], y[3], y[4], y[5], a[0], a[1], a[2], a[3], a[4], a[5]
    )
    return (y[3], y[4], y[5], acceleration[0], acceleration[1], acceleration[2])


def _wedge_kernel(cache_key):
    def rk4_wedge(x, u, g_sin, cos, dt, substeps):
        """``substeps`` RK4 steps over ``dt`` of the columns of ``x`` (4, B) in place, wedge accelerations ``u`` (1, B);
        ``g_sin`` and ``cos`` per row, (B,) each."""
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key, see the module docstring)
        h = dt / substeps
        Q, QD, XW, VW, A = x[0], x[1], x[2], x[3], u[0]
        for _ in range(substeps):
            for r in range(x.shape[1]):
                y, row = (Q[r], QD[r], XW[r], VW[r]), (A[r], g_sin[r], cos[r])
                Q[r], QD[r], XW[r], VW[r] = inlined_rk4_step(_wedge_stage_rates, y, row, h)
        return x

    return njit(rk4_wedge)


def _pendulum_kernel(cache_key):
    def rk4_pendulum(x, u, mass, gravity, beta, length, dt, substeps):
        """``substeps`` RK4 steps over ``dt`` of the columns of ``x`` (6, B) in place, pivot torques ``u``
        (2, B), then the projection onto the sphere; ``mass, gravity, beta, length`` per row, (B,) each."""
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key, see the module docstring)
        h = dt / substeps
        X, Y, Z, VX, VY, VZ, TX, TY = x[0], x[1], x[2], x[3], x[4], x[5], u[0], u[1]
        for _ in range(substeps):
            for r in range(x.shape[1]):
                y = (X[r], Y[r], Z[r], VX[r], VY[r], VZ[r])
                row = (TX[r], TY[r], mass[r], gravity[r], beta[r], length[r])
                X[r], Y[r], Z[r], VX[r], VY[r], VZ[r] = inlined_rk4_step(_pendulum_rates, y, row, h)
        for r in range(x.shape[1]):
            X[r], Y[r], Z[r], VX[r], VY[r], VZ[r] = _onto_sphere(
                X[r], Y[r], Z[r], VX[r], VY[r], VZ[r], length[r]
            )
        return x

    return njit(rk4_pendulum)


_rk4_wedge = _wedge_kernel(stamp(equations.wedge_rates, integrators))
_rk4_pendulum = _pendulum_kernel(
    stamp(equations.pendulum_acceleration, equations.onto_sphere, integrators)
)


def integrate_wedge(
    rows: np.ndarray, controls: np.ndarray, g_sin: float, cos: float, dt: float, substeps: int
) -> np.ndarray:
    """RK4 of the wedge states (B, 4) under wedge accelerations (B, 1), one wedge for all rows: a new
    (B, 4) array."""
    columns = np.array(rows.T, order="C")  # always a copy: the kernel works in place
    each = np.ones(rows.shape[0])
    _rk4_wedge(columns, np.ascontiguousarray(controls.T), g_sin * each, cos * each, dt, substeps)
    return np.ascontiguousarray(columns.T)


def integrate_pendulum(
    rows: np.ndarray,
    controls: np.ndarray,
    mass: float,
    gravity: float,
    beta: float,
    length: float,
    dt: float,
    substeps: int,
) -> np.ndarray:
    """RK4 and projection of the bob states (B, 6) under pivot torques (B, 2), one pendulum for all
    rows: a new (B, 6) array."""
    columns = np.array(rows.T, order="C")
    each = np.ones(rows.shape[0])
    _rk4_pendulum(
        columns,
        np.ascontiguousarray(controls.T),
        mass * each,
        gravity * each,
        beta * each,
        length * each,
        dt,
        substeps,
    )
    return np.ascontiguousarray(columns.T)
