"""Compiled steps and starts of the rigid-body tasks (:mod:`mech_envs.envs.compiled` says why and the contract).

Each kernel is the fast path of its task's hooks in :mod:`mech_envs.envs.rigid_body`, written per
component in the hooks' order of operations; the hooks are the reference (tests/test_fast.py
holds every output to them at 1e-12).  The substeps are the system's own compiled RK4
(:mod:`mech_envs.systems.rigid_body_fast`), on the batch as components x rows.
"""

from __future__ import annotations

import math

import numpy as np

from mech_envs import fast
from mech_envs.envs import compiled
from mech_envs.envs.compiled import accept_column, clip, columns, drift, drift3, finite_column, no_reward, nonfinite_rows
from mech_envs.fast import inline, njit, stamp
from mech_envs.systems import rigid_body_fast as body

MAX_TURN_PER_SUBSTEP = 0.5  # envs.rigid_body.MAX_TURN_PER_SUBSTEP, frozen into the kernels (tests/test_fast.py checks they agree)


@inline
def accept(states, x, r, h):
    """Copy row ``r`` of the stepped columns into ``states`` unless it is numerically bad — non-finite,
    or turning more than MAX_TURN_PER_SUBSTEP in one substep of ``h`` (``step_too_coarse``); returns bad."""
    w1, w2, w3 = x[4, r], x[5, r], x[6, r]
    bad = not finite_column(x, r) or math.sqrt((w1 * w1 + w2 * w2) + w3 * w3) * h > MAX_TURN_PER_SUBSTEP
    accept_column(states, x, r, bad)
    return bad


@inline
def spin_angle(along, norm):
    """``envs.rigid_body.spin_angle``: the angle between w and a body axis, π for no spin."""
    cos = along / norm if norm > 0 else -1.0
    return math.acos(clip(cos, -1.0, 1.0))


@inline
def nodal_frame(qw, qx, qy, qz):
    """``HeavyTopEnv.nodal_frame``: inclination θ and the unit vectors ê_θ, ê_φ of the symmetry axis."""
    e1, e2, e3 = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)  # RigidBody.symmetry_axis
    sin_theta = math.hypot(e1, e2)
    theta = math.atan2(sin_theta, e3)
    if sin_theta <= 1e-12:  # upright: the azimuth is undefined; φ = 0
        cos_phi, sin_phi = 1.0, 0.0
    else:
        cos_phi, sin_phi = e1 / sin_theta, e2 / sin_theta
    cos_theta = math.cos(theta)
    return theta, cos_theta * cos_phi, cos_theta * sin_phi, -math.sin(theta), -sin_phi, cos_phi


@inline
def steady_precession_rate(w3, theta, i1, i3, mgr):
    """``HeavyTopEnv.steady_precession_rate``: the slow root, 0 for a top that no longer spins."""
    h = i3 * w3
    c = i1 * math.cos(theta)
    disc = math.sqrt(max(h * h - 4.0 * c * mgr, 0.0))
    denominator = h + disc
    return 2.0 * mgr / denominator if denominator > 0.0 else 0.0


@inline
def free_body_report(out, r, states, start, i1, i2, i3, spin_rate, bound):
    """Rows 5-10 (energy, L, their drifts) and 13-15 (the observation w / spin_rate) of row ``r``:
    the layout the two free-body tasks share."""
    qw, qx, qy, qz, w1, w2, w3 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5], states[r, 6]
    energy = body.energy(qx, qy, w1, w2, w3, i1, i2, i3, 0.0)
    l1, l2, l3 = body.angular_momentum(qw, qx, qy, qz, w1, w2, w3, i1, i2, i3)
    out[5, r], out[6, r], out[7, r], out[8, r] = energy, l1, l2, l3
    out[9, r], out[10, r] = drift(energy, start[r, 0]), drift3(l1, l2, l3, start[r, 1], start[r, 2], start[r, 3])
    out[13, r], out[14, r], out[15, r] = clip(w1 / spin_rate, -bound, bound), clip(w2 / spin_rate, -bound, bound), clip(w3 / spin_rate, -bound, bound)


@inline
def free_body_start(start, r, states, i1, i2, i3):
    """The invariants at reset of row ``r``: energy and L."""
    qw, qx, qy, qz, w1, w2, w3 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5], states[r, 6]
    start[r, 0] = body.energy(qx, qy, w1, w2, w3, i1, i2, i3, 0.0)
    start[r, 1], start[r, 2], start[r, 3] = body.angular_momentum(qw, qx, qy, qz, w1, w2, w3, i1, i2, i3)


@inline
def spin_of(states, r):
    """|w| and the spin angle about body axis 2 of row ``r``."""
    w1, w2, w3 = states[r, 4], states[r, 5], states[r, 6]
    norm = math.sqrt((w1 * w1 + w2 * w2) + w3 * w3)
    return norm, spin_angle(w2, norm)


@inline
def top_reading(states, r, target, theta_scale, rate_scale, mean_i1, i3, mgr, spin_rate):
    """HeavyTopEnv's observation (unclipped) and inclination of row ``r``."""
    qw, qx, qy, qz, w1, w2, w3 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5], states[r, 6]
    theta, t1, t2, t3, f1, f2 = nodal_frame(qw, qx, qy, qz)
    r1, r2, r3 = body.rotate(qw, qx, qy, qz, w2, -w1, 0.0)  # ė3 = R (w x ê3)
    phi_star = steady_precession_rate(w3, target, mean_i1, i3, mgr)
    o0 = (theta - target) / theta_scale
    o1 = ((r1 * t1 + r2 * t2) + r3 * t3) / rate_scale
    o2 = (((r1 * f1 + r2 * f2) + r3 * 0.0) - phi_star * math.sin(theta)) / rate_scale
    return theta, o0, o1, o2, w3 / spin_rate - 1.0


@inline
def top_report(out, r, states, start, terminated, p):
    """Rows 5-16 of HeavyTopEnv's output for row ``r`` (invariants, drifts, inclination, is_success,
    observation); returns the unclipped observation's first three and the inclination."""
    i1, i2, i3, mgr = p[0], p[1], p[2], p[3]
    target, theta_scale, rate_scale, spin_rate, bound = p[7], p[8], p[9], p[10], p[13]
    theta, o0, o1, o2, o3 = top_reading(states, r, target, theta_scale, rate_scale, 0.5 * (i1 + i2), i3, mgr, spin_rate)
    qw, qx, qy, qz, w1, w2, w3 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5], states[r, 6]
    energy = body.energy(qx, qy, w1, w2, w3, i1, i2, i3, mgr)
    lz = body.vertical_angular_momentum(qw, qx, qy, qz, w1, w2, w3, i1, i2, i3)
    out[5, r], out[6, r], out[7, r] = energy, lz, w3
    out[8, r], out[9, r], out[10, r] = drift(energy, start[r, 0]), drift(lz, start[r, 1]), drift(w3, start[r, 2])
    out[11, r] = theta
    out[12, r] = abs(theta - target) < math.radians(2.0) and math.hypot(o1, o2) < 0.15 and not terminated
    out[13, r], out[14, r], out[15, r], out[16, r] = clip(o0, -bound, bound), clip(o1, -bound, bound), clip(o2, -bound, bound), clip(o3, -bound, bound)
    return o0, o1, o2


def _kernels(cache_key):
    """The kernels, as closures over ``cache_key``: a :func:`mech_envs.fast.stamp` of the code they
    compile in from other files (the system's RK4 and invariants, the shared pieces)."""

    def intermediate_axis_step(states, memory, start, actions, p, out):
        """IntermediateAxisEnv's step.  p: I1, I2, I3, max_torque, dt, substeps, spin_rate, max_angle,
        min_spin, success_angle, action_cost, observation bound.  memory: worst_angle, spin_angle;
        start: energy, angular momentum (3)."""
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key, see mech_envs.fast.stamp)
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        i1, i2, i3, max_torque, dt, substeps = p[0], p[1], p[2], p[3], p[4], int(p[5])
        spin_rate, max_angle, min_spin, success_angle, action_cost, bound = p[6], p[7], p[8], p[9], p[10], p[11]
        x, a = columns(states, actions)
        body._body_torque(x, a * max_torque, i1, i2, i3, 0.0, dt, substeps)
        h = dt / substeps
        for r in range(states.shape[0]):
            bad = accept(states, x, r, h)
            norm, angle = spin_of(states, r)
            if not bad:
                memory[r, 0] = max(memory[r, 0], angle)
                memory[r, 1] = angle
            alignment = 1.0 - angle / max_angle
            effort = -action_cost * ((a[0, r] * a[0, r] + a[1, r] * a[1, r]) + a[2, r] * a[2, r])
            terminated = bad or memory[r, 1] > max_angle or norm < min_spin * spin_rate
            out[0, r] = 0.0 if bad else alignment + effort
            out[1, r], out[2, r], out[3, r], out[4, r] = terminated, bad, alignment, effort
            free_body_report(out, r, states, start, i1, i2, i3, spin_rate, bound)
            out[11, r], out[12, r] = memory[r, 1], memory[r, 0] <= success_angle and not terminated
        return 0

    def intermediate_axis_begin(states, memory, start, p, out):
        """IntermediateAxisEnv's reset of every row: initial memory, invariants, reset info, observation."""
        cache_key  # noqa: B018
        i1, i2, i3, spin_rate, success_angle, bound = p[0], p[1], p[2], p[6], p[9], p[11]
        for r in range(states.shape[0]):
            _, angle = spin_of(states, r)
            memory[r, 0], memory[r, 1] = angle, angle
            free_body_start(start, r, states, i1, i2, i3)
            no_reward(out, r, 2)
            free_body_report(out, r, states, start, i1, i2, i3, spin_rate, bound)
            out[11, r], out[12, r] = angle, angle <= success_angle

    def nutation_damping_step(states, memory, start, actions, p, out):
        """NutationDampingEnv's step.  p: I1, I2, I3, max_torque, dt, substeps, spin_rate, action_cost,
        success_rate, observation bound.  No memory; start: energy, angular momentum (3)."""
        cache_key  # noqa: B018
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        i1, i2, i3, max_torque, dt, substeps = p[0], p[1], p[2], p[3], p[4], int(p[5])
        spin_rate, action_cost, success_rate, bound = p[6], p[7], p[8], p[9]
        x, a = columns(states, actions)
        u = np.zeros((3, states.shape[0]))
        u[0] = a[0] * max_torque  # the thruster pair on body axis 1
        body._body_torque(x, u, i1, i2, i3, 0.0, dt, substeps)
        h = dt / substeps
        for r in range(states.shape[0]):
            bad = accept(states, x, r, h)
            w1, w2 = states[r, 4], states[r, 5]
            nutation = -(w1 * w1 + w2 * w2) / (spin_rate * spin_rate)
            effort = -action_cost * (a[0, r] * a[0, r])
            transverse = math.hypot(w1, w2)
            out[0, r] = 0.0 if bad else nutation + effort
            out[1, r], out[2, r], out[3, r], out[4, r] = bad, bad, nutation, effort
            free_body_report(out, r, states, start, i1, i2, i3, spin_rate, bound)
            out[11, r], out[12, r] = transverse, transverse <= success_rate * spin_rate and not bad
        return 0

    def nutation_damping_begin(states, memory, start, p, out):
        """NutationDampingEnv's reset of every row."""
        cache_key  # noqa: B018
        i1, i2, i3, spin_rate, success_rate, bound = p[0], p[1], p[2], p[6], p[8], p[9]
        for r in range(states.shape[0]):
            free_body_start(start, r, states, i1, i2, i3)
            no_reward(out, r, 2)
            free_body_report(out, r, states, start, i1, i2, i3, spin_rate, bound)
            transverse = math.hypot(states[r, 4], states[r, 5])
            out[11, r], out[12, r] = transverse, transverse <= success_rate * spin_rate

    def heavy_top_step(states, memory, start, actions, p, out):
        """HeavyTopEnv's step.  p: I1, I2, I3, M g R, max_torque, dt, substeps, target inclination,
        θ scale, rate scale, spin_rate, fall inclination, action_cost, observation bound.  No memory;
        start: energy, L_z, spin."""
        cache_key  # noqa: B018
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        i1, i2, i3, mgr, max_torque, dt, substeps = p[0], p[1], p[2], p[3], p[4], p[5], int(p[6])
        fall, action_cost = p[11], p[12]
        x, a = columns(states, actions)
        u = np.empty((3, states.shape[0]))
        for r in range(states.shape[0]):  # the torque in the nodal frame of the step's start
            _, t1, t2, t3, f1, f2 = nodal_frame(states[r, 0], states[r, 1], states[r, 2], states[r, 3])
            a0, a1 = a[0, r], a[1, r]
            u[0, r], u[1, r], u[2, r] = max_torque * (a0 * t1 + a1 * f1), max_torque * (a0 * t2 + a1 * f2), max_torque * (a0 * t3 + a1 * 0.0)
        body._inertial_torque_gravity(x, u, i1, i2, i3, mgr, dt, substeps)
        h = dt / substeps
        for r in range(states.shape[0]):
            bad = accept(states, x, r, h)
            theta = nodal_frame(states[r, 0], states[r, 1], states[r, 2], states[r, 3])[0]
            terminated = bad or theta > fall
            o0, o1, o2 = top_report(out, r, states, start, terminated, p)
            closeness = math.exp(-((o0 * o0 + o1 * o1) + o2 * o2))
            effort = -action_cost * (a[0, r] * a[0, r] + a[1, r] * a[1, r])
            out[0, r] = 0.0 if bad else closeness + effort
            out[1, r], out[2, r], out[3, r], out[4, r] = terminated, bad, closeness, effort
        return 0

    def heavy_top_begin(states, memory, start, p, out):
        """HeavyTopEnv's reset of every row."""
        cache_key  # noqa: B018
        i1, i2, i3, mgr = p[0], p[1], p[2], p[3]
        for r in range(states.shape[0]):
            qw, qx, qy, qz, w1, w2, w3 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5], states[r, 6]
            start[r, 0] = body.energy(qx, qy, w1, w2, w3, i1, i2, i3, mgr)
            start[r, 1] = body.vertical_angular_momentum(qw, qx, qy, qz, w1, w2, w3, i1, i2, i3)
            start[r, 2] = w3
            no_reward(out, r, 2)
            top_report(out, r, states, start, False, p)

    return (njit(intermediate_axis_step), njit(intermediate_axis_begin), njit(nutation_damping_step), njit(nutation_damping_begin),
            njit(heavy_top_step), njit(heavy_top_begin))


(intermediate_axis_step, intermediate_axis_begin, nutation_damping_step, nutation_damping_begin,
 heavy_top_step, heavy_top_begin) = _kernels(stamp(body, compiled, fast))
