"""The spherical pendulum in Cartesian form: a bob on a massless rod on a universal joint, z up.

State ``(x, y, z, vx, vy, vz)``: the bob's position relative to the pivot (m) and its velocity (m/s).
The notes' (θ, φ) equations (θ from the upward vertical)::

    θ'' = φ'² sin θ cos θ + (g / l) sin θ,    φ'' sin²θ + 2 φ' θ' sin θ cos θ = 0

are singular at both poles (the notes print ∂L/∂θ where ∂L/∂θ' is meant; the equations above are
the corrected ones), and the swing-up task lives at the upper pole.  So the bob is integrated in
Cartesian coordinates, where nothing is singular::

    m r'' = -m g ẑ + F - m λ r,        F = τ × r / |r|²

``F`` is the force through which a torque τ at the pivot acts on the bob (its moment about the pivot,
``r × F``, is the part of τ perpendicular to the rod; the part along the rod turns only the massless
rod and is taken by the joint).  The tension λ keeps the rod's length: holding
``C = ½ (|r|² - l²)`` at zero needs ``C'' = 0``, i.e. ``λ |r|² = |v|² - g z + r·F/m``.  Integration
error drifts off ``C = 0`` (``C'' = 0`` alone lets C grow linearly), so λ carries Baumgarte's
stabilising terms, ``C'' + 2β C' + β² C = 0`` (Baumgarte 1972):

    λ |r|² = |v|² - g z + r·F/m + 2 β r·v + β² C

which equals the exact tension on the constraint manifold; :meth:`SphericalPendulum.project` then
puts the state back on ``|r| = l``, ``r·v = 0`` once per control step.  The (θ, φ) equations, an
angular-momentum formulation and the conical orbit are tests of this form
(tests/test_spherical_pendulum.py).
"""

from __future__ import annotations

import numpy as np

from mech_envs import rotations, validation
from mech_envs.systems.base import System


class SphericalPendulum(System):
    """Bob of ``mass`` on a rod of ``length`` under ``gravity`` (along -z), torque ``(τx, τy)`` at the pivot.

    Args:
        mass: kg.  length: m.  gravity: m/s².
        stabilization: Baumgarte rate β, 1/s (0 disables it; ``project`` still holds the constraint).
    """

    state_labels = ("x", "y", "z", "vx", "vy", "vz")
    control_labels = ("tau_x", "tau_y")

    def __init__(self, mass: float = 1.0, length: float = 1.0, gravity: float = 9.81, stabilization: float = 10.0):
        self.mass = validation.positive("mass", mass)
        self.length = validation.positive("length", length)
        self.gravity = validation.positive("gravity", gravity, allow_zero=True)
        self.stabilization = validation.positive("stabilization", stabilization, allow_zero=True)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(v, r'')`` of shape (..., 6) for pivot torques (..., 2) in N·m.

        Written out in components (no np.cross / keepdims sums): this runs once per RK4 stage.
        """
        x, y, z, vx, vy, vz = (state[..., i] for i in range(6))
        r2 = x * x + y * y + z * z
        # F / m = (τx, τy, 0) × r / (m |r|²); r·F = 0 by construction
        k = 1.0 / (self.mass * r2)
        fx, fy, fz = control[..., 1] * z * k, -control[..., 0] * z * k, (control[..., 0] * y - control[..., 1] * x) * k
        beta = self.stabilization
        rv = x * vx + y * vy + z * vz
        tension = (vx * vx + vy * vy + vz * vz - self.gravity * z + 2.0 * beta * rv + 0.5 * beta * beta * (r2 - self.length**2)) / r2
        return np.stack([vx, vy, vz, fx - tension * x, fy - tension * y, fz - tension * z - self.gravity], axis=-1)

    def project(self, state: np.ndarray) -> np.ndarray:
        """Back onto the constraint: ``|r| = l`` and the velocity tangent to the sphere."""
        r, v = state[..., :3], state[..., 3:]
        n = r / np.linalg.norm(r, axis=-1, keepdims=True)
        v = v - np.sum(v * n, axis=-1, keepdims=True) * n
        return np.concatenate([self.length * n, v], axis=-1)

    # ----- geometry and invariants --------------------------------------------------------
    def angular_velocity(self, state: np.ndarray) -> np.ndarray:
        """``ω = r × v / |r|²`` (rad/s), perpendicular to the rod."""
        r, v = state[..., :3], state[..., 3:]
        return rotations.cross(r, v) / np.sum(r * r, axis=-1, keepdims=True)

    def angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """``L = m r × v`` about the pivot (N·m·s)."""
        return self.mass * rotations.cross(state[..., :3], state[..., 3:])

    def tilt(self, state: np.ndarray) -> np.ndarray:
        """ψ, the rod's angle from the upward vertical (rad, 0 upright, π hanging)."""
        r = state[..., :3]
        return np.arctan2(np.hypot(r[..., 0], r[..., 1]), r[..., 2])

    def energy(self, state: np.ndarray) -> np.ndarray:
        """``½ m |v|² + m g (l + z)`` (J), zero hanging at rest, as the notes' ``V = m g l (1 + cos θ)``."""
        v = state[..., 3:]
        return 0.5 * self.mass * np.sum(v * v, axis=-1) + self.mass * self.gravity * (self.length + state[..., 2])

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Conserved with zero torque: energy and ``L_z`` (φ is cyclic; ``p_φ = L_z``)."""
        return {"energy": self.energy(state), "angular_momentum_z": self.angular_momentum(state)[..., 2]}

    def constraint_error(self, state: np.ndarray) -> np.ndarray:
        """``|r| - l`` (m)."""
        return np.linalg.norm(state[..., :3], axis=-1) - self.length

    def validate_state(self, state) -> np.ndarray:
        s = super().validate_state(state)
        r, v = s[:3], s[3:]
        if abs(np.linalg.norm(r) - self.length) > 1e-6 * self.length:
            raise ValueError(f"state[:3] must lie on the sphere |r| = length = {self.length}, got |r| = {np.linalg.norm(r):.9g}")
        if abs(r @ v) > 1e-6 * self.length * max(1.0, np.linalg.norm(v)):
            raise ValueError(f"state[3:] (the velocity) must be tangent to the sphere, r·v = 0; got r·v = {r @ v:.3g}")
        return s
