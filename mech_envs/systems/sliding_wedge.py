"""A ball on a frictionless incline whose wedge moves horizontally, driven by an actuator.

The wedge's top corner is at horizontal position ``x_w`` and height ``H = L sin α`` above the floor;
the ball is a point mass at distance ``q`` down the incline from that corner, so
``x = x_w + q cos α``, ``y = H - q sin α``.  With ``T = ½ m (x'² + y'²)`` and ``V = m g y``,
Lagrange's equation for q, with the wedge's acceleration ``a = x_w''`` imposed by an actuator, is::

    q'' = g sin α - a cos α,        x_w'' = a

At ``a = 0`` the wedge slides at constant velocity and ``q'' = g sin α``, as on a wedge at rest.
These two lines are derived by :mod:`mech_envs.lagrangian` from T and V in tests/test_sliding_wedge.py
(x_w as a driven coordinate), which checks them against this module.

The equations are written once, in :func:`rates`, plain arithmetic on components: the numpy
:meth:`SlidingWedge.derivative` calls it on arrays, and the compiled kernel of
:mod:`mech_envs.systems.lagrangian_family_fast` inlines it on scalars.
"""

from __future__ import annotations

import numpy as np

from mech_envs import fast as fast_path
from mech_envs import validation
from mech_envs.formula import formula
from mech_envs.systems import lagrangian_family_fast
from mech_envs.systems.base import System
from mech_envs.systems.lagrangian_family_formulas import wedge_rates as rates


@formula
def energies(q, q_dot, v_wedge, mass, gravity, height, sin, cos):
    """``(energy, wedge_frame_energy)`` (J) of one state or arrays of them: the ball's energy in the
    floor frame, ``½ m (q'² + 2 q' v_w cos α + v_w²) + m g (H - q sin α)`` — not conserved even at
    constant wedge velocity, the normal force of a moving incline does work — and in the wedge's
    frame, ``½ m q'² + m g (H - q sin α)``, conserved while the wedge moves at constant velocity."""
    potential = mass * gravity * (height - q * sin)
    kinetic = 0.5 * mass * (q_dot * q_dot + 2.0 * q_dot * v_wedge * cos + v_wedge * v_wedge)
    return kinetic + potential, 0.5 * mass * (q_dot * q_dot) + potential


class SlidingWedge(System):
    """State ``(q, q_dot, x_wedge, v_wedge)`` in m and m/s; control: the wedge acceleration (m/s²).

    Args:
        angle: incline angle α, rad, in (0, π/2).
        incline_length: length L of the incline, m (the ball is on it for 0 <= q <= L).
        gravity: g, m/s².
        mass: the ball's mass, kg (scales the energies only).
    """

    state_labels = ("q", "q_dot", "x_wedge", "v_wedge")
    control_labels = ("a_wedge",)

    def __init__(
        self,
        angle: float = np.radians(30.0),
        incline_length: float = 2.0,
        gravity: float = 9.81,
        mass: float = 1.0,
    ):
        self.angle = validation.in_range("angle", angle, 1e-6, np.pi / 2 - 1e-6)
        self.incline_length = validation.positive("incline_length", incline_length)
        self.gravity = validation.positive("gravity", gravity, allow_zero=True)
        self.mass = validation.positive("mass", mass)
        self.height, self.sin, self.cos, self.g_sin = self.geometry(
            self.angle, self.incline_length, self.gravity
        )

    @staticmethod
    def geometry(angle, incline_length, gravity):
        """``(H, sin α, cos α, g sin α)``: the top corner's height above the floor and the constants
        of the equations of motion (of arrays of them too: a vector env's rows)."""
        sin, cos = np.sin(angle), np.cos(angle)
        return incline_length * sin, sin, cos, gravity * sin

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(q', q'', x_w', x_w'')`` (..., 4) for wedge accelerations (..., 1) in m/s² (:func:`rates`)."""
        parts = rates(
            state[..., 0],
            state[..., 1],
            state[..., 2],
            state[..., 3],
            control[..., 0],
            self.g_sin,
            self.cos,
        )
        return np.stack(np.broadcast_arrays(*parts), axis=-1)

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 1)
        out = lagrangian_family_fast.integrate_wedge(
            rows, controls, self.g_sin, self.cos, float(dt), int(substeps)
        )
        return out.reshape(lead + (4,))

    def ball_position(self, state: np.ndarray) -> np.ndarray:
        """The ball's (x, y) in the floor frame (..., 2), m."""
        q = state[..., 0]
        return np.stack(
            [state[..., 2] + q * np.cos(self.angle), self.height - q * np.sin(self.angle)], axis=-1
        )

    def energy(self, state: np.ndarray) -> np.ndarray:
        """The ball's energy in the floor frame (J): :func:`energies`."""
        return self.invariants(state)["energy"]

    def wedge_frame_energy(self, state: np.ndarray) -> np.ndarray:
        """The ball's energy in the wedge's frame (J), conserved at a = 0: :func:`energies`."""
        return self.invariants(state)["wedge_frame_energy"]

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """``energy`` (floor frame, a diagnostic) and ``wedge_frame_energy`` (conserved at a = 0)."""
        energy, wedge_frame = energies(
            state[..., 0],
            state[..., 1],
            state[..., 3],
            self.mass,
            self.gravity,
            self.height,
            self.sin,
            self.cos,
        )
        return {"energy": energy, "wedge_frame_energy": wedge_frame}
