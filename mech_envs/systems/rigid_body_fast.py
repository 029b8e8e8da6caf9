"""Compiled fast path of :class:`~mech_envs.systems.rigid_body.RigidBody` (numba, cached on disk).

The same equations as ``RigidBody.derivative``, written out per component for one row in the same
order of floating-point operations, so the two agree to the last bit in practice; tests/test_fast.py
holds them to 1e-12 with the numpy form as the reference::

    I w' = (I w) x w + tau_body + M g R (zb_2, -zb_1, 0),    q' = ½ q ⊗ (0, w)

then RK4 as :func:`mech_envs.integrators.rk4_step` and the quaternion renormalisation of
``RigidBody.project``.  Scalars rather than scratch arrays keep the whole step in registers;
:func:`integrate_rows_parallel` spreads the rows over the cores (numba's ``prange``) for batches.
"""

from __future__ import annotations

import math

from mech_envs.fast import njit, njit_parallel, prange


@njit
def derivative(qw, qx, qy, qz, w1, w2, w3, t1, t2, t3, i1, i2, i3, mgr, inertial):
    """``(q', w')`` of one state under the torque ``(t1, t2, t3)`` (body, or inertial if ``inertial``)."""
    if inertial:  # rotations.rotate_inverse: a = 2 (t x u), t + qw a + a x u, with u = (qx, qy, qz)
        a1 = 2.0 * (t2 * qz - t3 * qy)
        a2 = 2.0 * (t3 * qx - t1 * qz)
        a3 = 2.0 * (t1 * qy - t2 * qx)
        t1, t2, t3 = (t1 + qw * a1) + (a2 * qz - a3 * qy), (t2 + qw * a2) + (a3 * qx - a1 * qz), (t3 + qw * a3) + (a1 * qy - a2 * qx)
    if mgr != 0.0:  # gravity torque from the vertical seen in body axes, zb = R(q)^T z
        zb1 = 2 * (qx * qz - qw * qy)
        zb2 = 2 * (qy * qz + qw * qx)
        t1, t2, t3 = t1 + mgr * zb2, t2 + mgr * (-zb1), t3 + mgr * 0.0
    l1, l2, l3 = i1 * w1, i2 * w2, i3 * w3  # ((I w) x w + tau) / I
    return (
        0.5 * -((qx * w1 + qy * w2) + qz * w3),  # rotations.kinematics
        0.5 * (qw * w1 + (qy * w3 - qz * w2)),
        0.5 * (qw * w2 + (qz * w1 - qx * w3)),
        0.5 * (qw * w3 + (qx * w2 - qy * w1)),
        ((l2 * w3 - l3 * w2) + t1) / i1,
        ((l3 * w1 - l1 * w3) + t2) / i2,
        ((l1 * w2 - l2 * w1) + t3) / i3,
    )


@njit
def step_row(states, controls, r, i1, i2, i3, mgr, inertial, dt, substeps, out):
    """Row ``r``: ``substeps`` RK4 steps over ``dt``, control constant, then |q| = 1, into ``out[r]``."""
    h = dt / substeps
    x0, x1, x2, x3, x4, x5, x6 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5], states[r, 6]
    t1, t2, t3 = controls[r, 0], controls[r, 1], controls[r, 2]
    g = 0.5 * h
    for _ in range(substeps):
        a = derivative(x0, x1, x2, x3, x4, x5, x6, t1, t2, t3, i1, i2, i3, mgr, inertial)
        b = derivative(x0 + g * a[0], x1 + g * a[1], x2 + g * a[2], x3 + g * a[3], x4 + g * a[4], x5 + g * a[5], x6 + g * a[6],
                       t1, t2, t3, i1, i2, i3, mgr, inertial)
        c = derivative(x0 + g * b[0], x1 + g * b[1], x2 + g * b[2], x3 + g * b[3], x4 + g * b[4], x5 + g * b[5], x6 + g * b[6],
                       t1, t2, t3, i1, i2, i3, mgr, inertial)
        d = derivative(x0 + h * c[0], x1 + h * c[1], x2 + h * c[2], x3 + h * c[3], x4 + h * c[4], x5 + h * c[5], x6 + h * c[6],
                       t1, t2, t3, i1, i2, i3, mgr, inertial)
        s = h / 6.0
        x0 = x0 + s * (a[0] + 2.0 * (b[0] + c[0]) + d[0])
        x1 = x1 + s * (a[1] + 2.0 * (b[1] + c[1]) + d[1])
        x2 = x2 + s * (a[2] + 2.0 * (b[2] + c[2]) + d[2])
        x3 = x3 + s * (a[3] + 2.0 * (b[3] + c[3]) + d[3])
        x4 = x4 + s * (a[4] + 2.0 * (b[4] + c[4]) + d[4])
        x5 = x5 + s * (a[5] + 2.0 * (b[5] + c[5]) + d[5])
        x6 = x6 + s * (a[6] + 2.0 * (b[6] + c[6]) + d[6])
    norm = math.sqrt(((x0 * x0 + x1 * x1) + x2 * x2) + x3 * x3)
    out[r, 0], out[r, 1], out[r, 2], out[r, 3] = x0 / norm, x1 / norm, x2 / norm, x3 / norm
    out[r, 4], out[r, 5], out[r, 6] = x4, x5, x6


@njit
def integrate_rows(states, controls, i1, i2, i3, mgr, inertial, dt, substeps, out):
    """Every row of ``states`` (B, 7) under ``controls`` (B, 3), on one core."""
    for r in range(states.shape[0]):
        step_row(states, controls, r, i1, i2, i3, mgr, inertial, dt, substeps, out)
    return out


@njit_parallel
def integrate_rows_parallel(states, controls, i1, i2, i3, mgr, inertial, dt, substeps, out):
    """As :func:`integrate_rows`, the rows spread over the cores."""
    for r in prange(states.shape[0]):
        step_row(states, controls, r, i1, i2, i3, mgr, inertial, dt, substeps, out)
    return out
