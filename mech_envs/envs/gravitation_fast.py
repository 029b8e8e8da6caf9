"""Compiled steps and starts of the gravitation tasks (:mod:`mech_envs.envs.compiled` says why and the contract).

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
from mech_envs.envs.compiled import accept_column, clip, clipped, columns, drift, drift3, finite_column, no_reward, nonfinite_rows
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


# ----- the Earth-Moon tasks: three bodies, the craft (body 3) steered in the co-rotating frame --------
@inline
def closest_approaches(s, r, gm0, gm1, dt):
    """``_EarthMoonTask.closest_approaches`` of row ``r`` of the states ``s`` (B, 18): the craft's closest
    expected approach to the Earth and to the Moon within ``dt`` (``NBody.conic_about``)."""
    earth = physics._conic(s[r, 6] - s[r, 0], s[r, 7] - s[r, 1], s[r, 8] - s[r, 2],
                           s[r, 15] - s[r, 9], s[r, 16] - s[r, 10], s[r, 17] - s[r, 11], gm0, dt)[6]
    moon = physics._conic(s[r, 6] - s[r, 3], s[r, 7] - s[r, 4], s[r, 8] - s[r, 5],
                          s[r, 15] - s[r, 12], s[r, 16] - s[r, 13], s[r, 17] - s[r, 14], gm1, dt)[6]
    return earth, moon


@inline
def synodic_craft(s, r, f):
    """``NBody.to_synodic`` of the craft in row ``r``: position and velocity in the co-rotating frame
    whose origin, its velocity, axes (rows) and rotation are ``f[r]`` (``synodic_frame_rows``)."""
    p0, p1, p2 = s[r, 6] - f[r, 0], s[r, 7] - f[r, 1], s[r, 8] - f[r, 2]
    o0, o1, o2 = f[r, 15], f[r, 16], f[r, 17]
    v0 = (s[r, 15] - f[r, 3]) - (o1 * p2 - o2 * p1)
    v1 = (s[r, 16] - f[r, 4]) - (o2 * p0 - o0 * p2)
    v2 = (s[r, 17] - f[r, 5]) - (o0 * p1 - o1 * p0)
    return ((f[r, 6] * p0 + f[r, 7] * p1) + f[r, 8] * p2, (f[r, 9] * p0 + f[r, 10] * p1) + f[r, 11] * p2,
            (f[r, 12] * p0 + f[r, 13] * p1) + f[r, 14] * p2, (f[r, 6] * v0 + f[r, 7] * v1) + f[r, 8] * v2,
            (f[r, 9] * v0 + f[r, 10] * v1) + f[r, 11] * v2, (f[r, 12] * v0 + f[r, 13] * v1) + f[r, 14] * v2)


@inline
def jacobi_constant(s, r, f, gm0, gm1):
    """``NBody.jacobi_constant`` of row ``r`` with its synodic frame ``f[r]``."""
    p0, p1, p2 = s[r, 6] - f[r, 0], s[r, 7] - f[r, 1], s[r, 8] - f[r, 2]
    u0, u1, u2 = s[r, 15] - f[r, 3], s[r, 16] - f[r, 4], s[r, 17] - f[r, 5]
    e0, e1, e2 = s[r, 6] - s[r, 0], s[r, 7] - s[r, 1], s[r, 8] - s[r, 2]
    m0, m1, m2 = s[r, 6] - s[r, 3], s[r, 7] - s[r, 4], s[r, 8] - s[r, 5]
    potential = gm0 / math.sqrt((e0 * e0 + e1 * e1) + e2 * e2) + gm1 / math.sqrt((m0 * m0 + m1 * m1) + m2 * m2)
    c0, c1, c2 = p1 * u2 - p2 * u1, p2 * u0 - p0 * u2, p0 * u1 - p1 * u0
    return 2.0 * potential + 2.0 * ((f[r, 15] * c0 + f[r, 16] * c1) + f[r, 17] * c2) - ((u0 * u0 + u1 * u1) + u2 * u2)


@inline
def moon_relative(s, r, gm1):
    """``ThreeBodyTransferEnv.moon_relative`` of row ``r``: the craft's distance from the Moon and its
    two-body energy about it."""
    d0, d1, d2 = s[r, 6] - s[r, 3], s[r, 7] - s[r, 4], s[r, 8] - s[r, 5]
    u0, u1, u2 = s[r, 15] - s[r, 12], s[r, 16] - s[r, 13], s[r, 17] - s[r, 14]
    d = math.sqrt((d0 * d0 + d1 * d1) + d2 * d2)
    return d, 0.5 * ((u0 * u0 + u1 * u1) + u2 * u2) - gm1 / d


@inline
def three_body_invariants(s, r, m0, m1, m2, g):
    """``NBody.energy``, ``linear_momentum`` and ``angular_momentum`` of row ``r`` (three bodies)."""
    k0 = (s[r, 9] * s[r, 9] + s[r, 10] * s[r, 10]) + s[r, 11] * s[r, 11]
    k1 = (s[r, 12] * s[r, 12] + s[r, 13] * s[r, 13]) + s[r, 14] * s[r, 14]
    k2 = (s[r, 15] * s[r, 15] + s[r, 16] * s[r, 16]) + s[r, 17] * s[r, 17]
    kinetic = 0.5 * ((m0 * k0 + m1 * k1) + m2 * k2)
    total = 0.0  # the pairs (0, 1), (0, 2), (1, 2) that interact, in that order
    masses = (m0, m1, m2)
    for i in range(3):
        for j in range(i + 1, 3):
            product = masses[i] * masses[j]
            if product != 0:
                d0, d1, d2 = s[r, 3 * j] - s[r, 3 * i], s[r, 3 * j + 1] - s[r, 3 * i + 1], s[r, 3 * j + 2] - s[r, 3 * i + 2]
                total = total + product / math.sqrt((d0 * d0 + d1 * d1) + d2 * d2)
    energy = kinetic + -g * total
    p = ((m0 * s[r, 9] + m1 * s[r, 12]) + m2 * s[r, 15], (m0 * s[r, 10] + m1 * s[r, 13]) + m2 * s[r, 16],
         (m0 * s[r, 11] + m1 * s[r, 14]) + m2 * s[r, 17])
    l0 = l1 = l2 = 0.0
    for i in range(3):
        x, y, z, vx, vy, vz = s[r, 3 * i], s[r, 3 * i + 1], s[r, 3 * i + 2], s[r, 9 + 3 * i], s[r, 10 + 3 * i], s[r, 11 + 3 * i]
        m = masses[i]
        if i == 0:
            l0, l1, l2 = m * (y * vz - z * vy), m * (z * vx - x * vz), m * (x * vy - y * vx)
        else:
            l0, l1, l2 = l0 + m * (y * vz - z * vy), l1 + m * (z * vx - x * vz), l2 + m * (x * vy - y * vx)
    return energy, p[0], p[1], p[2], l0, l1, l2


@inline
def craft_from_synodic(s, r, f, synodic):
    """``NBody.from_synodic`` of the craft in row ``r``: placed at the co-rotating position and velocity
    ``synodic`` (a 6-tuple) of the frame ``f[r]``."""
    rho = [0.0, 0.0, 0.0]
    for i in range(3):
        rho[i] = (f[r, 6 + i] * synodic[0] + f[r, 9 + i] * synodic[1]) + f[r, 12 + i] * synodic[2]
    o0, o1, o2 = f[r, 15], f[r, 16], f[r, 17]
    spin = (o1 * rho[2] - o2 * rho[1], o2 * rho[0] - o0 * rho[2], o0 * rho[1] - o1 * rho[0])
    for i in range(3):
        s[r, 6 + i] = f[r, i] + rho[i]
        s[r, 15 + i] = (((f[r, 6 + i] * synodic[3] + f[r, 9 + i] * synodic[4]) + f[r, 12 + i] * synodic[5]) + f[r, 3 + i]) + spin[i]


@inline
def earth_moon_integrate(states, a, frame, max_thrust, gm0, gm1, gm2, dt, substeps):
    """The thrust along the co-rotating axes of each state's frame (``_EarthMoonTask.control``) and
    the system's RK4: the stepped states (B, 18) and the thrust fractions."""
    count = states.shape[0]
    u = np.empty((count, 3))
    fraction = np.empty(count)
    for r in range(count):
        b0, b1, b2, fraction[r] = thrust(a[0, r], a[1, r], a[2, r])
        for i in range(3):
            u[r, i] = max_thrust * ((frame[r, 6 + i] * b0 + frame[r, 9 + i] * b1) + frame[r, 12 + i] * b2)
    if count < physics.LANES:  # a single env: row by row, not a padded block
        return physics.three_body_rows(states.copy(), u, gm0, gm1, gm2, dt, substeps), fraction
    x = physics._pack(states, u)
    physics.three_body_blocks(x, gm0, gm1, gm2, dt, substeps)
    return physics._unpack(x, count), fraction


@inline
def earth_moon_accept(states, new, r, gm0, gm1, radius0, radius1, dt, h):
    """``_EarthMoonTask.numerically_bad`` of the stepped row ``r`` (non-finite, or an RK4 step too
    coarse for the closest approach to a primary), and row ``r`` of ``states`` set to it unless bad."""
    finite = True
    for j in range(18):
        finite = finite and math.isfinite(new[r, j])
    bad = not finite
    if finite:
        earth, moon = closest_approaches(new, r, gm0, gm1, dt)
        bad = too_coarse(max(earth, radius0), gm0, h) or too_coarse(max(moon, radius1), gm1, h)
    if not bad:
        for j in range(18):
            states[r, j] = new[r, j]
    return bad


@inline
def earth_moon_advance(states, a, frame, p):
    """One control step of every row: the thrust along the frame of the step's start and the RK4
    (:func:`earth_moon_integrate`), the numerically bad rows kept back (:func:`earth_moon_accept`),
    then ``frame`` recomputed for the states that stand.  Returns the thrust fractions and the bad
    flags.  p: the Earth-Moon tasks' common first parameters (``_EarthMoonTask._compiled_system_parameters``)."""
    m0, m1, gm0, gm1, gm2, max_thrust, dt, substeps, radius0, radius1 = p[0], p[1], p[4], p[5], p[6], p[7], p[8], int(p[9]), p[10], p[11]
    new, fraction = earth_moon_integrate(states, a, frame, max_thrust, gm0, gm1, gm2, dt, substeps)
    h = dt / substeps
    bad = np.empty(states.shape[0], dtype=np.bool_)
    for r in range(states.shape[0]):
        bad[r] = earth_moon_accept(states, new, r, gm0, gm1, radius0, radius1, dt, h)
    physics.synodic_frame_rows(states, m0, m1, 3, frame)
    return fraction, bad


@inline
def write_invariants(out, row, s, r, f, m0, m1, m2, g, gm0, gm1, start):
    """The invariants of row ``r`` and their drifts into ``out[row:row + 8, r]`` (energy, P, L, C, drifts)."""
    energy, p0, p1, p2, l0, l1, l2 = three_body_invariants(s, r, m0, m1, m2, g)
    c = jacobi_constant(s, r, f, gm0, gm1)
    out[row, r], out[row + 1, r], out[row + 2, r], out[row + 3, r] = energy, p0, p1, p2
    out[row + 4, r], out[row + 5, r], out[row + 6, r], out[row + 7, r] = l0, l1, l2, c
    out[row + 8, r] = drift(energy, start[r, 0])
    out[row + 9, r] = drift3(p0, p1, p2, start[r, 1], start[r, 2], start[r, 3])
    out[row + 10, r] = drift3(l0, l1, l2, start[r, 4], start[r, 5], start[r, 6])
    out[row + 11, r] = drift(c, start[r, 7])
    return c


@inline
def kepler_outcome(memory, r, conic, a_star, e_star, a_tol, e_tol, sun_radius, escape_radius):
    """``KeplerTransferEnv.outcome`` of a state's conic into memory columns 1-5 (a, e, is_success,
    fell_into_sun, escaped)."""
    rn, semi_major, e, closest = conic[0], conic[1], conic[5], conic[6]
    memory[r, 1], memory[r, 2] = semi_major, e
    memory[r, 3] = abs(semi_major - a_star) < a_tol and abs(e - e_star) < e_tol
    memory[r, 4], memory[r, 5] = closest < sun_radius, rn > escape_radius


@inline
def kepler_invariants(s0, s1, s2, s3, s4, s5, rn, gamma):
    """``TwoBody`` energy and angular momentum ``r x v``."""
    return 0.5 * ((s3 * s3 + s4 * s4) + s5 * s5) - gamma / rn, s1 * s5 - s2 * s4, s2 * s3 - s0 * s5, s0 * s4 - s1 * s3


@inline
def kepler_report(out, r, states, memory, start, p):
    """Rows 6-31 of KeplerTransferEnv's output for row ``r``: invariants, drifts, task info, observation."""
    gamma, dt, a_star, e_star, speed_scale, hohmann, bound = p[0], p[2], p[4], p[5], p[14], p[15], p[16]
    s0, s1, s2, s3, s4, s5 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5]
    rn, _, ex, ey, ez, e, _ = physics._conic(s0, s1, s2, s3, s4, s5, gamma, dt)
    energy, h1, h2, h3 = kepler_invariants(s0, s1, s2, s3, s4, s5, rn, gamma)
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


@inline
def start_invariants(start, r, s, f, m0, m1, m2, g, gm0, gm1):
    """The N-body invariants at reset of row ``r``: energy, P, L, C."""
    energy, p0, p1, p2, l0, l1, l2 = three_body_invariants(s, r, m0, m1, m2, g)
    start[r, 0], start[r, 1], start[r, 2], start[r, 3] = energy, p0, p1, p2
    start[r, 4], start[r, 5], start[r, 6], start[r, 7] = l0, l1, l2, jacobi_constant(s, r, f, gm0, gm1)


@inline
def station_reading(states, r, frame, l1x, gm0, gm1, radius0, radius1, dt):
    """``ThreeBodyStationKeepingEnv.offset`` (synodic, relative to L1), its distance and the collision test."""
    d0, d1, d2, d3, d4, d5 = synodic_craft(states, r, frame)
    d0 = d0 - l1x
    earth, moon = closest_approaches(states, r, gm0, gm1, dt)
    return d0, d1, d2, d3, d4, d5, math.sqrt((d0 * d0 + d1 * d1) + d2 * d2), earth < radius0 or moon < radius1


@inline
def station_report(out, r, states, memory, start, frame, offset, terminated, p):
    """Rows 5-26 of ThreeBodyStationKeepingEnv's output for row ``r``."""
    m0, m1, m2, g, gm0, gm1, radius, mean_motion, bound = p[0], p[1], p[2], p[3], p[4], p[5], p[13], p[15], p[16]
    write_invariants(out, 5, states, r, frame, m0, m1, m2, g, gm0, gm1, start)
    out[17, r], out[18, r], out[19, r] = memory[r, 1], memory[r, 0], memory[r, 2]
    out[20, r] = memory[r, 3] <= radius and not terminated
    scale = radius * mean_motion
    out[21, r], out[22, r], out[23, r] = clip(offset[0] / radius, -bound, bound), clip(offset[1] / radius, -bound, bound), clip(offset[2] / radius, -bound, bound)
    out[24, r], out[25, r], out[26, r] = clip(offset[3] / scale, -bound, bound), clip(offset[4] / scale, -bound, bound), clip(offset[5] / scale, -bound, bound)


@inline
def transfer_reading(states, r, frame, gm0, gm1, radius0, radius1, dt, escape_distance, capture_radius):
    """``ThreeBodyTransferEnv.readings``: distance and two-body energy about the Moon, collided, escaped,
    and whether that is a capture."""
    d, energy = moon_relative(states, r, gm1)
    earth, moon = closest_approaches(states, r, gm0, gm1, dt)
    e0, e1, e2 = states[r, 6] - frame[r, 0], states[r, 7] - frame[r, 1], states[r, 8] - frame[r, 2]
    escaped = math.sqrt((e0 * e0 + e1 * e1) + e2 * e2) > escape_distance
    return d, energy, earth < radius0 or moon < radius1, escaped, d < capture_radius and energy < 0


@inline
def transfer_report(out, r, states, memory, start, frame, energy, p):
    """Rows 6-32 of ThreeBodyTransferEnv's output for row ``r``; returns the Jacobi constant."""
    m0, m1, m2, g, gm0, gm1 = p[0], p[1], p[2], p[3], p[4], p[5]
    capture_radius, hold_steps, jacobi_l1, bound = p[18], p[20], p[21], p[22]
    c = write_invariants(out, 6, states, r, frame, m0, m1, m2, g, gm0, gm1, start)
    out[18, r], out[19, r], out[20, r], out[21, r] = memory[r, 1], memory[r, 2], memory[r, 5], memory[r, 0]
    out[22, r], out[23, r], out[24, r] = memory[r, 3], memory[r, 4], memory[r, 5] >= hold_steps
    synodic = synodic_craft(states, r, frame)
    for j in range(6):
        out[25 + j, r] = clip(synodic[j], -bound, bound)
    out[31, r] = clip(c - jacobi_l1, -bound, bound)
    out[32, r] = clip(energy / (gm1 / capture_radius), -bound, bound)
    return c


@inline
def circular_primaries_row(states, r, phase, m0, m1, g):
    """``_EarthMoonTask.primaries_state`` into row ``r``: the primaries on their circular orbit of unit
    separation at ``phase`` (``NBody.circular_primaries``), the craft at rest at the origin."""
    n = math.sqrt(g * (m0 + m1) / 1.0**3)
    c, s = math.cos(phase), math.sin(phase)
    f0, f1 = -m1 / (m0 + m1) * 1.0, m0 / (m0 + m1) * 1.0
    for j in range(18):
        states[r, j] = 0.0
    states[r, 0], states[r, 1], states[r, 2] = f0 * c, f0 * s, f0 * 0.0
    states[r, 3], states[r, 4], states[r, 5] = f1 * c, f1 * s, f1 * 0.0
    states[r, 9], states[r, 10], states[r, 11] = n * f0 * -s, n * f0 * c, n * f0 * 0.0
    states[r, 12], states[r, 13], states[r, 14] = n * f1 * -s, n * f1 * c, n * f1 * 0.0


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
        shaping_scale, fuel_weight, success_bonus, failure_penalty, sun_radius, escape_radius = p[8], p[9], p[10], p[11], p[12], p[13]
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
            conic = physics._conic(s0, s1, s2, s3, s4, s5, gamma, dt)
            rn, semi_major, e, closest = conic[0], conic[1], conic[5], conic[6]
            success = abs(semi_major - a_star) < a_tol and abs(e - e_star) < e_tol
            shaping = kepler_potential(rn, s3, s4, s5, e, gamma, a_star, e_star, shaping_scale) - before[r]
            fuel = -fuel_weight * max_thrust * fraction[r] * dt
            terminal = success_bonus * success - failure_penalty * (closest < sun_radius or rn > escape_radius)
            if not bad:
                memory[r, 0] = memory[r, 0] + max_thrust * fraction[r] * dt
                kepler_outcome(memory, r, conic, a_star, e_star, a_tol, e_tol, sun_radius, escape_radius)
            terminated = bad or memory[r, 3] != 0.0 or memory[r, 4] != 0.0 or memory[r, 5] != 0.0
            out[0, r] = 0.0 if bad else (shaping + fuel) + terminal
            out[1, r], out[2, r], out[3, r], out[4, r], out[5, r] = terminated, bad, shaping, fuel, terminal
            kepler_report(out, r, states, memory, start, p)
        return 0

    def kepler_transfer_begin(states, memory, start, p, out):
        """KeplerTransferEnv's reset of every row."""
        cache_key  # noqa: B018
        gamma, dt, a_star, e_star, a_tol, e_tol, sun_radius, escape_radius = p[0], p[2], p[4], p[5], p[6], p[7], p[12], p[13]
        for r in range(states.shape[0]):
            s0, s1, s2, s3, s4, s5 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5]
            conic = physics._conic(s0, s1, s2, s3, s4, s5, gamma, dt)
            memory[r, 0] = 0.0
            kepler_outcome(memory, r, conic, a_star, e_star, a_tol, e_tol, sun_radius, escape_radius)
            start[r, 0], start[r, 1], start[r, 2], start[r, 3] = kepler_invariants(s0, s1, s2, s3, s4, s5, conic[0], gamma)
            start[r, 4], start[r, 5], start[r, 6] = conic[2], conic[3], conic[4]
            no_reward(out, r, 3)
            kepler_report(out, r, states, memory, start, p)

    def station_keeping_step(states, memory, start, actions, p, out):
        """ThreeBodyStationKeepingEnv's step.  p: m1, m2, m3, G, G m1, G m2, G m3, max_thrust, dt,
        substeps, Earth radius, Moon radius, L1's x, radius, fuel_weight, mean motion, observation
        bound.  memory: delta_v, distance_from_l1, collided, worst_distance; start: energy, linear
        momentum (3), angular momentum (3), Jacobi constant."""
        cache_key  # noqa: B018
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        m0, m1, gm0, gm1, max_thrust, dt = p[0], p[1], p[4], p[5], p[7], p[8]
        radius0, radius1, l1x, radius, fuel_weight = p[10], p[11], p[12], p[13], p[14]
        count = states.shape[0]
        a = clipped(actions)
        frame = physics.synodic_frame_rows(states, m0, m1, 3, np.empty((count, 18)))
        fraction, bad = earth_moon_advance(states, a, frame, p)
        for r in range(count):
            reading = station_reading(states, r, frame, l1x, gm0, gm1, radius0, radius1, dt)
            distance, collided = reading[6], reading[7]
            held = 1.0 - 0.5 * min(distance / radius, 1.0)
            fuel = -fuel_weight * fraction[r]
            if not bad[r]:
                memory[r, 0] = memory[r, 0] + max_thrust * fraction[r] * dt
                memory[r, 1], memory[r, 2], memory[r, 3] = distance, collided, max(memory[r, 3], distance)
            terminated = bad[r] or memory[r, 1] > radius or memory[r, 2] != 0.0
            out[0, r] = 0.0 if bad[r] else held + fuel
            out[1, r], out[2, r], out[3, r], out[4, r] = terminated, bad[r], held, fuel
            station_report(out, r, states, memory, start, frame, reading, terminated, p)
        return 0

    def station_keeping_begin(states, memory, start, p, out):
        """ThreeBodyStationKeepingEnv's reset of every row."""
        cache_key  # noqa: B018
        m0, m1, m2, g, gm0, gm1, dt, radius0, radius1, l1x = p[0], p[1], p[2], p[3], p[4], p[5], p[8], p[10], p[11], p[12]
        frame = physics.synodic_frame_rows(states, m0, m1, 3, np.empty((states.shape[0], 18)))
        for r in range(states.shape[0]):
            reading = station_reading(states, r, frame, l1x, gm0, gm1, radius0, radius1, dt)
            memory[r, 0], memory[r, 1], memory[r, 2], memory[r, 3] = 0.0, reading[6], reading[7], reading[6]
            start_invariants(start, r, states, frame, m0, m1, m2, g, gm0, gm1)
            no_reward(out, r, 2)
            station_report(out, r, states, memory, start, frame, reading, False, p)

    def three_body_transfer_step(states, memory, start, actions, p, out):
        """ThreeBodyTransferEnv's step.  p: m1, m2, m3, G, G m1, G m2, G m3, max_thrust, dt, substeps,
        Earth radius, Moon radius, shaping_scale, jacobi_scale, jacobi_target, fuel_weight,
        capture_reward, failure_penalty, capture_radius, escape distance, hold_steps, C(L1),
        observation bound.  memory: delta_v, distance_from_moon, moon_energy, collided, escaped, held;
        start: energy, linear momentum (3), angular momentum (3), Jacobi constant."""
        cache_key  # noqa: B018
        bad_actions = nonfinite_rows(actions)
        if bad_actions:
            return bad_actions
        m0, m1, gm0, gm1, max_thrust, dt = p[0], p[1], p[4], p[5], p[7], p[8]
        radius0, radius1, shaping_scale, jacobi_scale, jacobi_target = p[10], p[11], p[12], p[13], p[14]
        fuel_weight, capture_reward, failure_penalty, capture_radius, escape_distance, hold_steps = p[15], p[16], p[17], p[18], p[19], p[20]
        count = states.shape[0]
        a = clipped(actions)
        frame = physics.synodic_frame_rows(states, m0, m1, 3, np.empty((count, 18)))
        before = np.empty(count)  # the potential Φ of the step's start
        for r in range(count):
            d, _ = moon_relative(states, r, gm1)
            c = jacobi_constant(states, r, frame, gm0, gm1)
            before[r] = -shaping_scale * min(d, 2.0) - jacobi_scale * max(c - jacobi_target, 0.0)
        fraction, bad = earth_moon_advance(states, a, frame, p)
        for r in range(count):
            d, energy, collided, escaped, captured = transfer_reading(states, r, frame, gm0, gm1, radius0, radius1, dt, escape_distance,
                                                                      capture_radius)
            if not bad[r]:
                memory[r, 0] = memory[r, 0] + max_thrust * fraction[r] * dt
                memory[r, 1], memory[r, 2], memory[r, 3], memory[r, 4] = d, energy, collided, escaped
                memory[r, 5] = memory[r, 5] + 1 if captured else 0.0
            terminated = bad[r] or memory[r, 5] >= hold_steps or memory[r, 3] != 0.0 or memory[r, 4] != 0.0
            c = transfer_report(out, r, states, memory, start, frame, energy, p)
            shaping = (-shaping_scale * min(d, 2.0) - jacobi_scale * max(c - jacobi_target, 0.0)) - before[r]
            fuel = -fuel_weight * max_thrust * fraction[r] * dt
            terminal = capture_reward * captured - failure_penalty * (collided or escaped)
            out[0, r] = 0.0 if bad[r] else (shaping + fuel) + terminal
            out[1, r], out[2, r], out[3, r], out[4, r], out[5, r] = terminated, bad[r], shaping, fuel, terminal
        return 0

    def three_body_transfer_begin(states, memory, start, p, out):
        """ThreeBodyTransferEnv's reset of every row."""
        cache_key  # noqa: B018
        m0, m1, m2, g, gm0, gm1, dt, radius0, radius1 = p[0], p[1], p[2], p[3], p[4], p[5], p[8], p[10], p[11]
        capture_radius, escape_distance = p[18], p[19]
        frame = physics.synodic_frame_rows(states, m0, m1, 3, np.empty((states.shape[0], 18)))
        for r in range(states.shape[0]):
            d, energy, collided, escaped, _ = transfer_reading(states, r, frame, gm0, gm1, radius0, radius1, dt, escape_distance,
                                                               capture_radius)
            memory[r, 0], memory[r, 1], memory[r, 2], memory[r, 3], memory[r, 4], memory[r, 5] = 0.0, d, energy, collided, escaped, 0.0
            start_invariants(start, r, states, frame, m0, m1, m2, g, gm0, gm1)
            no_reward(out, r, 3)
            transfer_report(out, r, states, memory, start, frame, energy, p)

    def kepler_transfer_states(draws, p):
        """KeplerTransferEnv's initial states from the draws (B, 2) (periapsis argument, true
        anomaly): ``state_from_elements`` of the start orbit in the ecliptic.  p as the step's, then
        the start orbit's a and e (p[17], p[18])."""
        cache_key  # noqa: B018
        gamma, a, e = p[0], p[17], p[18]
        states = np.empty((draws.shape[0], 6))
        co, so, ci, si = math.cos(0.0), math.sin(0.0), math.cos(0.0), math.sin(0.0)
        for r in range(draws.shape[0]):
            omega, nu = draws[r, 0], draws[r, 1]
            semi_latus = a * (1.0 - e * e)
            radius = semi_latus / (1.0 + e * math.cos(nu))
            speed = math.sqrt(gamma / semi_latus)
            x, y, vx, vy = radius * math.cos(nu), radius * math.sin(nu), -speed * math.sin(nu), speed * (e + math.cos(nu))
            cw, sw = math.cos(omega), math.sin(omega)
            p0, p1, p2 = co * cw - so * sw * ci, so * cw + co * sw * ci, sw * si
            q0, q1, q2 = -co * sw - so * cw * ci, -so * sw + co * cw * ci, cw * si
            states[r, 0], states[r, 1], states[r, 2] = x * p0 + y * q0, x * p1 + y * q1, x * p2 + y * q2
            states[r, 3], states[r, 4], states[r, 5] = vx * p0 + vy * q0, vx * p1 + vy * q1, vx * p2 + vy * q2
        return states

    def station_keeping_states(draws, p):
        """ThreeBodyStationKeepingEnv's initial states from the uniform draws (B, 7): the primaries'
        phase, then the craft's offset from L1 in the co-rotating frame (``NBody.from_synodic``).
        p as the step's, then position_noise, velocity_noise (p[17], p[18])."""
        cache_key  # noqa: B018
        m0, m1, g, l1x, mean_motion, noise_r, noise_v = p[0], p[1], p[3], p[12], p[15], p[17], p[18]
        count = draws.shape[0]
        states = np.empty((count, 18))
        for r in range(count):
            circular_primaries_row(states, r, 0.0 + (2 * math.pi - 0.0) * draws[r, 0], m0, m1, g)
        frame = physics.synodic_frame_rows(states, m0, m1, 3, np.empty((count, 18)))
        for r in range(count):
            synodic = (l1x + (-noise_r + (noise_r - -noise_r) * draws[r, 1]), 0.0 + (-noise_r + (noise_r - -noise_r) * draws[r, 2]),
                       0.0 + (-noise_r + (noise_r - -noise_r) * draws[r, 3]),
                       0.0 + mean_motion * (-noise_v + (noise_v - -noise_v) * draws[r, 4]),
                       0.0 + mean_motion * (-noise_v + (noise_v - -noise_v) * draws[r, 5]),
                       0.0 + mean_motion * (-noise_v + (noise_v - -noise_v) * draws[r, 6]))
            craft_from_synodic(states, r, frame, synodic)
        return states

    def three_body_transfer_states(draws, p):
        """ThreeBodyTransferEnv's initial states from the draws (B, 2) (the primaries' phase, the
        craft's angle): a prograde circular orbit of ``start_radius`` (p[23]) about the Earth."""
        cache_key  # noqa: B018
        m0, m1, g, gm0, start_radius = p[0], p[1], p[3], p[4], p[23]
        states = np.empty((draws.shape[0], 18))
        speed = math.sqrt(gm0 / start_radius)
        for r in range(draws.shape[0]):
            circular_primaries_row(states, r, draws[r, 0], m0, m1, g)
            c, s = math.cos(draws[r, 1]), math.sin(draws[r, 1])
            states[r, 6], states[r, 7], states[r, 8] = states[r, 0] + start_radius * c, states[r, 1] + start_radius * s, states[r, 2] + start_radius * 0.0
            states[r, 15], states[r, 16], states[r, 17] = states[r, 9] + speed * -s, states[r, 10] + speed * c, states[r, 11] + speed * 0.0
        return states

    return (njit(kepler_transfer_step), njit(kepler_transfer_begin), njit(station_keeping_step), njit(station_keeping_begin),
            njit(three_body_transfer_step), njit(three_body_transfer_begin), njit(kepler_transfer_states), njit(station_keeping_states),
            njit(three_body_transfer_states))


(kepler_transfer_step, kepler_transfer_begin, station_keeping_step, station_keeping_begin, three_body_transfer_step,
 three_body_transfer_begin, kepler_transfer_states, station_keeping_states, three_body_transfer_states) = _kernels(stamp(physics, compiled, fast))
