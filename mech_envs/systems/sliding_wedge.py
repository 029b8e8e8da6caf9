"""A ball on a frictionless incline whose wedge moves horizontally: the notes' first example.

The wedge's top corner is at horizontal position ``x_w`` and height ``H = L sin α`` above the floor;
the ball is a point mass at distance ``q`` down the incline from that corner, so
``x = x_w + q cos α``, ``y = H - q sin α``.  With ``T = ½ m (x'² + y'²)`` and ``V = m g y``,
Lagrange's equation for q, with the wedge's acceleration ``a = x_w''`` imposed by an actuator, is::

    q'' = g sin α - a cos α,        x_w'' = a

At ``a = 0`` the wedge slides at constant velocity and ``q'' = g sin α``, the notes' result.  These
two lines are derived by :mod:`mech_envs.lagrangian` from T and V in tests/test_sliding_wedge.py
(x_w as a driven coordinate), which checks them against this module.

The equations are written once, in :func:`rates`, plain arithmetic on components: the numpy
:meth:`SlidingWedge.derivative` calls it on arrays, and the compiled kernel of
:mod:`mech_envs.systems.lagrangian_family_fast` inlines it on scalars.
"""

from __future__ import annotations

import numpy as np

from mech_envs import fast as fast_path
from mech_envs import validation
from mech_envs.systems.base import System


def rates(q, q_dot, x_wedge, v_wedge, accel, g_sin, cos):
    """``(q', q'', x_w', x_w'')`` of one state or arrays of them: ``q'' = g sin α - a cos α``, ``x_w'' = a``.

    ``g_sin = g sin α`` and ``cos = cos α`` are the system's constants.  Only arithmetic, so the
    same function serves numpy arrays and the compiled kernel.
    """
    return q_dot, g_sin - accel * cos, v_wedge, accel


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

    def __init__(self, angle: float = np.radians(30.0), incline_length: float = 2.0, gravity: float = 9.81, mass: float = 1.0):
        self.angle = validation.in_range("angle", angle, 1e-6, np.pi / 2 - 1e-6)
        self.incline_length = validation.positive("incline_length", incline_length)
        self.gravity = validation.positive("gravity", gravity, allow_zero=True)
        self.mass = validation.positive("mass", mass)
        self.height = self.incline_length * np.sin(self.angle)  # H: the top corner above the floor
        self._g_sin, self._cos = self.gravity * np.sin(self.angle), np.cos(self.angle)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(q', q'', x_w', x_w'')`` (..., 4) for wedge accelerations (..., 1) in m/s² (:func:`rates`)."""
        parts = rates(state[..., 0], state[..., 1], state[..., 2], state[..., 3], control[..., 0], self._g_sin, self._cos)
        return np.stack(np.broadcast_arrays(*parts), axis=-1)

    def fast_integrator(self):
        """The compiled kernel of :mod:`mech_envs.systems.lagrangian_family_fast` (None without numba)."""
        return self._integrate_fast if fast_path.numba is not None else None

    def _integrate_fast(self, state, control, dt, substeps):
        from mech_envs.systems import lagrangian_family_fast  # here: that module imports this one's rates

        rows, controls, lead = fast_path.as_rows(state, control, 1)
        out = lagrangian_family_fast.integrate_wedge(rows, controls, self._g_sin, self._cos, float(dt), int(substeps))
        return out.reshape(lead + (4,))

    def ball_position(self, state: np.ndarray) -> np.ndarray:
        """The ball's (x, y) in the floor frame (..., 2), m."""
        q = state[..., 0]
        return np.stack([state[..., 2] + q * np.cos(self.angle), self.height - q * np.sin(self.angle)], axis=-1)

    def energy(self, state: np.ndarray) -> np.ndarray:
        """The ball's energy in the floor frame, ``½ m (q'² + 2 q' v_w cos α + v_w²) + m g (H - q sin α)`` (J).

        Not conserved even at constant wedge velocity: the normal force of a moving incline does work.
        """
        q, qd, v = state[..., 0], state[..., 1], state[..., 3]
        kinetic = 0.5 * self.mass * (qd**2 + 2.0 * qd * v * np.cos(self.angle) + v**2)
        return kinetic + self.mass * self.gravity * (self.height - q * np.sin(self.angle))

    def wedge_frame_energy(self, state: np.ndarray) -> np.ndarray:
        """``½ m q'² + m g (H - q sin α)`` (J): conserved while the wedge moves at constant velocity."""
        q, qd = state[..., 0], state[..., 1]
        return 0.5 * self.mass * qd**2 + self.mass * self.gravity * (self.height - q * np.sin(self.angle))

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """``energy`` (floor frame, a diagnostic) and ``wedge_frame_energy`` (conserved at a = 0)."""
        return {"energy": self.energy(state), "wedge_frame_energy": self.wedge_frame_energy(state)}
