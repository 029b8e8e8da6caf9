"""Compiled steps of the gravitation tasks (:mod:`mech_envs.envs.compiled` says why and the contract).

Each kernel is the fast path of its task's hooks in :mod:`mech_envs.envs.gravitation`, written per
component in the hooks' order of operations; the hooks are the reference (tests/test_fast.py holds
every output to them at 1e-12).  The substeps are the systems' own compiled RK4 and the conics the
compiled ones of :mod:`mech_envs.systems.gravitation_fast`.
"""

from __future__ import annotations

import math

import numpy as np

from mech_envs import fast
from mech_envs.envs import compiled
from mech_envs.envs.compiled import accept_column, clip, columns, drift, drift3, finite_column, nonfinite_rows
from mech_envs.fast import inline, njit, stamp
from mech_envs.systems import gravitation_fast as physics


@inline
def thrust(a0, a1, a2):
    """``_ThrustTask.scaled_action`` and ``thrust_fraction``: the action with its norm capped at 1, and
    ``min(|action|, 1)``."""
    norm = math.sqrt((a0 * a0 + a1 * a1) + a2 * a2)
    scale = max(norm, 1.0)
    return a0 / scale, a1 / scale, a2 / scale, min(norm, 1.0)


@inline
def radial_direction(x, y):
    """``KeplerTransferEnv.local_frame``'s radial unit vector in the ecliptic, ``(1, 0)`` on the z axis."""
    rho = math.sqrt(x * x + y * y)
    if rho > 0:
        return x / rho, y / rho
    return 1.0, 0.0


@inline
def too_coarse(separation, gm, h):
    """``gravitation.step_too_coarse``: an RK4 step spanning more than one radian of the local orbit."""
    return h * math.sqrt(gm / separation**3) > 1.0


@inline
def kepler_potential(r, vx, vy, vz, e, gamma, a_star, e_star, shaping_scale):
    """``KeplerTransferEnv.potential``: ``-shaping_scale (|a*/a - 1| + |e - e*|)``."""
    inverse_a = 2.0 / r - ((vx * vx + vy * vy) + vz * vz) / gamma
    return -shaping_scale * (abs(a_star * inverse_a - 1.0) + abs(e - e_star))


def _kernels(cache_key):
    """The kernels, as closures over ``cache_key``: a :func:`mech_envs.fast.stamp` of the code they
    compile in from other files (the systems' RK4 and conics, the shared pieces)."""

    def kepler_transfer_step(states, memory, start, actions, p, out):
        """KeplerTransferEnv's step.  p: γ, max_thrust, dt, substeps, a*, e*, a_tolerance, e_tolerance,
        shaping_scale, fuel_weight, success_bonus, failure_penalty, sun radius, escape radius,
        speed scale, Hohmann Δv, observation bound.  memory: delta_v, a, e, is_success, fell_into_sun,
        escaped; start: energy, angular momentum (3), eccentricity vector (3)."""
        cache_key  # noqa: B018  (a cell of this closure: numba's cache key, see mech_envs.fast.stamp)
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        gamma, max_thrust, dt, substeps, a_star, e_star, a_tol, e_tol = p[0], p[1], p[2], int(p[3]), p[4], p[5], p[6], p[7]
        shaping_scale, fuel_weight, success_bonus, failure_penalty = p[8], p[9], p[10], p[11]
        sun_radius, escape_radius, speed_scale, hohmann, bound = p[12], p[13], p[14], p[15], p[16]
        count = states.shape[0]
        x, a = columns(states, actions)
        u = np.empty((3, count))
        fraction = np.empty(count)
        before = np.empty(count)
        for r in range(count):  # the thrust in the local frame of the step's start, and Φ there
            s0, s1, s2, s3, s4, s5 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5]
            c, s = radial_direction(s0, s1)
            b0, b1, b2, fraction[r] = thrust(a[0, r], a[1, r], a[2, r])
            t0, t1, t2 = b0 * max_thrust, b1 * max_thrust, b2 * max_thrust
            u[0, r], u[1, r], u[2, r] = (t0 * c + t1 * -s) + t2 * 0.0, (t0 * s + t1 * c) + t2 * 0.0, (t0 * 0.0 + t1 * 0.0) + t2 * 1.0
            conic = physics._conic(s0, s1, s2, s3, s4, s5, gamma, dt)
            before[r] = kepler_potential(conic[0], s3, s4, s5, conic[5], gamma, a_star, e_star, shaping_scale)
        physics.two_body_columns(x, u, gamma, dt, substeps)
        h = dt / substeps
        for r in range(count):
            bad = not finite_column(x, r)
            if not bad:
                closest = physics._conic(x[0, r], x[1, r], x[2, r], x[3, r], x[4, r], x[5, r], gamma, dt)[6]
                bad = too_coarse(max(closest, sun_radius), gamma, h)
            accept_column(states, x, r, bad)
            s0, s1, s2, s3, s4, s5 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5]
            rn, semi_major, ex, ey, ez, e, closest = physics._conic(s0, s1, s2, s3, s4, s5, gamma, dt)
            success = abs(semi_major - a_star) < a_tol and abs(e - e_star) < e_tol
            sun, escaped = closest < sun_radius, rn > escape_radius
            shaping = kepler_potential(rn, s3, s4, s5, e, gamma, a_star, e_star, shaping_scale) - before[r]
            fuel = -fuel_weight * max_thrust * fraction[r] * dt
            terminal = success_bonus * success - failure_penalty * (sun or escaped)
            if not bad:
                memory[r, 0] = memory[r, 0] + max_thrust * fraction[r] * dt
                memory[r, 1], memory[r, 2], memory[r, 3], memory[r, 4], memory[r, 5] = semi_major, e, success, sun, escaped
            terminated = bad or memory[r, 3] != 0.0 or memory[r, 4] != 0.0 or memory[r, 5] != 0.0
            energy = 0.5 * ((s3 * s3 + s4 * s4) + s5 * s5) - gamma / rn
            h1, h2, h3 = s1 * s5 - s2 * s4, s2 * s3 - s0 * s5, s0 * s4 - s1 * s3
            out[0, r] = 0.0 if bad else (shaping + fuel) + terminal
            out[1, r], out[2, r], out[3, r], out[4, r], out[5, r] = terminated, bad, shaping, fuel, terminal
            out[6, r], out[7, r], out[8, r], out[9, r], out[10, r], out[11, r], out[12, r] = energy, h1, h2, h3, ex, ey, ez
            out[13, r] = drift(energy, start[r, 0])
            out[14, r] = drift3(h1, h2, h3, start[r, 1], start[r, 2], start[r, 3])
            out[15, r] = drift3(ex, ey, ez, start[r, 4], start[r, 5], start[r, 6])
            out[16, r], out[17, r], out[18, r], out[19, r] = memory[r, 1], memory[r, 2], memory[r, 0], hohmann  # a, e, Δv
            out[20, r], out[21, r], out[22, r] = memory[r, 3], memory[r, 4], memory[r, 5]  # is_success, fell_into_sun, escaped
            c, s = radial_direction(s0, s1)
            inverse_a = 2.0 / rn - ((s3 * s3 + s4 * s4) + s5 * s5) / gamma
            out[23, r] = clip((s0 * c + s1 * s) / a_star - 1.0, -bound, bound)
            out[24, r] = clip(s2 / a_star, -bound, bound)
            out[25, r] = clip((s3 * c + s4 * s) / speed_scale, -bound, bound)
            out[26, r] = clip((s4 * c - s3 * s) / speed_scale, -bound, bound)
            out[27, r] = clip(s5 / speed_scale, -bound, bound)
            out[28, r] = clip(a_star * inverse_a - 1.0, -bound, bound)
            out[29, r] = clip(e - e_star, -bound, bound)
            out[30, r] = clip(ex * c + ey * s, -bound, bound)
            out[31, r] = clip(ey * c - ex * s, -bound, bound)
        return 0

    return (njit(kepler_transfer_step),)


(kepler_transfer_step,) = _kernels(stamp(physics, compiled, fast))
