"""The compiled fast path of :class:`~mech_envs.systems.low_thrust.RocketTwoBody` (numba, cached on disk).

The rocket's equations, written once in :func:`rocket_rates` (``RocketTwoBody.derivative`` and the
task's rates formula call it on numpy columns; the kernel inlines it), RK4 summed as
:func:`mech_envs.integrators.rk4_step`; tests/test_fast.py holds the kernel to the numpy reference
at 1e-12.  Layout as :mod:`mech_envs.systems.gravitation_fast`: the batch as
components x rows, a whole RK4 step of a row's seven components in registers, the innermost loop
over rows and free of branches, so LLVM vectorises it across rows.  KeplerRendezvous' compiled
driver calls :func:`rocket_columns` on its columns (its ``advance`` formula).
"""

from __future__ import annotations

import numpy as np

from mech_envs.fast import inline, njit
from mech_envs.formula import formula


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
def _axpy7(x, f, k):
    """``x + f k`` of 7-tuples."""
    return (
        x[0] + f * k[0],
        x[1] + f * k[1],
        x[2] + f * k[2],
        x[3] + f * k[3],
        x[4] + f * k[4],
        x[5] + f * k[5],
        x[6] + f * k[6],
    )


@inline
def _f(y, tx, ty, tz, mu, c):
    return _rates(y[0], y[1], y[2], y[3], y[4], y[5], y[6], tx, ty, tz, mu, c)


@njit
def rocket_columns(s, u, mu, c, dt, substeps):
    """``substeps`` RK4 steps over ``dt`` of the columns of ``s`` (7, B) in place, thrust ``u`` (3, B),
    ``mu`` and the exhaust speed ``c`` per row (B,)."""
    h = dt / substeps
    g = 0.5 * h
    w = h / 6.0
    for _ in range(substeps):
        for r in range(s.shape[1]):
            y = (s[0, r], s[1, r], s[2, r], s[3, r], s[4, r], s[5, r], s[6, r])
            tx, ty, tz, m, e = u[0, r], u[1, r], u[2, r], mu[r], c[r]
            k1 = _f(y, tx, ty, tz, m, e)
            k2 = _f(_axpy7(y, g, k1), tx, ty, tz, m, e)
            k3 = _f(_axpy7(y, g, k2), tx, ty, tz, m, e)
            k4 = _f(_axpy7(y, h, k3), tx, ty, tz, m, e)
            s[0, r] = y[0] + w * ((k1[0] + 2.0 * (k2[0] + k3[0])) + k4[0])
            s[1, r] = y[1] + w * ((k1[1] + 2.0 * (k2[1] + k3[1])) + k4[1])
            s[2, r] = y[2] + w * ((k1[2] + 2.0 * (k2[2] + k3[2])) + k4[2])
            s[3, r] = y[3] + w * ((k1[3] + 2.0 * (k2[3] + k3[3])) + k4[3])
            s[4, r] = y[4] + w * ((k1[4] + 2.0 * (k2[4] + k3[4])) + k4[4])
            s[5, r] = y[5] + w * ((k1[5] + 2.0 * (k2[5] + k3[5])) + k4[5])
            s[6, r] = y[6] + w * ((k1[6] + 2.0 * (k2[6] + k3[6])) + k4[6])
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
