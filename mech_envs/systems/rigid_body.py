"""A rigid body about a fixed point: Euler's equations and quaternion kinematics.

State ``(qw, qx, qy, qz, w1, w2, w3)``: the unit quaternion (scalar first) rotating body axes into
the inertial frame, and the angular velocity in body principal axes (rad/s).  The fixed point is
the centre of mass for a free body, the tip for a top.  The equations (Euler's equations, Goldstein
§5.5-5.6, with an external torque)::

    I1 w1' = (I2 - I3) w2 w3 + tau1        (and cyclic),   i.e.  I w' = (I w) x w + tau
    q'     = ½ q ⊗ (0, w)

Uniform gravity ``-g z`` acts on the mass at ``com_distance`` R along body axis 3; its torque about
the fixed point in body axes is ``R e3 x (-M g ẑ_b) = M g R (ẑ_b,2, -ẑ_b,1, 0)``, where
``ẑ_b = R(q)^T ẑ`` is the vertical seen from the body.  Integrating the quaternion rather than Euler
angles keeps the equations free of the gimbal-lock singularity at θ = 0; the symmetric top's
Euler-angle Lagrangian (Goldstein §5.7) serves as a test of this form (tests/test_rigid_body.py).

The invariants and the frames the tasks read are written once, as formulas on components
(:mod:`mech_envs.formula`): the numpy methods below call them on arrays, the tasks' compiled steps
inline them on one row's scalars.
"""

from __future__ import annotations

import numpy as np

from mech_envs import fast as fast_path
from mech_envs import rotations, validation
from mech_envs.formula import formula
from mech_envs.systems import rigid_body_fast
from mech_envs.systems.base import System


# ----- components, written once (numpy arrays or one row's scalars) ----------------------------------
# inline=True: a few multiplications each, in every row of every step (measured on HeavyTop-v0 at
# B = 4096: 1.55 ms a step called, 1.49 ms inlined)
@formula(inline=True)
def kinetic_energy(w1, w2, w3, i1, i2, i3):
    """``T = ½ Σ I_i w_i²`` (J)."""
    return 0.5 * ((i1 * (w1 * w1) + i2 * (w2 * w2)) + i3 * (w3 * w3))


@formula(inline=True)
def potential_energy(qx, qy, mgr):
    """``V = M g R cos θ`` (J): ``(e3)_z = 1 - 2 (qx² + qy²)``, the third row of the symmetry axis."""
    return mgr * (1 - 2 * (qx * qx + qy * qy))


@formula(inline=True)
def energy(qx, qy, w1, w2, w3, i1, i2, i3, mgr):
    """``T + V`` (J)."""
    return kinetic_energy(w1, w2, w3, i1, i2, i3) + potential_energy(qx, qy, mgr)


@formula(inline=True)
def rotate(qw, qx, qy, qz, v1, v2, v3):
    """``R(q) v``, the body vector v in the inertial frame, in :func:`mech_envs.rotations.rotate`'s
    order of operations: ``t = 2 u x v``, ``v + qw t + u x t`` with ``u = (qx, qy, qz)``."""
    t1, t2, t3 = 2.0 * (qy * v3 - qz * v2), 2.0 * (qz * v1 - qx * v3), 2.0 * (qx * v2 - qy * v1)
    return (
        (v1 + qw * t1) + (qy * t3 - qz * t2),
        (v2 + qw * t2) + (qz * t1 - qx * t3),
        (v3 + qw * t3) + (qx * t2 - qy * t1),
    )


@formula(inline=True)
def angular_momentum(qw, qx, qy, qz, w1, w2, w3, i1, i2, i3):
    """``L = R(q) I w`` (N·m·s), inertial components."""
    return rotate(qw, qx, qy, qz, i1 * w1, i2 * w2, i3 * w3)


@formula(inline=True)
def vertical_in_body(qw, qx, qy, qz):
    """``ẑ_b = R(q)^T ẑ``: the inertial vertical in body axes (the third row of R(q))."""
    return 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)


@formula(inline=True)
def symmetry_axis(qw, qx, qy, qz):
    """Body axis 3 in the inertial frame (the third column of R(q))."""
    return 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)


@formula(inline=True)
def vertical_angular_momentum(qw, qx, qy, qz, w1, w2, w3, i1, i2, i3):
    """``L_z = ẑ_b · I w`` (N·m·s)."""
    z1, z2, z3 = vertical_in_body(qw, qx, qy, qz)
    return (z1 * (i1 * w1) + z2 * (i2 * w2)) + z3 * (i3 * w3)


def _quaternion(q):
    return q[..., 0], q[..., 1], q[..., 2], q[..., 3]


def _components(state):
    return tuple(state[..., k] for k in range(7))


def gravity_torque(mass, gravity, com_distance):
    """``M g R`` (N·m): the scale of the gravity torque on a body whose centre of mass lies
    ``com_distance`` from the pivot."""
    return mass * gravity * com_distance


class RigidBody(System):
    """Rigid body about a fixed point under an external torque and optional gravity.

    Args:
        inertia: principal moments ``(I1, I2, I3)`` about the fixed point, kg·m²; positive and
            obeying the triangle inequality ``I1 <= I2 + I3`` (and cyclic), as every real body does.
        mass: kg (matters only with gravity).
        com_distance: signed distance R of the centre of mass along body axis 3, m.
        gravity: g, m/s², acting along inertial ``-z``.
        torque_frame: ``"body"`` (control = torque in body axes, thrusters on the body) or
            ``"inertial"`` (control = torque in the inertial frame, e.g. from a fixed actuator).
        spin_friction: c of the friction torque ``-c w3`` about body axis 3
            (:func:`~mech_envs.systems.rigid_body_fast.spin_friction_torque`), N·m·s/rad; 0 (the
            default) for none.
    """

    state_labels = ("qw", "qx", "qy", "qz", "w1", "w2", "w3")

    def __init__(
        self,
        inertia=(0.5, 1 / 3, 0.25),
        mass: float = 1.0,
        com_distance: float = 0.0,
        gravity: float = 0.0,
        torque_frame: str = "body",
        spin_friction: float = 0.0,
    ):
        inertia = validation.finite_vector("inertia", inertia, 3)
        if np.any(inertia <= 0):
            raise ValueError(f"inertia must be positive, got {tuple(inertia)}")
        for i in range(3):
            others = inertia[(i + 1) % 3] + inertia[(i + 2) % 3]
            if inertia[i] > others * (1 + 1e-12):
                raise ValueError(
                    f"inertia {tuple(inertia)} violates the triangle inequality I{i + 1} <= "
                    f"I{(i + 1) % 3 + 1} + I{(i + 2) % 3 + 1}: no rigid body has these moments"
                )
        if torque_frame not in ("body", "inertial"):
            raise ValueError(f'torque_frame must be "body" or "inertial", got {torque_frame!r}')
        self.inertia = inertia
        self.mass = validation.positive("mass", mass)
        self.com_distance = float(validation.finite_vector("com_distance", [com_distance], 1)[0])
        self.gravity = validation.positive("gravity", gravity, allow_zero=True)
        self.torque_frame = torque_frame
        self.spin_friction = validation.positive("spin_friction", spin_friction, allow_zero=True)
        self.control_labels = (
            ("tau1", "tau2", "tau3") if torque_frame == "body" else ("tau_x", "tau_y", "tau_z")
        )
        self.mgR = gravity_torque(self.mass, self.gravity, self.com_distance)
        self.symmetric = bool(np.isclose(inertia[0], inertia[1], rtol=1e-12, atol=0.0))

    # ----- dynamics -----------------------------------------------------------------------
    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(q', w')`` of shape (..., 7) for torques (..., 3) in N·m: the kernels' own equations
        (:func:`~mech_envs.systems.rigid_body_fast.components`) on numpy arrays."""
        i1, i2, i3 = self.inertia
        rates = rigid_body_fast.components(
            *np.moveaxis(np.asarray(state, dtype=np.float64), -1, 0),
            *np.moveaxis(np.asarray(control, dtype=np.float64), -1, 0),
            i1,
            i2,
            i3,
            self.mgR,
            self.spin_friction,
            self.torque_frame == "inertial",
            bool(self.mgR),
            bool(self.spin_friction),
        )
        return np.stack(np.broadcast_arrays(*rates), axis=-1)

    def project(self, state: np.ndarray) -> np.ndarray:
        """Renormalise the quaternion (once per control step)."""
        return np.concatenate([rotations.normalize(state[..., :4]), state[..., 4:]], axis=-1)

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 3)
        out = rigid_body_fast.integrate(
            rows,
            controls,
            self.inertia,
            self.mgR,
            self.torque_frame == "inertial",
            float(dt),
            int(substeps),
            self.spin_friction,
        )
        return out.reshape(lead + (7,))

    @staticmethod
    def vertical_in_body(q: np.ndarray) -> np.ndarray:
        """``ẑ_b = R(q)^T ẑ``: the inertial vertical in body axes (..., 3) (:func:`vertical_in_body`)."""
        return np.stack(np.broadcast_arrays(*vertical_in_body(*_quaternion(q))), axis=-1)

    @staticmethod
    def symmetry_axis(q: np.ndarray) -> np.ndarray:
        """Body axis 3 in the inertial frame (..., 3) (:func:`symmetry_axis`)."""
        return np.stack(np.broadcast_arrays(*symmetry_axis(*_quaternion(q))), axis=-1)

    # ----- invariants (the component formulas above) ---------------------------------------------
    def kinetic_energy(self, state: np.ndarray) -> np.ndarray:
        """``T = ½ Σ I_i w_i²`` (J)."""
        return kinetic_energy(state[..., 4], state[..., 5], state[..., 6], *self.inertia)

    def potential_energy(self, state: np.ndarray) -> np.ndarray:
        """``V = M g R cos θ`` (J), θ the inclination of body axis 3; zero at the fixed point's level."""
        return potential_energy(state[..., 1], state[..., 2], self.mgR)

    def energy(self, state: np.ndarray) -> np.ndarray:
        return energy(
            state[..., 1],
            state[..., 2],
            state[..., 4],
            state[..., 5],
            state[..., 6],
            *self.inertia,
            self.mgR,
        )

    def angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """Inertial angular momentum about the fixed point, ``R(q) I w`` (N·m·s), (..., 3)."""
        return np.stack(angular_momentum(*_components(state), *self.inertia), axis=-1)

    def vertical_angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """``L_z``, the vertical component of :meth:`angular_momentum`: ``ẑ_b · I w`` (N·m·s)."""
        return vertical_angular_momentum(*_components(state), *self.inertia)

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Conserved with zero control (and no spin friction, which drains all three): energy and
        the L vector (torque-free); with gravity, energy, the vertical component ``L_z``, and for a
        symmetric top (I1 = I2) the spin ``w3``."""
        if not self.mgR:
            return {"energy": self.energy(state), "angular_momentum": self.angular_momentum(state)}
        out = {
            "energy": self.energy(state),
            "angular_momentum_z": self.vertical_angular_momentum(state),
        }
        if self.symmetric:
            out["spin"] = state[..., 6]
        return out

    def validate_state(self, state) -> np.ndarray:
        s = super().validate_state(state)
        norm = np.linalg.norm(s[:4])
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(
                f"state[:4] must be a unit quaternion (qw, qx, qy, qz), got |q| = {norm:.9g}"
            )
        return s  # kept bit for bit: reset(options={"state": s}) starts exactly at s
