"""The spherical pendulum in Cartesian form: a bob on a massless rod on a universal joint, z up.

State ``(x, y, z, vx, vy, vz)``: the bob's position relative to the pivot (m) and its velocity (m/s).
Lagrange's equations in spherical coordinates (θ from the upward vertical, φ the azimuth)::

    θ'' = φ'² sin θ cos θ + (g / l) sin θ,    φ'' sin²θ + 2 φ' θ' sin θ cos θ = 0

are singular at both poles, and the swing-up task lives at the upper pole.  So the bob is
integrated in Cartesian coordinates, where nothing is singular::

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

The equations are written once, in :func:`acceleration` and :func:`onto_sphere`, plain arithmetic on
components: the numpy methods call them on arrays, and the compiled kernel of
:mod:`mech_envs.systems.lagrangian_family_fast` inlines them on scalars.
"""

from __future__ import annotations

import numpy as np

from mech_envs import fast as fast_path
from mech_envs import validation
from mech_envs.formula import formula
from mech_envs.systems import lagrangian_family_fast
from mech_envs.systems.base import System
from mech_envs.systems.lagrangian_family_formulas import onto_sphere
from mech_envs.systems.lagrangian_family_formulas import pendulum_acceleration as acceleration


@formula
def angular_velocity(x, y, z, vx, vy, vz):
    """``ω = r × v / |r|²`` (rad/s), perpendicular to the rod."""
    r2 = (x * x + y * y) + z * z
    return (y * vz - z * vy) / r2, (z * vx - x * vz) / r2, (x * vy - y * vx) / r2


@formula
def tilt(x, y, z):
    """ψ, the rod's angle from the upward vertical (rad, 0 upright, π hanging)."""
    return np.arctan2(np.hypot(x, y), z)


@formula
def constraint_error(x, y, z, length):
    """``|r| - l`` (m)."""
    return np.sqrt((x * x + y * y) + z * z) - length


@formula
def energies(x, y, z, vx, vy, vz, mass, gravity, length):
    """``(energy, L_z)``: ``½ m |v|² + m g (l + z)`` (J, zero hanging at rest, i.e.
    ``V = m g l (1 + cos θ)`` with θ from the upward vertical) and ``L_z = m (x v_y - y v_x)`` (N·m·s); both conserved at zero torque."""
    return 0.5 * mass * ((vx * vx + vy * vy) + vz * vz) + mass * gravity * (length + z), mass * (
        x * vy - y * vx
    )


class SphericalPendulum(System):
    """Bob of ``mass`` on a rod of ``length`` under ``gravity`` (along -z), torque ``(τx, τy)`` at the pivot.

    Args:
        mass: kg.  length: m.  gravity: m/s².
        stabilization: Baumgarte rate β, 1/s (0 disables it; ``project`` still holds the constraint).
    """

    state_labels = ("x", "y", "z", "vx", "vy", "vz")
    control_labels = ("tau_x", "tau_y")

    def __init__(
        self,
        mass: float = 1.0,
        length: float = 1.0,
        gravity: float = 9.81,
        stabilization: float = 10.0,
    ):
        self.mass = validation.positive("mass", mass)
        self.length = validation.positive("length", length)
        self.gravity = validation.positive("gravity", gravity, allow_zero=True)
        self.stabilization = validation.positive("stabilization", stabilization, allow_zero=True)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(v, r'')`` of shape (..., 6) for pivot torques (..., 2) in N·m (:func:`acceleration`)."""
        x, y, z, vx, vy, vz = (state[..., i] for i in range(6))
        ax, ay, az = acceleration(
            x,
            y,
            z,
            vx,
            vy,
            vz,
            control[..., 0],
            control[..., 1],
            self.mass,
            self.gravity,
            self.stabilization,
            self.length,
        )
        return np.stack(np.broadcast_arrays(vx, vy, vz, ax, ay, az), axis=-1)

    def project(self, state: np.ndarray) -> np.ndarray:
        """Back onto the constraint: ``|r| = l`` and the velocity tangent to the sphere (:func:`onto_sphere`)."""
        return np.stack(onto_sphere(*(state[..., i] for i in range(6)), self.length), axis=-1)

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 2)
        out = lagrangian_family_fast.integrate_pendulum(
            rows,
            controls,
            self.mass,
            self.gravity,
            self.stabilization,
            self.length,
            float(dt),
            int(substeps),
        )
        return out.reshape(lead + (6,))

    # ----- geometry and invariants (the component formulas above, on arrays) -------------------
    def angular_velocity(self, state: np.ndarray) -> np.ndarray:
        """``ω = r × v / |r|²`` (rad/s), perpendicular to the rod (:func:`angular_velocity`)."""
        return np.stack(angular_velocity(*(state[..., i] for i in range(6))), axis=-1)

    def angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """``L = m r × v`` about the pivot (N·m·s)."""
        return self.mass * np.cross(state[..., :3], state[..., 3:])

    def angular_momentum_z(self, state: np.ndarray) -> np.ndarray:
        """``L_z = m (x v_y - y v_x)`` (N·m·s), the third component of :meth:`angular_momentum` alone."""
        return self.invariants(state)["angular_momentum_z"]

    def tilt(self, state: np.ndarray) -> np.ndarray:
        """ψ, the rod's angle from the upward vertical (rad, 0 upright, π hanging): :func:`tilt`."""
        return tilt(state[..., 0], state[..., 1], state[..., 2])

    def energy(self, state: np.ndarray) -> np.ndarray:
        """``½ m |v|² + m g (l + z)`` (J): :func:`energies`."""
        return self.invariants(state)["energy"]

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Conserved with zero torque: energy and ``L_z`` (φ is cyclic; ``p_φ = L_z``)."""
        energy, lz = energies(
            *(state[..., i] for i in range(6)), self.mass, self.gravity, self.length
        )
        return {"energy": energy, "angular_momentum_z": lz}

    def constraint_error(self, state: np.ndarray) -> np.ndarray:
        """``|r| - l`` (m): :func:`constraint_error`."""
        return constraint_error(state[..., 0], state[..., 1], state[..., 2], self.length)

    def validate_state(self, state) -> np.ndarray:
        s = super().validate_state(state)
        r, v = s[:3], s[3:]
        if abs(np.linalg.norm(r) - self.length) > 1e-6 * self.length:
            raise ValueError(
                f"state[:3] must lie on the sphere |r| = length = {self.length}, got |r| = {np.linalg.norm(r):.9g}"
            )
        if abs(r @ v) > 1e-6 * self.length * max(1.0, np.linalg.norm(v)):
            raise ValueError(
                f"state[3:] (the velocity) must be tangent to the sphere, r·v = 0; got r·v = {r @ v:.3g}"
            )
        return s
