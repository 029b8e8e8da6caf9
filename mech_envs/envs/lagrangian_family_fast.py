"""Compiled steps of the Lagrangian-family tasks (:mod:`mech_envs.envs.compiled` says why and the contract).

Each kernel is the fast path of its task's hooks in :mod:`mech_envs.envs.lagrangian_family`, written
per component in the hooks' order of operations; the hooks are the reference (tests/test_fast.py
holds every output to them at 1e-12).  The substeps are the systems' own compiled RK4
(:mod:`mech_envs.systems.lagrangian_family_fast`).
"""

from __future__ import annotations

import math

from mech_envs import fast
from mech_envs.envs import compiled
from mech_envs.envs.compiled import accept_column, clip, columns, drift, finite_column, nonfinite_rows
from mech_envs.fast import njit, stamp
from mech_envs.systems import lagrangian_family_fast as physics
from mech_envs.systems import sliding_wedge, spherical_pendulum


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
        max_accel, dt, substeps, g_sin, cos, sin, length = p[0], p[1], int(p[2]), p[3], p[4], p[5], p[6]
        height, mass, gravity, velocity_scale, action_cost, bound = p[7], p[8], p[9], p[10], p[11], p[12]
        x, a = columns(states, actions)
        physics._rk4_wedge(x, a * max_accel, g_sin, cos, dt, substeps)
        for r in range(states.shape[0]):
            bad = not finite_column(x, r)
            accept_column(states, x, r, bad)
            q, qd, v = states[r, 0], states[r, 1], states[r, 3]
            target = memory[r, 0]
            tracking = 1.0 - abs(q - target) / length
            effort = -action_cost * (a[0, r] * a[0, r])
            terminated = bad or q < 0.0 or q > length
            potential = mass * gravity * (height - q * sin)
            energy = 0.5 * mass * (qd * qd + 2.0 * qd * v * cos + v * v) + potential
            wedge_frame_energy = 0.5 * mass * (qd * qd) + potential
            error = q - target
            held = abs(error) < 0.05 * length and abs(qd) < 0.05 * velocity_scale
            out[0, r] = 0.0 if bad else tracking + effort
            out[1, r], out[2, r], out[3, r], out[4, r] = terminated, bad, tracking, effort
            out[5, r], out[6, r] = energy, wedge_frame_energy
            out[7, r], out[8, r] = drift(energy, start[r, 0]), drift(wedge_frame_energy, start[r, 1])
            out[9, r], out[10, r] = error, held and not terminated
            out[11, r] = clip(2.0 * (q - target) / length, -bound, bound)
            out[12, r] = clip(qd / velocity_scale, -bound, bound)
            out[13, r] = clip(2.0 * target / length - 1.0, -bound, bound)
        return 0

    def spherical_pendulum_step(states, memory, start, actions, p, out):
        """SphericalPendulumEnv's step.  p: max_torque, dt, substeps, mass, gravity, Baumgarte rate,
        length, natural rate, constraint tolerance, observation bound (of ω).  No memory; start:
        energy, L_z."""
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key, see mech_envs.fast.stamp)
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        max_torque, dt, substeps, mass, gravity, beta, length = p[0], p[1], int(p[2]), p[3], p[4], p[5], p[6]
        natural_rate, tolerance, bound = p[7], p[8], p[9]
        x, a = columns(states, actions)
        torque = a * max_torque
        physics._rk4_pendulum(x, torque, mass, gravity, beta, length, dt, substeps)
        for r in range(states.shape[0]):
            rx, ry, rz, vx, vy, vz = x[0, r], x[1, r], x[2, r], x[3, r], x[4, r], x[5, r]
            constraint_error = math.sqrt((rx * rx + ry * ry) + rz * rz) - length
            bad = not finite_column(x, r) or abs(constraint_error) > tolerance * length
            accept_column(states, x, r, bad)
            rx, ry, rz, vx, vy, vz = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5]
            r2 = (rx * rx + ry * ry) + rz * rz
            w1, w2, w3 = (ry * vz - rz * vy) / r2, (rz * vx - rx * vz) / r2, (rx * vy - ry * vx) / r2
            tilt = math.atan2(math.hypot(rx, ry), rz)
            tilt_term = -(tilt * tilt)
            rate_term = -0.1 * ((w1 * w1 + w2 * w2) + w3 * w3)
            action_term = -0.001 * (torque[0, r] * torque[0, r] + torque[1, r] * torque[1, r])
            energy = 0.5 * mass * ((vx * vx + vy * vy) + vz * vz) + mass * gravity * (length + rz)
            lz = mass * (rx * vy - ry * vx)
            success = tilt < 0.1 and math.sqrt((w1 * w1 + w2 * w2) + w3 * w3) < 0.5 * natural_rate and not bad
            out[0, r] = 0.0 if bad else (tilt_term + rate_term) + action_term
            out[1, r], out[2, r], out[3, r], out[4, r], out[5, r] = bad, bad, tilt_term, rate_term, action_term
            out[6, r], out[7, r], out[8, r], out[9, r] = energy, lz, drift(energy, start[r, 0]), drift(lz, start[r, 1])
            out[10, r], out[11, r], out[12, r] = tilt, math.sqrt(r2) - length, success
            out[13, r], out[14, r], out[15, r] = clip(rx / length, -1.0, 1.0), clip(ry / length, -1.0, 1.0), clip(rz / length, -1.0, 1.0)
            out[16, r], out[17, r], out[18, r] = clip(w1 / natural_rate, -bound, bound), clip(w2 / natural_rate, -bound, bound), clip(w3 / natural_rate, -bound, bound)
        return 0

    return njit(sliding_wedge_step), njit(spherical_pendulum_step)


sliding_wedge_step, spherical_pendulum_step = _kernels(stamp(physics, sliding_wedge, spherical_pendulum, compiled, fast))
