"""What the gravitation tasks share, written once (:mod:`mech_envs.envs.task`).

All three steer a spacecraft by a thrust acceleration of magnitude ``max_thrust · min(|action|, 1)``
and count the Δv spent (:func:`capped_thrust`, :func:`spent`); the two Earth-Moon tasks
(:class:`EarthMoonTask`) also share the three-body state, the thrust along the co-rotating axes,
the collision and close-encounter tests and the N-body invariants.  The physics is
:mod:`mech_envs.systems.gravitation`, its equations :mod:`mech_envs.systems.gravitation_formulas`.

The helpers here read records, and are inlined into their callers (``formula(inline=True)``: a
compiled call that passes an array pays its reference counting); the arithmetic they hand the
records' numbers to is compiled once and called (the module docstring of
:mod:`~mech_envs.systems.gravitation_formulas` says why).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mech_envs.envs.base import MechEnv
from mech_envs.envs.task import fields, pack_record
from mech_envs.formula import all_finite, formula, get3, norm3, put3, where
from mech_envs.systems import gravitation_fast as kernels
from mech_envs.systems.gravitation import NBody, collinear_lagrange_points, nbody_state_labels
from mech_envs.systems.gravitation_formulas import (
    conic_elements,
    jacobi_integral,
    kinetic_energy,
    momenta,
    position,
    potential_energy,
    primaries_frame,
    primaries_on_circle,
    synodic_coordinates,
    too_coarse,
    velocity,
)

TAU = 2.0 * np.pi
#: the velocity units of the gravitation tasks in km/s (``ThrustTask.velocity_unit_km_s``): AU per
#: Julian year (IAU 2012 au), and the Earth-Moon units (separation 384,400 km, time 1/n with n the
#: sidereal month's mean motion, 27.321661 days / 2π = 4.348 days)
AU_PER_YEAR_KM_S = 149_597_870.7 / (365.25 * 86400.0)
EARTH_MOON_TIME_UNIT_DAYS = 27.321661 / TAU
EARTH_MOON_KM_S = 384_400.0 / (EARTH_MOON_TIME_UNIT_DAYS * 86400.0)
#: the action of every gravitation task: a thrust direction and size (in the task's frame)
A = fields(("thrust", 3), name="Action")


class ThrustTask(MechEnv):
    """Shared: the picture's trail of the craft, and the task's velocity unit in km/s."""

    trail_length = 300
    observation_bound = 10.0
    #: one velocity unit of the task (its ``info["delta_v"]``) in km/s: :func:`delta_v_km_s`
    velocity_unit_km_s: float

    def trail_point(self, state: np.ndarray) -> np.ndarray:
        """The picture's point(s) (..., 3) of state(s) (..., n)."""
        raise NotImplementedError

    def trail(self) -> np.ndarray:
        """The recent trail points (k, 3) of this env's episode (:meth:`MechEnv.trail_states`, mapped to
        picture points only when a frame is drawn)."""
        states = self.trail_states()
        return self.trail_point(states) if len(states) else np.zeros((0, 3))


def delta_v_km_s(env, delta_v):
    """A gravitation task's Δv (``info["delta_v"]``, the task's velocity units) in km/s."""
    return np.asarray(delta_v, dtype=np.float64) * env.unwrapped.velocity_unit_km_s


@formula(inline=True)
def three_body_rates(x, u, gm1, gm2, gm3, dx):
    """``dx`` of three bodies' state (the nine position components, then the nine velocity
    components) under their gravity (``gm_i = G m_i``) and body 3's thrust ``u`` (an acceleration)."""
    a = kernels.three_body_acceleration(
        (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8]),
        u[U.thrust_x],
        u[U.thrust_y],
        u[U.thrust_z],
        gm1,
        gm2,
        gm3,
    )
    for j in range(9):
        dx[j] = x[9 + j]
        dx[9 + j] = a[j]


@formula(inline=True)
def capped_thrust(a):
    """The action with its norm capped at 1 (the thrust direction times the fraction), and the
    fraction ``|thrust| / max_thrust = min(|action|, 1)``."""
    ax, ay, az = get3(a, A.thrust)
    size = norm3(ax, ay, az)
    scale = np.maximum(size, 1.0)
    return ax / scale, ay / scale, az / scale, np.minimum(size, 1.0)


@formula(inline=True)
def thrust_fraction(a):
    """``|thrust| / max_thrust = min(|action|, 1)`` (:func:`capped_thrust`'s)."""
    ax, ay, az = get3(a, A.thrust)
    return np.minimum(norm3(ax, ay, az), 1.0)


@formula(inline=True)
def spent(delta_v, a, max_thrust, dt):
    """The episode's Δv after a step of action ``a``: ``+ max_thrust · min(|action|, 1) · dt``."""
    return delta_v + max_thrust * thrust_fraction(a) * dt


# ----- the Earth-Moon tasks: three bodies, the craft (body 3) steered along the co-rotating axes ------
X = fields(*nbody_state_labels(3), name="State")
U = fields(*NBody.control_labels, name="Control")
#: the first entries of both Earth-Moon tasks' parameter records (the shared formulas read them)
EARTH_MOON_RECORD = (
    "dt",
    "substeps",
    "max_thrust",
    "earth_mass",
    "moon_mass",
    "craft_mass",
    "gravitational_constant",
    "gm_earth",
    "gm_moon",
    "gm_craft",
    "earth_radius",
    "moon_radius",
    "mean_motion",
    "l1_x",
)
P = fields(*EARTH_MOON_RECORD, name="Record")


@formula(inline=True)
def place_primaries(x, phase, p):
    """The Earth and the Moon (bodies 1 and 2) into ``x``: on their circular orbit about the centre
    of mass at ``phase`` (rad), unit separation."""
    r1x, r1y, r1z, r2x, r2y, r2z, v1x, v1y, v1z, v2x, v2y, v2z = primaries_on_circle(
        phase, p[P.earth_mass], p[P.moon_mass], p[P.gravitational_constant], 1.0
    )
    put3(x, X.x1, r1x, r1y, r1z)
    put3(x, X.x2, r2x, r2y, r2z)
    put3(x, X.vx1, v1x, v1y, v1z)
    put3(x, X.vx2, v2x, v2y, v2z)


V = fields(
    "energy", ("linear_momentum", 3), ("angular_momentum", 3), "jacobi_constant", name="Invariants"
)
#: the invariants of other masses than the restricted problem's (``NBody.invariants``: no Jacobi constant)
V_ANY_MASSES = fields("energy", ("linear_momentum", 3), ("angular_momentum", 3), name="Invariants")
assert V_ANY_MASSES == V[: len(V_ANY_MASSES)]  # a prefix: nbody_invariants writes either
DEFAULT_MASSES = (1 - 0.01215, 0.01215, 0.0)
CRAFT, EARTH, MOON = 2, 0, 1  # the bodies


def check_masses(name, value):
    """Three masses ``(m1, m2, m3)`` with ``m1 >= m2 > 0`` and ``m3 >= 0``, as a tuple of floats."""
    system = NBody(value)
    m1, m2 = system.masses[0], system.masses[1] if system.n_bodies == 3 else 0.0
    # the mass ratio's floor is the Lagrange points' (collinear_lagrange_points)
    if system.n_bodies != 3 or not (m1 >= m2 > 0) or not m2 / (m1 + m2) >= 1e-12:
        raise ValueError(
            f"{name} must be (m1, m2, m3) with m1 >= m2 > 0, m2 / (m1 + m2) >= 1e-12 and m3 >= 0, "
            f"got {value!r}"
        )
    return tuple(float(m) for m in system.masses)


def _restricted(masses) -> bool:
    try:
        return NBody(masses).restricted
    except (TypeError, ValueError):  # the constructor's check then says what is wrong
        return True


@formula(inline=True)
def frame(x, p):
    """The co-rotating frame of the Earth and the Moon (:func:`~mech_envs.systems.gravitation_formulas.primaries_frame`)."""
    return primaries_frame(x, 3, p[P.earth_mass], p[P.moon_mass])


@formula(inline=True)
def synodic_craft(x, p):
    """The craft's position and velocity in the co-rotating frame (barycentric)."""
    return synodic_coordinates(x, CRAFT, 3, frame(x, p))


@formula(inline=True)
def jacobi(x, p):
    """The craft's Jacobi constant (:func:`~mech_envs.systems.gravitation_formulas.jacobi_integral`)."""
    return jacobi_integral(x, frame(x, p), p[P.gm_earth], p[P.gm_moon])


@formula(inline=True)
def _body(x, body, ok, stand_in):
    """A body's position and velocity where ``ok``, else ``stand_in`` for each (no arithmetic on what
    is not finite: numpy would warn of it)."""
    px, py, pz = position(x, body)
    vx, vy, vz = velocity(x, body, 3)
    return (
        where(ok, px, stand_in),
        where(ok, py, stand_in),
        where(ok, pz, stand_in),
        where(ok, vx, stand_in),
        where(ok, vy, stand_in),
        where(ok, vz, stand_in),
    )


@formula(inline=True)
def closest_approaches(x, p, ok):
    """The craft's closest expected approach to the Earth and to the Moon within ``dt``, on the two-body
    conic about each (a radial stand-in where not ``ok``)."""
    cx, cy, cz, cvx, cvy, cvz = _body(x, CRAFT, ok, 2.0)
    ex, ey, ez, evx, evy, evz = _body(x, EARTH, ok, 0.0)
    mx, my, mz, mvx, mvy, mvz = _body(x, MOON, ok, 1.0)
    earth = conic_elements(
        cx - ex, cy - ey, cz - ez, cvx - evx, cvy - evy, cvz - evz, p[P.gm_earth], p[P.dt]
    ).closest
    moon = conic_elements(
        cx - mx, cy - my, cz - mz, cvx - mvx, cvy - mvy, cvz - mvz, p[P.gm_moon], p[P.dt]
    ).closest
    return earth, moon


@formula(inline=True)
def collided(x, p):
    """Inside a primary now, or on a two-body conic that plunges into it before the next step."""
    earth, moon = closest_approaches(x, p, True)
    return np.logical_or(earth < p[P.earth_radius], moon < p[P.moon_radius])


class EarthMoonTask(ThrustTask):
    """Shared by the Earth-Moon tasks: the three-body system with the primaries on their circular
    orbit, thrust along the co-rotating axes, collisions with the primaries, the close-encounter test.

    Masses other than the restricted problem's (``m3 > 0``) get the task's variant without the
    Jacobi constant among the invariants (:func:`with_any_masses`)."""

    primary_radii = (6371.0 / 384400.0, 1737.4 / 384400.0)  # Earth, Moon in units of the separation
    velocity_unit_km_s = EARTH_MOON_KM_S
    #: the caption's time unit: the tasks' time is in units of 1/n (4.348 days)
    time_unit = f"× {EARTH_MOON_TIME_UNIT_DAYS:.2f} d"
    any_masses: type | None = None  # the variant for masses that are not the restricted problem's

    @classmethod
    def variant(cls, arguments):
        # a massive third body: no Jacobi constant among the invariants, a layout of its own
        masses = arguments.get("masses", DEFAULT_MASSES)
        if cls.any_masses is not None and not _restricted(masses):
            return cls.any_masses
        return cls

    def start_earth_moon(self, render_mode) -> None:
        """:meth:`MechEnv.start_env` with the three-body system, and the record's shared entries."""
        system = NBody(self.masses, self.gravitational_constant)
        self.start_env(system, render_mode)
        self.earth_mass, self.moon_mass, self.craft_mass = (float(m) for m in system.masses)
        self.gm_earth, self.gm_moon, self.gm_craft = (float(gm) for gm in system.gm)
        self.earth_radius, self.moon_radius = self.primary_radii
        self.mu = system.mass_ratio
        self.mean_motion = float(
            np.sqrt(system.gravitational_constant * (system.masses[0] + system.masses[1]))
        )
        self.l1 = np.array([collinear_lagrange_points(self.mu)[0], 0.0, 0.0])
        self.l1_x = float(self.l1[0])
        self.moon = np.array([1.0 - self.mu, 0.0, 0.0])  # in the co-rotating frame

    def primaries_state(self, phase) -> np.ndarray:
        """State(s) with the primaries on their circular orbit at ``phase`` (..., batched) and the craft at the origin."""
        r, v = self.system.circular_primaries(1.0, phase)
        craft = np.zeros(r.shape[:-2] + (1, 3))
        return self.system.pack(
            np.concatenate([r, craft], axis=-2), np.concatenate([v, craft], axis=-2)
        )

    def closest_approaches(self, state: np.ndarray):
        """The craft's closest expected approach to the Earth and to the Moon before the next step."""
        return closest_approaches(np.moveaxis(state, -1, 0), pack_record(self), True)

    def collided(self, state: np.ndarray) -> np.ndarray:
        """Inside a primary now, or on a two-body conic that plunges into it before the next step."""
        return np.asarray(collided(np.moveaxis(state, -1, 0), pack_record(self)))

    def trail_point(self, state):
        return self.system.to_synodic(state)[..., :3]

    # ----- the shared formulas --------------------------------------------------------------------
    @staticmethod
    @formula
    def control(x, a, p, u):
        bx, by, bz, _ = capped_thrust(a)
        f, thrust = frame(x, p), p[P.max_thrust]
        put3(
            u,
            U.thrust_x,
            thrust * ((f.xx * bx + f.yx * by) + f.zx * bz),
            thrust * ((f.xy * bx + f.yy * by) + f.zy * bz),
            thrust * ((f.xz * bx + f.yz * by) + f.zz * bz),
        )

    @staticmethod
    @formula
    def advance(x, u, p):
        kernels.three_body_columns(
            x, u, p[P.gm_earth], p[P.gm_moon], p[P.gm_craft], p[P.dt, 0], int(p[P.substeps, 0])
        )

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        three_body_rates(x, u, p[P.gm_earth], p[P.gm_moon], p[P.gm_craft], dx)

    @staticmethod
    @formula
    def numerically_bad(x, p):
        """Non-finite, or an RK4 step too coarse for the closest approach to a primary above its surface
        now or within the next step (a one-radian limit: raise ``substeps``)."""
        ok = all_finite(x)
        earth, moon = closest_approaches(x, p, ok)
        h = p[P.dt] / p[P.substeps]
        coarse = np.logical_or(
            too_coarse(np.maximum(earth, p[P.earth_radius]), p[P.gm_earth], h, 1.0),
            too_coarse(np.maximum(moon, p[P.moon_radius]), p[P.gm_moon], h, 1.0),
        )
        return np.logical_or(np.logical_not(ok), coarse)

    @staticmethod
    @formula
    def invariants(x, p, v):
        nbody_invariants(x, p, v)
        v[V.jacobi_constant] = jacobi(x, p)


@formula(inline=True)
def nbody_invariants(x, p, v):
    """Energy, linear and angular momentum of the three bodies (``NBody.invariants``)."""
    masses = (p[P.earth_mass], p[P.moon_mass], p[P.craft_mass])
    v[V.energy] = kinetic_energy(x, masses) + potential_energy(
        x, masses, p[P.gravitational_constant]
    )
    px, py, pz, lx, ly, lz = momenta(x, masses)
    put3(v, V.linear_momentum, px, py, pz)
    put3(v, V.angular_momentum, lx, ly, lz)


def with_any_masses(task: type) -> type:
    """``task`` with its variant for masses other than the restricted problem's (``EarthMoonTask.any_masses``):
    a subclass whose invariants have no Jacobi constant, as ``NBody.invariants`` (the layout is the
    class's, so a different set of info keys is a different class)."""
    variant = type(
        task.__name__,
        (task,),
        {
            "__doc__": task.__doc__,
            "__module__": task.__module__,
            "__qualname__": f"{task.__qualname__}.any_masses",
            "layout": dataclasses.replace(task.layout, invariants=V_ANY_MASSES),
            "invariants": staticmethod(nbody_invariants),
        },
    )
    task.any_masses = variant
    return task
