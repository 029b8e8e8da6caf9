"""Compiled steps and starts of the Lagrangian-family tasks (:mod:`mech_envs.envs.compiled` says why and the contract).

Each kernel is the fast path of its task's hooks in :mod:`mech_envs.envs.lagrangian_family`, written
per component in the hooks' order of operations; the hooks are the reference (tests/test_fast.py
holds every output to them at 1e-12).  The substeps are the systems' own compiled RK4
(:mod:`mech_envs.systems.lagrangian_family_fast`).
"""

from __future__ import annotations

import math

from mech_envs import fast
from mech_envs.envs import compiled
from mech_envs.envs.compiled import accept_column, clip, columns, drift, finite_column, no_reward, nonfinite_rows
from mech_envs.fast import inline, njit, stamp
from mech_envs.systems import lagrangian_family_fast as physics
from mech_envs.systems import sliding_wedge, spherical_pendulum


@inline
def wedge_report(out, r, states, memory, start, terminated, p):
    """Rows 5-13 of SlidingWedgeEnv's output for row ``r``: invariants, drifts, task info, observation."""
    cos, sin, length, height, mass, gravity, velocity_scale, bound = p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[12]
    q, qd, v = states[r, 0], states[r, 1], states[r, 3]
    target = memory[r, 0]
    energy, wedge_frame_energy = wedge_invariants(q, qd, v, cos, sin, height, mass, gravity)
    error = q - target
    held = abs(error) < 0.05 * length and abs(qd) < 0.05 * velocity_scale
    out[5, r], out[6, r] = energy, wedge_frame_energy
    out[7, r], out[8, r] = drift(energy, start[r, 0]), drift(wedge_frame_energy, start[r, 1])
    out[9, r], out[10, r] = error, held and not terminated
    out[11, r] = clip(2.0 * (q - target) / length, -bound, bound)
    out[12, r] = clip(qd / velocity_scale, -bound, bound)
    out[13, r] = clip(2.0 * target / length - 1.0, -bound, bound)


@inline
def wedge_invariants(q, qd, v, cos, sin, height, mass, gravity):
    """``SlidingWedge.energy`` and ``wedge_frame_energy``."""
    potential = mass * gravity * (height - q * sin)
    return 0.5 * mass * (qd * qd + 2.0 * qd * v * cos + v * v) + potential, 0.5 * mass * (qd * qd) + potential


@inline
def bob_reading(states, r, length):
    """The pendulum's ω = r x v / |r|² and tilt ψ of row ``r``."""
    rx, ry, rz, vx, vy, vz = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5]
    r2 = (rx * rx + ry * ry) + rz * rz
    return (ry * vz - rz * vy) / r2, (rz * vx - rx * vz) / r2, (rx * vy - ry * vx) / r2, math.atan2(math.hypot(rx, ry), rz)


@inline
def bob_invariants(states, r, mass, gravity, length):
    """``SphericalPendulum.energy`` and ``angular_momentum_z``."""
    rx, ry, rz, vx, vy, vz = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5]
    return 0.5 * mass * ((vx * vx + vy * vy) + vz * vz) + mass * gravity * (length + rz), mass * (rx * vy - ry * vx)


@inline
def bob_report(out, r, states, start, terminated, p):
    """Rows 6-18 of SphericalPendulumEnv's output for row ``r``; returns ω and the tilt."""
    mass, gravity, length, natural_rate, bound = p[3], p[4], p[6], p[7], p[9]
    rx, ry, rz = states[r, 0], states[r, 1], states[r, 2]
    w1, w2, w3, tilt = bob_reading(states, r, length)
    energy, lz = bob_invariants(states, r, mass, gravity, length)
    out[6, r], out[7, r], out[8, r], out[9, r] = energy, lz, drift(energy, start[r, 0]), drift(lz, start[r, 1])
    success = tilt < 0.1 and math.sqrt((w1 * w1 + w2 * w2) + w3 * w3) < 0.5 * natural_rate and not terminated
    out[10, r], out[11, r], out[12, r] = tilt, math.sqrt((rx * rx + ry * ry) + rz * rz) - length, success
    out[13, r], out[14, r], out[15, r] = clip(rx / length, -1.0, 1.0), clip(ry / length, -1.0, 1.0), clip(rz / length, -1.0, 1.0)
    out[16, r], out[17, r], out[18, r] = clip(w1 / natural_rate, -bound, bound), clip(w2 / natural_rate, -bound, bound), clip(w3 / natural_rate, -bound, bound)
    return w1, w2, w3, tilt


def _kernels(cache_key):
    """The kernels, as closures over ``cache_key``: a :func:`mech_envs.fast.stamp` of the code they
    compile in from other files (the systems' RK4 and the equations it inlines, the shared pieces)."""

    def sliding_wedge_step(states, memory, start, actions, p, out):
        """SlidingWedgeEnv's step.  p: max_accel, dt, substeps, g sin α, cos α, sin α, incline length,
        height, mass, gravity, velocity scale, action_cost, observation bound.  memory: target;
        start: energy, wedge_frame_energy."""
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key, see mech_envs.fast.stamp)
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        max_accel, dt, substeps, g_sin, cos, length, action_cost = p[0], p[1], int(p[2]), p[3], p[4], p[6], p[11]
        x, a = columns(states, actions)
        physics._rk4_wedge(x, a * max_accel, g_sin, cos, dt, substeps)
        for r in range(states.shape[0]):
            bad = not finite_column(x, r)
            accept_column(states, x, r, bad)
            q = states[r, 0]
            tracking = 1.0 - abs(q - memory[r, 0]) / length
            effort = -action_cost * (a[0, r] * a[0, r])
            terminated = bad or q < 0.0 or q > length
            out[0, r] = 0.0 if bad else tracking + effort
            out[1, r], out[2, r], out[3, r], out[4, r] = terminated, bad, tracking, effort
            wedge_report(out, r, states, memory, start, terminated, p)
        return 0

    def sliding_wedge_begin(states, memory, start, p, out):
        """SlidingWedgeEnv's reset of every row (the target already in memory)."""
        cache_key  # noqa: B018
        cos, sin, height, mass, gravity = p[4], p[5], p[7], p[8], p[9]
        for r in range(states.shape[0]):
            start[r, 0], start[r, 1] = wedge_invariants(states[r, 0], states[r, 1], states[r, 3], cos, sin, height, mass, gravity)
            no_reward(out, r, 2)
            wedge_report(out, r, states, memory, start, False, p)

    def spherical_pendulum_step(states, memory, start, actions, p, out):
        """SphericalPendulumEnv's step.  p: max_torque, dt, substeps, mass, gravity, Baumgarte rate,
        length, natural rate, constraint tolerance, observation bound (of ω).  No memory; start:
        energy, L_z."""
        cache_key  # noqa: B018
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        max_torque, dt, substeps, mass, gravity, beta, length, tolerance = p[0], p[1], int(p[2]), p[3], p[4], p[5], p[6], p[8]
        x, a = columns(states, actions)
        torque = a * max_torque
        physics._rk4_pendulum(x, torque, mass, gravity, beta, length, dt, substeps)
        for r in range(states.shape[0]):
            rx, ry, rz = x[0, r], x[1, r], x[2, r]
            bad = not finite_column(x, r) or abs(math.sqrt((rx * rx + ry * ry) + rz * rz) - length) > tolerance * length
            accept_column(states, x, r, bad)
            w1, w2, w3, tilt = bob_report(out, r, states, start, bad, p)
            tilt_term = -(tilt * tilt)
            rate_term = -0.1 * ((w1 * w1 + w2 * w2) + w3 * w3)
            action_term = -0.001 * (torque[0, r] * torque[0, r] + torque[1, r] * torque[1, r])
            out[0, r] = 0.0 if bad else (tilt_term + rate_term) + action_term
            out[1, r], out[2, r], out[3, r], out[4, r], out[5, r] = bad, bad, tilt_term, rate_term, action_term
        return 0

    def spherical_pendulum_begin(states, memory, start, p, out):
        """SphericalPendulumEnv's reset of every row."""
        cache_key  # noqa: B018
        mass, gravity, length = p[3], p[4], p[6]
        for r in range(states.shape[0]):
            start[r, 0], start[r, 1] = bob_invariants(states, r, mass, gravity, length)
            no_reward(out, r, 3)
            bob_report(out, r, states, start, False, p)

    return njit(sliding_wedge_step), njit(sliding_wedge_begin), njit(spherical_pendulum_step), njit(spherical_pendulum_begin)


sliding_wedge_step, sliding_wedge_begin, spherical_pendulum_step, spherical_pendulum_begin = _kernels(
    stamp(physics, sliding_wedge, spherical_pendulum, compiled, fast))
