"""Unit quaternions, scalar first ``(w, x, y, z)``, batched over leading axes.

Convention: a quaternion ``q`` rotates body-frame vectors into the inertial frame,
``v_inertial = q ⊗ (0, v_body) ⊗ q*``; its matrix ``R(q)`` has the body axes as columns.
"""

from __future__ import annotations

import numpy as np

from mech_envs.arrays import cross, norm  # noqa: F401  (rotations.cross/norm: used here, and by tasks)


def multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q``; shapes (..., 4)."""
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def conjugate(q: np.ndarray) -> np.ndarray:
    """``q*``: the inverse rotation of a unit quaternion."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalize(q: np.ndarray) -> np.ndarray:
    """Project onto the unit sphere (removes the integrator's slow drift of |q|)."""
    return q / norm(q)[..., None]


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix ``R(q)`` (..., 3, 3), body to inertial; columns are the body axes."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Body-frame vector(s) ``v`` (..., 3) expressed in the inertial frame: ``R(q) v``."""
    u = q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + q[..., :1] * t + cross(u, t)


def rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Inertial-frame vector(s) ``v`` expressed in the body frame: ``R(q)^T v``."""
    u = q[..., 1:]
    t = 2.0 * cross(v, u)
    return v + q[..., :1] * t + cross(t, u)


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` (rad) about the unit ``axis`` (..., 3)."""
    axis = np.asarray(axis, dtype=float)
    half = 0.5 * np.asarray(angle, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def random(rng: np.random.Generator, size: int | tuple | None = None) -> np.ndarray:
    """Uniformly distributed rotations (Haar measure): normalised 4-D Gaussians."""
    shape = (4,) if size is None else (*np.atleast_1d(size), 4)
    return normalize(rng.standard_normal(shape))


def kinematics(q: np.ndarray, omega_body: np.ndarray) -> np.ndarray:
    """Quaternion rate ``q' = ½ q ⊗ (0, ω)`` for the body-frame angular velocity ω."""
    w = q[..., :1]
    u = q[..., 1:]
    return 0.5 * np.concatenate(
        [-np.sum(u * omega_body, axis=-1, keepdims=True), w * omega_body + cross(u, omega_body)],
        axis=-1,
    )
