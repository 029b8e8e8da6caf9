"""Compiled fast path of :class:`~mech_envs.systems.rigid_body.RigidBody` (numba, cached).

The same equations as ``RigidBody.derivative`` written out per component for one row, in the same
order of floating-point operations, so that the two agree to the last bit or two; they are tested
against each other (tests/test_fast.py, 1e-12), the numpy form being the reference::

    I w' = (I w) x w + tau_body + M g R (zb_2, -zb_1, 0),    q' = ½ q ⊗ (0, w)

followed by RK4 (as :func:`mech_envs.integrators.rk4_step`) and the quaternion renormalisation of
``RigidBody.project``.
"""

from __future__ import annotations

import math

import numpy as np

from mech_envs.fast import njit


@njit
def _derivative(s, tau, i1, i2, i3, mgr, inertial, out):
    """``(q', w')`` of one state ``s`` (7,) under torque ``tau`` (3,) into ``out`` (7,)."""
    qw, qx, qy, qz = s[0], s[1], s[2], s[3]
    w1, w2, w3 = s[4], s[5], s[6]
    t1, t2, t3 = tau[0], tau[1], tau[2]
    if inertial:  # rotations.rotate_inverse: t = 2 (v x u), v + qw t + t x u
        a1 = 2.0 * (t2 * qz - t3 * qy)
        a2 = 2.0 * (t3 * qx - t1 * qz)
        a3 = 2.0 * (t1 * qy - t2 * qx)
        t1, t2, t3 = (t1 + qw * a1) + (a2 * qz - a3 * qy), (t2 + qw * a2) + (a3 * qx - a1 * qz), (t3 + qw * a3) + (a1 * qy - a2 * qx)
    if mgr != 0.0:  # gravity torque from the vertical in body axes, zb = R(q)^T z
        zb1 = 2 * (qx * qz - qw * qy)
        zb2 = 2 * (qy * qz + qw * qx)
        t1, t2, t3 = t1 + mgr * zb2, t2 + mgr * (-zb1), t3 + mgr * 0.0
    l1, l2, l3 = i1 * w1, i2 * w2, i3 * w3  # (I w) x w + tau, over I
    out[4] = ((l2 * w3 - l3 * w2) + t1) / i1
    out[5] = ((l3 * w1 - l1 * w3) + t2) / i2
    out[6] = ((l1 * w2 - l2 * w1) + t3) / i3
    out[0] = 0.5 * -((qx * w1 + qy * w2) + qz * w3)  # rotations.kinematics
    out[1] = 0.5 * (qw * w1 + (qy * w3 - qz * w2))
    out[2] = 0.5 * (qw * w2 + (qz * w1 - qx * w3))
    out[3] = 0.5 * (qw * w3 + (qx * w2 - qy * w1))


@njit
def integrate_rows(states, controls, i1, i2, i3, mgr, inertial, dt, substeps, out):
    """RK4 with ``substeps`` steps over ``dt`` of every row of ``states`` (B, 7), then |q| = 1."""
    h = dt / substeps
    x = np.empty(7)
    tmp = np.empty(7)
    k1, k2, k3, k4 = np.empty(7), np.empty(7), np.empty(7), np.empty(7)
    for r in range(states.shape[0]):
        u = controls[r]
        for j in range(7):
            x[j] = states[r, j]
        for _ in range(substeps):
            _derivative(x, u, i1, i2, i3, mgr, inertial, k1)
            for j in range(7):
                tmp[j] = x[j] + (0.5 * h) * k1[j]
            _derivative(tmp, u, i1, i2, i3, mgr, inertial, k2)
            for j in range(7):
                tmp[j] = x[j] + (0.5 * h) * k2[j]
            _derivative(tmp, u, i1, i2, i3, mgr, inertial, k3)
            for j in range(7):
                tmp[j] = x[j] + h * k3[j]
            _derivative(tmp, u, i1, i2, i3, mgr, inertial, k4)
            for j in range(7):
                x[j] = x[j] + (h / 6.0) * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        norm = math.sqrt(((x[0] * x[0] + x[1] * x[1]) + x[2] * x[2]) + x[3] * x[3])
        for j in range(4):
            out[r, j] = x[j] / norm
        for j in range(4, 7):
            out[r, j] = x[j]
    return out
