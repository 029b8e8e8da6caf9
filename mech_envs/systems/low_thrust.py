"""A low-thrust spacecraft about the Sun whose mass is part of the state (physics only).

The relative two-body equation (Kepler's problem) with a thrust *force* ``T`` and the rocket's mass
flow: ``r' = v``, ``v' = -μ r / |r|³ + T / m``, ``m' = -|T| / c`` with ``c = Isp g0`` the exhaust
speed.  In the units of Zavoli & Federici (2021), which the rendezvous task keeps:

* length: ``AU_KM`` = 1.496·10⁸ km (their ``rconv``; the IAU au is 1.495978707·10⁸ km),
* gravitational parameter: ``MU_SUN_KM3_S2`` = 132,712,440,018 km³/s², so that μ = 1,
* time: ``TIME_UNIT_S = sqrt(AU³ / μ)`` = 5.02275·10⁶ s = 58.1337 days (one year / 2π),
* velocity ``VELOCITY_UNIT_KM_S = AU / TIME_UNIT`` = 29.7845 km/s, acceleration
  ``ACCELERATION_UNIT_M_S2`` = 5.92991·10⁻³ m/s²,
* mass: the spacecraft's initial mass (m = 1 at the start), force: mass unit × acceleration unit.

:func:`thrust_unit` and :func:`exhaust_speed_unit` convert newtons and seconds of specific impulse
into these units (``G0_M_S2`` = 9.80665 m/s², standard gravity).  The equations are written once,
in :func:`~mech_envs.systems.low_thrust_fast.rocket_rates` (a :func:`~mech_envs.formula.formula`:
numpy columns and compiled scalars, beside the compiled RK4 kernel that inlines it).
"""

from __future__ import annotations

import numpy as np

from mech_envs import fast as fast_path
from mech_envs import validation
from mech_envs.systems.base import System
from mech_envs.systems.low_thrust_fast import integrate_rocket, rocket_rates

#: Zavoli & Federici's units (their ``main_lowthrust_input.py``): the Sun's μ and their AU
MU_SUN_KM3_S2 = 132_712_440_018.0
AU_KM = 149_600_000.0
#: standard gravity (as in the definition of specific impulse)
G0_M_S2 = 9.80665
TIME_UNIT_S = float(np.sqrt(AU_KM**3 / MU_SUN_KM3_S2))
TIME_UNIT_DAYS = TIME_UNIT_S / 86400.0
VELOCITY_UNIT_KM_S = AU_KM / TIME_UNIT_S
ACCELERATION_UNIT_M_S2 = 1000.0 * VELOCITY_UNIT_KM_S / TIME_UNIT_S


def thrust_unit(thrust_n: float, mass_kg: float) -> float:
    """A thrust in newtons in the units of force of a craft of ``mass_kg`` (its mass unit):
    ``T / (m0 · μ / AU²)``; 0.5 N on 1000 kg is 0.0843182."""
    return float(thrust_n) / (float(mass_kg) * ACCELERATION_UNIT_M_S2)


def exhaust_speed_unit(specific_impulse_s: float) -> float:
    """The exhaust speed ``c = Isp g0`` of a specific impulse in seconds, in velocity units
    (2000 s: 19.6133 km/s = 0.658507)."""
    return float(specific_impulse_s) * G0_M_S2 / (1000.0 * VELOCITY_UNIT_KM_S)


class RocketTwoBody(System):
    """Kepler's problem with a rocket: position, velocity and mass (module docstring for the units).

    Args:
        mu: the central body's gravitational parameter (1 in the task's units).
        exhaust_speed: ``c = Isp g0`` in velocity units (:func:`exhaust_speed_unit`).

    Control: the thrust force ``(T_x, T_y, T_z)`` in units of force (:func:`thrust_unit`).
    """

    state_labels = ("x", "y", "z", "vx", "vy", "vz", "mass")
    control_labels = ("thrust_x", "thrust_y", "thrust_z")

    def __init__(self, mu: float = 1.0, exhaust_speed: float = exhaust_speed_unit(2000.0)):
        self.mu = validation.positive("mu", mu)
        self.exhaust_speed = validation.positive("exhaust_speed", exhaust_speed)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        s, u = np.moveaxis(np.asarray(state, float), -1, 0), np.moveaxis(np.asarray(control), -1, 0)
        return np.stack(
            np.broadcast_arrays(*rocket_rates(*s, *u, self.mu, self.exhaust_speed)), axis=-1
        )

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 3)
        return integrate_rocket(
            rows, controls, self.mu, self.exhaust_speed, float(dt), int(substeps)
        ).reshape(lead + (7,))

    def energy(self, state: np.ndarray) -> np.ndarray:
        """Specific orbital energy ``|v|²/2 - μ/|r|`` (per unit mass)."""
        r, v = state[..., :3], state[..., 3:6]
        return 0.5 * np.sum(v * v, axis=-1) - self.mu / np.linalg.norm(r, axis=-1)

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Conserved without thrust: the specific energy, the specific angular momentum ``r x v``
        and the mass."""
        return {
            "energy": self.energy(state),
            "angular_momentum": np.cross(state[..., :3], state[..., 3:6]),
            "mass": np.asarray(state[..., 6]),
        }

    def validate_state(self, state) -> np.ndarray:
        s = super().validate_state(state)
        if not (np.linalg.norm(s[:3]) > 0 and s[6] > 0):
            raise ValueError(f"state must have r != 0 and mass > 0, got {state!r}")
        return s
