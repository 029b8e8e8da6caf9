"""The compiled fast path of :class:`~mech_envs.systems.low_thrust.RocketTwoBody` (numba, cached on disk).

The rocket's equations, written once in :func:`rocket_rates` (``RocketTwoBody.derivative`` and the
task's rates formula call it on numpy columns; the kernel inlines it), RK4
:func:`mech_envs.integrators.rk4_step` itself, compiled in; tests/test_fast.py holds the kernel to the numpy reference
at 1e-12.  Layout as :mod:`mech_envs.systems.gravitation_fast`: the batch as
components x rows, a whole RK4 step of a row's seven components in registers, the innermost loop
over rows and free of branches, so LLVM vectorises it across rows.  KeplerRendezvous' compiled
driver calls :func:`rocket_columns` on its columns (its ``advance`` formula).
"""

from __future__ import annotations

import numpy as np

from mech_envs.fast import inline, njit
from mech_envs.formula import formula
from mech_envs.integrators import inlined_rk4_step


@formula
def rocket_rates(x, y, z, vx, vy, vz, m, tx, ty, tz, mu, exhaust_speed):
    """``(r', v', m')`` of the state under thrust force ``(tx, ty, tz)``: ``v' = -μ r/|r|³ + T/m``,
    ``m' = -|T| / c``."""
    rr = (x * x + y * y) + z * z
    q = -mu / (rr * np.sqrt(rr))
    inverse_mass = 1.0 / m
    rate = -np.sqrt((tx * tx + ty * ty) + tz * tz) / exhaust_speed
    return (
        vx,
        vy,
        vz,
        q * x + tx * inverse_mass,
        q * y + ty * inverse_mass,
        q * z + tz * inverse_mass,
        rate,
    )


_rates = inline(rocket_rates)  # the kernel's handle


@inline
def _f(y, a):
    """:func:`rocket_rates` of the state tuple ``y`` with the row's thrust, μ and exhaust speed ``a``."""
    return _rates(y[0], y[1], y[2], y[3], y[4], y[5], y[6], a[0], a[1], a[2], a[3], a[4])


@njit
def rocket_columns(s, u, mu, c, dt, substeps):
    """``substeps`` RK4 steps over ``dt`` of the columns of ``s`` (7, B) in place, thrust ``u`` (3, B),
    ``mu`` and the exhaust speed ``c`` per row (B,)."""
    h = dt / substeps
    for _ in range(substeps):
        for r in range(s.shape[1]):
            y = (s[0, r], s[1, r], s[2, r], s[3, r], s[4, r], s[5, r], s[6, r])
            row = (u[0, r], u[1, r], u[2, r], mu[r], c[r])
            s[0, r], s[1, r], s[2, r], s[3, r], s[4, r], s[5, r], s[6, r] = inlined_rk4_step(
                _f, y, row, h
            )
    return s


def integrate_rocket(
    rows: np.ndarray, controls: np.ndarray, mu: float, c: float, dt: float, substeps: int
) -> np.ndarray:
    """RK4 of the rows (B, 7) under thrust (B, 3), one μ and c for all rows: a new (B, 7) array."""
    columns = np.array(rows.T, order="C")  # always a copy: the kernel works in place
    n = rows.shape[0]
    rocket_columns(
        columns,
        np.ascontiguousarray(controls.T),
        np.full(n, float(mu)),
        np.full(n, float(c)),
        dt,
        substeps,
    )
    return np.ascontiguousarray(columns.T)
