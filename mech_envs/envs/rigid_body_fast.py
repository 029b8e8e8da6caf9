"""Compiled steps of the rigid-body tasks (:mod:`mech_envs.envs.compiled` says why and the contract).

Each kernel is the fast path of its task's hooks in :mod:`mech_envs.envs.rigid_body`, written per
component in the hooks' order of operations; the hooks are the reference (tests/test_fast.py
holds every output to them at 1e-12).  The substeps are the system's own compiled RK4
(:mod:`mech_envs.systems.rigid_body_fast`), on the batch as components x rows.
"""

from __future__ import annotations

import math

import numpy as np

from mech_envs.envs.compiled import clip, drift, drift3, nonfinite_rows
from mech_envs.fast import inline, njit
from mech_envs.systems import rigid_body_fast as body

MAX_TURN_PER_SUBSTEP = 0.5  # envs.rigid_body.MAX_TURN_PER_SUBSTEP (tests/test_fast.py checks they agree)


@inline
def columns(states, actions):
    """The states (B, n) as columns (n, B), the clipped actions (B, m) as columns (m, B)."""
    x = np.empty((states.shape[1], states.shape[0]))
    a = np.empty((actions.shape[1], actions.shape[0]))
    for r in range(states.shape[0]):
        for j in range(states.shape[1]):
            x[j, r] = states[r, j]
        for j in range(actions.shape[1]):
            a[j, r] = clip(actions[r, j], -1.0, 1.0)
    return x, a


@inline
def accept(states, x, r, h):
    """Copy row ``r`` of the stepped columns into ``states`` unless it is numerically bad — non-finite,
    or turning more than MAX_TURN_PER_SUBSTEP in one substep of ``h`` (``step_too_coarse``); returns bad."""
    finite = True
    for j in range(x.shape[0]):
        finite = finite and math.isfinite(x[j, r])
    w1, w2, w3 = x[4, r], x[5, r], x[6, r]
    bad = not finite or math.sqrt((w1 * w1 + w2 * w2) + w3 * w3) * h > MAX_TURN_PER_SUBSTEP
    if not bad:
        for j in range(x.shape[0]):
            states[r, j] = x[j, r]
    return bad


@inline
def spin_angle(along, norm):
    """``envs.rigid_body.spin_angle``: the angle between w and a body axis, π for no spin."""
    cos = along / norm if norm > 0 else -1.0
    return math.acos(clip(cos, -1.0, 1.0))


@njit
def intermediate_axis_step(states, memory, start, actions, p, out):
    """IntermediateAxisEnv's step.  p: I1, I2, I3, max_torque, dt, substeps, spin_rate, max_angle,
    min_spin, success_angle, action_cost, observation bound.  memory: worst_angle, spin_angle;
    start: energy, angular momentum (3)."""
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
        qw, qx, qy, qz, w1, w2, w3 = states[r, 0], states[r, 1], states[r, 2], states[r, 3], states[r, 4], states[r, 5], states[r, 6]
        norm = math.sqrt((w1 * w1 + w2 * w2) + w3 * w3)
        angle = spin_angle(w2, norm)
        if not bad:
            memory[r, 0] = max(memory[r, 0], angle)
            memory[r, 1] = angle
        alignment = 1.0 - angle / max_angle
        effort = -action_cost * ((a[0, r] * a[0, r] + a[1, r] * a[1, r]) + a[2, r] * a[2, r])
        terminated = bad or memory[r, 1] > max_angle or norm < min_spin * spin_rate
        energy = body.energy(qx, qy, w1, w2, w3, i1, i2, i3, 0.0)
        l1, l2, l3 = body.angular_momentum(qw, qx, qy, qz, w1, w2, w3, i1, i2, i3)
        out[0, r] = 0.0 if bad else alignment + effort
        out[1, r], out[2, r], out[3, r], out[4, r] = terminated, bad, alignment, effort
        out[5, r], out[6, r], out[7, r], out[8, r] = energy, l1, l2, l3
        out[9, r], out[10, r] = drift(energy, start[r, 0]), drift3(l1, l2, l3, start[r, 1], start[r, 2], start[r, 3])
        out[11, r], out[12, r] = memory[r, 1], memory[r, 0] <= success_angle and not terminated
        out[13, r], out[14, r], out[15, r] = clip(w1 / spin_rate, -bound, bound), clip(w2 / spin_rate, -bound, bound), clip(w3 / spin_rate, -bound, bound)
    return 0
