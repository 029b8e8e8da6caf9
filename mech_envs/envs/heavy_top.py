"""HeavyTop-v0: bring a nodding heavy top into nutation-free steady precession at a target inclination.

The physics is :class:`mech_envs.systems.rigid_body.RigidBody` (with gravity, torque in the inertial
frame); this module holds the task, written once (:mod:`mech_envs.envs.task`).
"""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs.base import MechEnv
from mech_envs.envs.rigid_body_common import (
    X,
    body_rates,
    euler_components,
    optional,
    step_too_coarse,
    unit_attitude,
    vector_of,
)
from mech_envs.envs.task import Argument, TaskLayout, fields, timing
from mech_envs.formula import formula, where
from mech_envs.render.rigid_body import draw_top
from mech_envs.systems import rigid_body_fast as body
from mech_envs.systems.rigid_body import (
    RigidBody,
    energy,
    gravity_torque,
    rotate,
    symmetry_axis,
    vertical_angular_momentum,
)

A = fields("tilt", "push", name="Action")  # along ê_θ and ê_φ
U = fields("tau_x", "tau_y", "tau_z", name="Control")
P = fields(
    "dt",
    "substeps",
    "i1",
    "i2",
    "i3",
    "transverse_inertia",
    "mgR",
    "max_torque",
    "target_inclination",
    "theta_scale",
    "rate_scale",
    "spin_rate",
    "fall_inclination",
    "action_cost",
    name="Record",
)
# the memory keeps the latest state's reading (θ and the observation's first three), so that the reward,
# the terminal test, the info and the observation read it rather than computing it again (measured at
# B = 4096: 1.9 ms a step computing it four times, 1.5 ms once); it is computed with the record of its
# step, so a parameter changed mid-episode (set_attr) shows from the next step on
M = fields("inclination", "inclination_error", "nodding", "precession_error", name="Memory")
V = fields("energy", "angular_momentum_z", "spin", name="Invariants")
T = fields("precession", "action", name="Terms")
I = fields("inclination", "is_success", name="Info")  # noqa: E741
O = fields("inclination_error", "nodding", "precession_error", "spin_error", name="Observation")
D = fields("theta", "phi", "psi", name="Draws")

FALL_INCLINATION = float(np.radians(80.0))  # the disc reaches the table
SUCCESS_INCLINATION = float(np.radians(2.0))  # |θ - θ*| counted as on target


# the top's geometry: inlined into the formulas that use it (measured at B = 4096: 1.68 ms a step
# called, 1.55 ms inlined; the old hand-written kernel took 1.43 ms)
@formula(inline=True)
def nodal_frame_of(qw, qx, qy, qz):
    """Inclination θ of the symmetry axis e3 and the unit vectors perpendicular to it (inertial frame):
    ``(θ, ê_θ, ê_φ)`` as ``θ, t1, t2, t3, f1, f2`` (ê_φ is horizontal).  At θ = 0 the azimuth is
    undefined; φ = 0 there."""
    e1, e2, e3 = symmetry_axis(qw, qx, qy, qz)
    sin_theta = np.hypot(e1, e2)
    theta = np.arctan2(sin_theta, e3)
    upright = sin_theta <= 1e-12
    safe = where(upright, 1.0, sin_theta)
    cos_phi, sin_phi = where(upright, 1.0, e1 / safe), where(upright, 0.0, e2 / safe)
    cos_theta = np.cos(theta)
    return theta, cos_theta * cos_phi, cos_theta * sin_phi, -np.sin(theta), -sin_phi, cos_phi


@formula(inline=True)
def slow_precession_rate(w3, theta, transverse_inertia, i3, mgr):
    """Slow root Φ of ``I1 Φ² cos θ - I3 w3 Φ + M g R = 0``, in the cancellation-free form
    ``2 M g R / (h + sqrt(h² - 4 c M g R))``; a top that no longer spins (``h + disc -> 0``) has no
    steady precession: 0 rather than inf."""
    h = i3 * w3
    c = transverse_inertia * np.cos(theta)
    disc = np.sqrt(np.maximum(h * h - 4.0 * c * mgr, 0.0))
    denominator = h + disc
    return where(denominator > 0.0, 2.0 * mgr / where(denominator > 0.0, denominator, 1.0), 0.0)


@formula(inline=True)
def reading(x, p):
    """θ and the observation's first three (before clipping) of a state record."""
    theta, t1, t2, t3, f1, f2 = nodal_frame_of(x[X.qw], x[X.qx], x[X.qy], x[X.qz])
    # ė3 = ω x e3 = R (w x ê3) = R (w2, -w1, 0): the axis' velocity from the body rates, one rotation
    r1, r2, r3 = rotate(x[X.qw], x[X.qx], x[X.qy], x[X.qz], x[X.w2], -x[X.w1], 0.0)
    phi_star = slow_precession_rate(
        x[X.w3], p[P.target_inclination], p[P.transverse_inertia], p[P.i3], p[P.mgR]
    )
    inclination_error = (theta - p[P.target_inclination]) / p[P.theta_scale]
    nodding = ((r1 * t1 + r2 * t2) + r3 * t3) / p[P.rate_scale]
    precession_error = (((r1 * f1 + r2 * f2) + r3 * 0.0) - phi_star * np.sin(theta)) / p[
        P.rate_scale
    ]
    return theta, inclination_error, nodding, precession_error


@formula(inline=True)
def top_invariants(x, p):
    """The energy and ``L_z`` of a state record, which every top conserves without a torque."""
    return (
        energy(x[X.qx], x[X.qy], x[X.w1], x[X.w2], x[X.w3], p[P.i1], p[P.i2], p[P.i3], p[P.mgR]),
        vertical_angular_momentum(
            x[X.qw], x[X.qx], x[X.qy], x[X.qz], x[X.w1], x[X.w2], x[X.w3], p[P.i1], p[P.i2], p[P.i3]
        ),
    )


def inclination_range(name: str, value) -> tuple[float, float]:
    """A check: a range ``(low, high)`` of inclinations with ``0 < low <= high < 80°``."""
    low, high = validation.finite_vector(name, value, 2)
    if not 0.0 < low <= high < FALL_INCLINATION:
        raise ValueError(
            f"{name} must be a range (low, high) with 0 < low <= high < 80° (in rad), got {value!r}"
        )
    return float(low), float(high)


class HeavyTopEnv(MechEnv):
    r"""Bring a nodding heavy top into nutation-free steady precession at a target inclination.

    ## Description
    A symmetric top spins on a fixed tip under gravity (Lagrange's top).  Its Lagrangian in Euler
    angles is ``L = ½ I1 (φ'² sin²θ + θ'²) + ½ I3 (ψ' + φ' cos θ)² - M g R cos θ`` (Goldstein
    eq. 5.62).  φ and ψ are cyclic, so ``p_φ`` (= ``L_z``) and ``p_ψ`` (= ``I3 w3``) are conserved.
    Steady precession at inclination θ with rate Φ requires ``I1 Φ² cos θ - I3 w3 Φ + M g R = 0``:
    two roots, slow and fast.  Released at rest in φ and θ, the top nods (nutates) between two
    inclinations while precessing.  The body is integrated as a quaternion with Euler's equations
    and the gravity torque (:class:`~mech_envs.systems.rigid_body.RigidBody`); the Euler-angle form
    is a test.

    Defaults model a real toy top: a 100 g disc of radius 2.5 cm (``I3 = ½ m r²``) whose centre of
    mass sits 2 cm above the tip (``I1 = ¼ m r² + m R²`` about the tip), spun at 200 rad/s (32 rev/s),
    three times the sleeping-top threshold ``w3 = 2 sqrt(I1 M g R) / I3`` ≈ 67 rad/s.  Its nutation
    period is ≈ 2π I1 / (I3 w3) ≈ 56 ms and its slow precession ≈ 3 rad/s, hence the 5 ms control step.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: a transverse torque held fixed in space over each control step,
    ``τ = max_torque (a0 ê_θ + a1 ê_φ)``, in the nodal frame of the symmetry axis at the start of
    the step: ``ê_θ`` tilts the axis away from the vertical, ``ê_φ`` pushes it along the precession.
    (A body-fixed torque would have to turn at the 200 rad/s spin to act in a steady direction.)

    ## Observation Space
    ``Box(-5, 5, (4,), float32)`` (clipped), with θ* the target, Φ* the slow steady-precession rate at
    θ* for the current spin, ``θ_scale = 0.25`` rad and ``rate_scale = M g R / (I3 spin_rate)``:

    | Num | Observation |
    |-----|-------------|
    | 0 | (θ - θ*) / θ_scale |
    | 1 | θ' / rate_scale (nodding) |
    | 2 | (φ' - Φ*) sin θ / rate_scale (precession-rate error) |
    | 3 | w3 / spin_rate - 1 |

    ## Rewards
    ``r = exp(-(o0² + o1² + o2²)) - action_cost |action|²``: 1 in steady precession at θ*.

    ## Starting State
    Inclination uniform in ``initial_inclination`` (rad), azimuth and spin phase uniform, angular
    velocity ``spin_rate`` along the symmetry axis only (no precession: the top will nod).

    ## Episode End
    Terminated when the disc reaches the table (θ > 80°) or on numerical trouble; truncated after
    400 steps (2 s).  ``info["is_success"]``: ``|θ - θ*| < 2°`` and the rate error
    ``sqrt(o1² + o2²) < 0.15`` at that step.  (With ``I1 ≠ I2`` the spin is no invariant and
    ``info`` has no ``spin``.)

    ## Arguments
    {arguments}

    ## Version History
    * v0: initial version.

    ## References
    Goldstein, *Classical Mechanics* §5.7 (the heavy symmetric top).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/HeavyTop-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape
    ((4,), (2,))
    """

    theta_scale = 0.25
    fall_inclination = FALL_INCLINATION

    arguments = (
        Argument(
            "inertia",
            (5.5625e-5, 5.5625e-5, 3.125e-5),
            "moments about the tip, kg·m²",
            vector_of(3),
        ),
        Argument("mass", 0.1, "kg", validation.greater_than_zero),
        Argument("com_distance", 0.02, "tip to centre of mass R, m", validation.greater_than_zero),
        Argument("gravity", 9.81, "m/s²", validation.greater_than_zero),
        Argument("spin_rate", 200.0, "initial spin w3, rad/s", validation.greater_than_zero),
        Argument(
            "initial_inclination",
            (float(np.radians(15.0)), float(np.radians(45.0))),
            "range of the release inclination, rad",
            inclination_range,
            "(15°, 45°)",
        ),
        Argument(
            "target_inclination",
            float(np.radians(30.0)),
            "θ*, rad",
            validation.within(1e-3, np.radians(75.0)),
            "30° (0.5236)",
        ),
        Argument(
            "max_torque",
            None,
            "N·m at ``|action| = 1``",
            optional(validation.at_least_zero),
            "0.2 M g R",
        ),
        Argument("action_cost", 0.01, "weight of ``|action|²``", validation.at_least_zero),
        *timing(0.005),
    )
    challenge_ranges = challenges.presets(
        mass=challenges.around(0.1, 0.02, 0.05, 0.1),
        com_distance=challenges.around(0.02, 0.02, 0.05, 0.1),
    )
    test_widths = {"mass": 0.2, "com_distance": 0.2}
    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        draws=D,
        booleans=("is_success",),
    )

    def setup(self, render_mode):
        system = RigidBody(
            self.inertia,
            mass=self.mass,
            com_distance=self.com_distance,
            gravity=self.gravity,
            torque_frame="inertial",
        )
        self.start_env(system, render_mode)
        self.set_derived()
        self.observation_space = gym.spaces.Box(-5.0, 5.0, (O._size,), dtype=np.float32)

    @classmethod
    def variant(cls, arguments):
        # I1 ≠ I2: another record of invariants (no conserved spin w3), so a layout of its own
        inertia = arguments.get("inertia", cls.arguments[0].default)
        try:
            with warnings.catch_warnings():  # a complex part (in an object array too) only warns
                warnings.simplefilter("error", np.exceptions.ComplexWarning)
                i1, i2 = (float(i) for i in np.asarray(inertia, dtype=np.float64)[:2])
        except (TypeError, ValueError, OverflowError, IndexError, np.exceptions.ComplexWarning):
            return cls  # the constructor's check says what is wrong
        symmetric = bool(np.isclose(i1, i2, rtol=1e-12, atol=0.0))
        return cls if symmetric else AsymmetricHeavyTopEnv

    @staticmethod
    def derived(a):
        """The record's entries derived from the arguments ``a`` (name -> value): read by setup and,
        by a vector env whose rows draw their own masses (mech_envs.variation: arrays of rows)."""
        i1, i2, i3 = np.asarray(a["inertia"], dtype=np.float64).T
        mgr = gravity_torque(a["mass"], a["gravity"], a["com_distance"])
        with np.errstate(divide="ignore", over="ignore"):
            rate_scale = mgr / (i3 * a["spin_rate"])
        if not np.all(
            np.isfinite(rate_scale)
        ):  # extreme but valid numbers, e.g. I3 spin_rate underflowing
            raise ValueError(
                "the top's rate scale M g R / (I3 spin_rate) is not a finite number for mass "
                f"{a['mass']!r}, gravity {a['gravity']!r}, com_distance {a['com_distance']!r}, "
                f"inertia {a['inertia']!r} and spin_rate {a['spin_rate']!r}"
            )
        return {
            "i1": i1,
            "i2": i2,
            "i3": i3,
            "transverse_inertia": 0.5
            * (i1 + i2),  # I1 of the precession (an asymmetric top's mean)
            "mgR": mgr,
            "max_torque": 0.2 * mgr if a["max_torque"] is None else a["max_torque"],
            "rate_scale": rate_scale,
        }

    @property
    def action_dim(self) -> int:
        return A._size

    def draw(self, rng):
        # the inclination, azimuth and spin phase
        return (
            rng.uniform(*self.initial_inclination),
            rng.uniform(0, 2 * np.pi),
            rng.uniform(0, 2 * np.pi),
        )

    # ----- the top's geometry on numpy arrays (the formulas above) ------------------------------
    def nodal_frame(self, state: np.ndarray):
        """Inclination θ, axis e3, and the unit vectors ê_θ, ê_φ perpendicular to it (inertial frame),
        of state(s) (..., 7): (...,) and three (..., 3)."""
        state = np.asarray(state, dtype=np.float64)
        q = tuple(state[..., k] for k in (X.qw, X.qx, X.qy, X.qz))
        theta, t1, t2, t3, f1, f2 = nodal_frame_of(*q)
        e_theta = np.stack(np.broadcast_arrays(t1, t2, t3), axis=-1)
        e_phi = np.stack(np.broadcast_arrays(f1, f2, np.zeros_like(f1)), axis=-1)
        return theta, np.stack(symmetry_axis(*q), axis=-1), e_theta, e_phi

    def steady_precession_rate(self, w3, theta) -> np.ndarray:
        """Slow root Φ of ``I1 Φ² cos θ - I3 w3 Φ + M g R = 0`` (I1 → (I1 + I2) / 2 for an asymmetric body)."""
        return slow_precession_rate(
            np.asarray(w3, dtype=np.float64), theta, self.transverse_inertia, self.i3, self.mgR
        )

    # ----- the formulas -------------------------------------------------------------------------
    @staticmethod
    @formula
    def initial_state(d, p, x):
        x[X.qw], x[X.qx], x[X.qy], x[X.qz] = euler_components(d[D.phi], d[D.theta], d[D.psi])
        x[X.w1] = 0.0
        x[X.w2] = 0.0
        x[X.w3] = p[P.spin_rate]

    @staticmethod
    @formula
    def control(x, a, p, u):
        # the torque in the nodal frame of the step's start
        _, t1, t2, t3, f1, f2 = nodal_frame_of(x[X.qw], x[X.qx], x[X.qy], x[X.qz])
        tilt, push = a[A.tilt], a[A.push]
        u[U.tau_x] = p[P.max_torque] * (tilt * t1 + push * f1)
        u[U.tau_y] = p[P.max_torque] * (tilt * t2 + push * f2)
        u[U.tau_z] = p[P.max_torque] * (tilt * t3 + push * 0.0)

    @staticmethod
    @formula
    def advance(x, u, p):
        body._inertial_torque_gravity(
            x, u, p[P.i1], p[P.i2], p[P.i3], p[P.mgR], p[P.dt, 0], int(p[P.substeps, 0])
        )

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        body_rates(x, u, p[P.i1], p[P.i2], p[P.i3], p[P.mgR], 0.0, True, True, False, dx)

    @staticmethod
    @formula
    def project(x, p):
        unit_attitude(x)

    @staticmethod
    @formula
    def numerically_bad(x, p):
        return step_too_coarse(x, p[P.dt] / p[P.substeps])

    @staticmethod
    @formula
    def begin(x, m, p):
        m[M.inclination], m[M.inclination_error], m[M.nodding], m[M.precession_error] = reading(
            x, p
        )

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        m[M.inclination], m[M.inclination_error], m[M.nodding], m[M.precession_error] = reading(
            x, p
        )

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        o0, o1, o2 = m[M.inclination_error], m[M.nodding], m[M.precession_error]
        terms[T.precession] = np.exp(-((o0 * o0 + o1 * o1) + o2 * o2))
        terms[T.action] = -p[P.action_cost] * (a[A.tilt] * a[A.tilt] + a[A.push] * a[A.push])

    @staticmethod
    @formula
    def terminal(x, m, p):
        return m[M.inclination] > p[P.fall_inclination]

    @staticmethod
    @formula
    def invariants(x, p, v):
        v[V.energy], v[V.angular_momentum_z] = top_invariants(x, p)
        v[V.spin] = x[X.w3]  # conserved by a symmetric top

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        # the energy, L_z and w3 are in info as the invariants
        theta = m[M.inclination]
        on_target = np.logical_and(
            np.abs(theta - p[P.target_inclination]) < SUCCESS_INCLINATION,
            np.hypot(m[M.nodding], m[M.precession_error]) < 0.15,
        )
        i[I.inclination] = theta
        i[I.is_success] = np.logical_and(on_target, np.logical_not(terminated))

    @staticmethod
    @formula
    def observe(x, m, p, o):
        o[O.inclination_error], o[O.nodding], o[O.precession_error] = (
            m[M.inclination_error],
            m[M.nodding],
            m[M.precession_error],
        )
        o[O.spin_error] = x[X.w3] / p[P.spin_rate] - 1.0

    #: the picture's frame rate is ``playback_speed / dt``: slow motion, 0.25× (50 fps at dt = 5 ms)
    playback_speed = 0.25

    def render_frame(self, state):
        return draw_top(
            state,
            self.system.com_distance,
            radius=0.025,
            angular_momentum=self.system.angular_momentum(state),
            target_inclination=self.target_inclination,
        )

    def caption_numbers(self, state, memory):
        theta = float(np.degrees(nodal_frame_of(*state[X.qw : X.qz + 1])[0]))
        target = np.degrees(self.target_inclination)
        return [
            f"inclination θ {theta:5.1f}°  target {target:.3g}° ± {np.degrees(SUCCESS_INCLINATION):.2g}°",
            f"spin w3 {state[X.w3]:.0f} rad/s   falls at {np.degrees(self.fall_inclination):.0f}°",
        ]


W = fields(
    "energy", "angular_momentum_z", name="Invariants"
)  # an asymmetric top's: its spin is not conserved


class AsymmetricHeavyTopEnv(HeavyTopEnv):
    """:class:`HeavyTopEnv` with ``I1 ≠ I2`` (what ``HeavyTopEnv(inertia=...)`` becomes for one): the
    same task, whose invariants lack the spin ``w3``."""

    layout = dataclasses.replace(HeavyTopEnv.layout, invariants=W)

    @staticmethod
    @formula
    def invariants(x, p, v):
        v[W.energy], v[W.angular_momentum_z] = top_invariants(x, p)
