"""Compiled fast path of :class:`~mech_envs.systems.rigid_body.RigidBody` (numba, cached on disk).

The same equations as ``RigidBody.derivative``, written out per component in the same order of
floating-point operations, so the two agree bit for bit in practice; tests/test_fast.py holds them
to 1e-12 with the numpy form as the reference::

    I w' = (I w) x w + tau_body + M g R (zb_2, -zb_1, 0) + (0, 0, -c w3),    q' = ½ q ⊗ (0, w)

then RK4, :func:`mech_envs.integrators.rk4_step` itself compiled in, and the quaternion
renormalisation of ``RigidBody.project``.

Layout, chosen by measurement (BENCHMARKS.md): the batch is transposed to components x rows and the
innermost loop runs over rows with one whole RK4 step in registers, so LLVM vectorises it across
rows (AVX2: 4 rows per instruction); that measured 2.5-5x the rate of a row-by-row loop.  The loop
body must be free of branches for that, so each configuration (torque in body or inertial axes,
with or without gravity, with or without spin friction) has its own small kernel in which the flags
are constants, compiled on first use and cached.
"""

from __future__ import annotations

import numpy as np

from mech_envs.fast import inline, njit
from mech_envs.formula import formula
from mech_envs.integrators import inlined_rk4_step


@formula(inline=True)
def spin_friction_torque(w3, spin_friction):
    """``-c w3`` (N·m): a viscous friction torque about the symmetry axis (body axis 3) of a body
    pivoted on it, ``c = spin_friction`` in N·m·s/rad (a top's tip, a gyroscope's bearing)."""
    return -spin_friction * w3


@formula  # the tasks' rates formula calls it on numpy columns; the kernels inline it (below)
def components(
    qw, qx, qy, qz, w1, w2, w3, t1, t2, t3, i1, i2, i3, mgr, c, inertial, gravity, friction
):
    """``(q', w')`` of one state under the torque ``(t1, t2, t3)`` (body, or inertial if
    ``inertial``), gravity's ``mgr`` (with ``gravity``) and the spin friction ``c`` (with
    ``friction``)."""
    if inertial:  # rotations.rotate_inverse: a = 2 (t x u), t + qw a + a x u, with u = (qx, qy, qz)
        a1 = 2.0 * (t2 * qz - t3 * qy)
        a2 = 2.0 * (t3 * qx - t1 * qz)
        a3 = 2.0 * (t1 * qy - t2 * qx)
        t1, t2, t3 = (
            (t1 + qw * a1) + (a2 * qz - a3 * qy),
            (t2 + qw * a2) + (a3 * qx - a1 * qz),
            (t3 + qw * a3) + (a1 * qy - a2 * qx),
        )
    if gravity:  # the gravity torque from the vertical seen in body axes, zb = R(q)^T z
        zb1 = 2 * (qx * qz - qw * qy)
        zb2 = 2 * (qy * qz + qw * qx)
        t1, t2, t3 = t1 + mgr * zb2, t2 + mgr * (-zb1), t3 + mgr * 0.0
    if friction:  # about body axis 3
        t3 = t3 + spin_friction_torque(w3, c)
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


# the kernels' handles: compiled into them, so that LLVM vectorises across rows
derivative = inline(components)


@formula
def unit(qw, qx, qy, qz):
    """``q / |q|``: RigidBody.project's renormalisation of the attitude after a control step."""
    norm = np.sqrt(((qw * qw + qx * qx) + qy * qy) + qz * qz)
    return qw / norm, qx / norm, qy / norm, qz / norm


_unit = inline(unit)


@inline
def _rates(y, a):
    """:func:`components` of the state tuple ``y`` with the row's arguments ``a`` (torque, moments,
    mgr, c, the three flags): the rates as :data:`~mech_envs.integrators.inlined_rk4_step` calls them."""
    return derivative(
        y[0], y[1], y[2], y[3], y[4], y[5], y[6],
        a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10],
    )  # fmt: skip


@njit
def rk4_columns(x, u, i1, i2, i3, mgr, spin_friction, dt, substeps, inertial, gravity, friction):
    """``substeps`` RK4 steps over ``dt`` of the columns of ``x`` (7, B) in place, controls ``u``
    (3, B) constant, then |q| = 1.  The moments ``i1, i2, i3``, ``mgr`` and ``spin_friction`` are
    per row, (B,) each (each row its own body: the task's parameter record is per row); ``mgr`` is
    read only with ``gravity``, ``spin_friction`` only with ``friction``."""
    h = dt / substeps
    X0, X1, X2, X3, X4, X5, X6 = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
    U0, U1, U2 = u[0], u[1], u[2]
    for _ in range(substeps):
        for r in range(x.shape[1]):
            m = mgr[r] if gravity else 0.0
            f = spin_friction[r] if friction else 0.0
            row = (U0[r], U1[r], U2[r], i1[r], i2[r], i3[r], m, f, inertial, gravity, friction)
            y = (X0[r], X1[r], X2[r], X3[r], X4[r], X5[r], X6[r])
            X0[r], X1[r], X2[r], X3[r], X4[r], X5[r], X6[r] = inlined_rk4_step(_rates, y, row, h)
    for r in range(x.shape[1]):
        X0[r], X1[r], X2[r], X3[r] = _unit(X0[r], X1[r], X2[r], X3[r])
    return x


# one kernel per configuration, the flags constants in each (compiled, and cached, only when used);
# without friction, mgr stands for the friction column it does not read
@njit
def _body_torque(x, u, i1, i2, i3, mgr, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, mgr, dt, substeps, False, False, False)


@njit
def _body_torque_gravity(x, u, i1, i2, i3, mgr, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, mgr, dt, substeps, False, True, False)


@njit
def _inertial_torque(x, u, i1, i2, i3, mgr, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, mgr, dt, substeps, True, False, False)


@njit
def _inertial_torque_gravity(x, u, i1, i2, i3, mgr, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, mgr, dt, substeps, True, True, False)


@njit
def _body_torque_friction(x, u, i1, i2, i3, mgr, c, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, c, dt, substeps, False, False, True)


@njit
def _body_torque_gravity_friction(x, u, i1, i2, i3, mgr, c, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, c, dt, substeps, False, True, True)


@njit
def _inertial_torque_friction(x, u, i1, i2, i3, mgr, c, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, c, dt, substeps, True, False, True)


@njit
def _inertial_torque_gravity_friction(x, u, i1, i2, i3, mgr, c, dt, substeps):
    return rk4_columns(x, u, i1, i2, i3, mgr, c, dt, substeps, True, True, True)


#: (inertial, gravity) -> kernel
KERNELS = {
    (False, False): _body_torque,
    (False, True): _body_torque_gravity,
    (True, False): _inertial_torque,
    (True, True): _inertial_torque_gravity,
}
#: (inertial, gravity) -> kernel with spin friction (one more column, c, before dt)
FRICTION_KERNELS = {
    (False, False): _body_torque_friction,
    (False, True): _body_torque_gravity_friction,
    (True, False): _inertial_torque_friction,
    (True, True): _inertial_torque_gravity_friction,
}


def integrate(
    rows: np.ndarray,
    controls: np.ndarray,
    inertia,
    mgr: float,
    inertial: bool,
    dt: float,
    substeps: int,
    spin_friction: float = 0.0,
) -> np.ndarray:
    """RK4 of the rows (B, 7) under controls (B, 3), one body for all rows: a new (B, 7) array."""
    configuration = (bool(inertial), mgr != 0.0)
    columns = np.array(rows.T, order="C")  # always a copy: the kernel works in place
    each = np.ones(rows.shape[0])
    body = (inertia[0] * each, inertia[1] * each, inertia[2] * each, mgr * each)
    controls = np.ascontiguousarray(controls.T)
    if spin_friction:
        FRICTION_KERNELS[configuration](
            columns, controls, *body, spin_friction * each, dt, substeps
        )
    else:
        KERNELS[configuration](columns, controls, *body, dt, substeps)
    return np.ascontiguousarray(columns.T)
