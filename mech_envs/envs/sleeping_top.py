"""SleepingTop-v0: raise a tilted heavy top to upright and keep it there after friction has slowed its
spin below the sleeping top's critical speed.

The physics is :class:`mech_envs.systems.rigid_body.RigidBody` (gravity, torque in the inertial
frame, and its spin friction); this module holds the task, written once (:mod:`mech_envs.envs.task`).
The friction acts inside every RK4 substep: it is a term of the rigid body's equations
(:func:`mech_envs.systems.rigid_body_fast.components`), which the reference driver integrates on
numpy columns (the ``rates`` formula) and the compiled one in the body's RK4 kernel (``advance``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs.base import MechEnv
from mech_envs.envs.heavy_top import FALL_INCLINATION, inclination_range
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

A = fields("tau_x", "tau_y", name="Action")  # horizontal, before the projection off the axis
U = fields("tau_x", "tau_y", "tau_z", name="Control")
P = fields(
    "dt",
    "substeps",
    "i1",
    "i3",
    "mgR",
    "spin_rate",
    "spin_friction",
    "max_torque",
    "critical_spin",
    "theta_scale",
    "rate_scale",
    "success_angle",
    "hold_time",
    "fall_inclination",
    "action_cost",
    name="Record",
)
# the latest inclination (the reward, the terminal test and the info read it) and the control steps
# in a row that the top has been within success_angle of upright with its spin below critical
M = fields("inclination", "held_steps", name="Memory")
V = fields("energy", "angular_momentum_z", "spin", name="Invariants")
T = fields("upright", "action", name="Terms")
I = fields("inclination", "held_time", "is_success", name="Info")  # noqa: E741
O = fields("axis_x", "axis_y", "axis_rate_x", "axis_rate_y", "spin", name="Observation")
D = fields("theta", "phi", "psi", name="Draws")


def critical_spin(i1, i3, mgr):
    """The sleeping top's critical spin ``w_c = 2 sqrt(I1 M g R) / I3`` (rad/s), from
    ``I3² w3² = 4 I1 M g R``: the upright top is stable above it, unstable below (Goldstein §5.7)."""
    return 2.0 * np.sqrt(i1 * mgr) / i3


def upright_top_linearisation(i1: float, i3: float, mgr: float, spin: float):
    """``(A, B)`` of the upright heavy top's small tilt, ``x' = A x + B τ``: the state
    ``x = (ξx, ξy, ξx', ξy')`` of the symmetry axis' horizontal components, the horizontal torque
    ``τ = (τx, τy)`` (N·m).  From ``L' = τ + R e3 x (-M g ẑ)`` with ``L ≈ I3 w3 e3 + I1 e3 x e3'``:
    ``I1 ξx'' = M g R ξx - I3 w3 ξy' + τy`` and ``I1 ξy'' = M g R ξy + I3 w3 ξx' - τx`` (in complex
    form ``I1 ξ'' - i I3 w3 ξ' - M g R ξ = τy - i τx``, Goldstein §5.7's sleeping top)."""
    a = np.zeros((4, 4))
    a[0, 2] = a[1, 3] = 1.0
    a[2, 0] = a[3, 1] = mgr / i1
    a[2, 3], a[3, 2] = -i3 * spin / i1, i3 * spin / i1
    b = np.zeros((4, 2))
    b[2, 1], b[3, 0] = 1.0 / i1, -1.0 / i1
    return a, b


@formula(inline=True)
def inclination_of(qw, qx, qy, qz):
    """θ, the angle (rad) of the symmetry axis from the vertical."""
    e1, e2, e3 = symmetry_axis(qw, qx, qy, qz)
    return np.arctan2(np.hypot(e1, e2), e3)


@formula
def held_long_enough(held_steps, p):
    """Whether ``held_steps`` control steps cover ``hold_time`` (to half a step)."""
    return (held_steps + 0.5) * p[P.dt] >= p[P.hold_time]


class SleepingTopEnv(MechEnv):
    r"""Raise a tilted top and keep it upright after friction has slowed its spin below critical.

    ## Description
    HeavyTop-v0's symmetric top (a 100 g disc of radius 2.5 cm, centre of mass R = 2 cm above the
    fixed tip, ``I1 = I2`` and ``I3`` about the tip), with friction at its tip: a viscous torque
    ``-c w3`` about the symmetry axis, ``c = spin_friction``.  Euler's equations then give
    ``I3 w3' = -c w3`` whatever the motion (``I1 = I2``; neither gravity nor the transverse torque
    has a component on the axis), so the spin decays as ``w3(t) = spin_rate · exp(-c t / I3)``.
    Upright, the top "sleeps" while ``I3² w3² > 4 I1 M g R`` (Goldstein §5.7): its small tilt
    ``ξ = e3,x + i e3,y`` obeys ``I1 ξ'' - i I3 w3 ξ' - M g R ξ = 0``, whose roots
    ``s = (i I3 w3 ± sqrt(4 I1 M g R - I3² w3²)) / (2 I1)`` are imaginary above the critical spin
    ``w_c = 2 sqrt(I1 M g R) / I3`` (≈ 66.9 rad/s here) and one of them has a positive real part
    below it.  The defaults start the spin at 150 rad/s with ``I3 / c`` ≈ 2.08 s: it crosses ``w_c``
    at ≈ 1.68 s and ends the 4 s episode at ≈ 22 rad/s, a third of it.  The agent must raise the
    top from its tilt while the spin is fast, where the axis moves along the torque (``L' = τ``
    with ``L ≈ I3 w3 e3``: at right angles to where the torque would tip a top without spin), and
    keep it upright after the crossing, where gravity tips it over unless the torque balances it
    directly as an inverted pendulum's: two regimes, one slowly turning into the other.  Left alone the top precesses at its tilt and falls after the crossing.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: a horizontal torque ``max_torque (a0 x̂ + a1 ŷ)`` (inertial
    frame, N·m), less its component along the symmetry axis ``e3`` (so that no action spins the top
    up or down), held fixed in space over each control step.  The default bound is
    ``0.05 M g R``: without spin it holds the top against gravity only within ``asin(0.05)`` ≈ 2.9°
    of upright, so it cannot lift the top from its tilt (10-30°) directly; spinning fast, the top
    rises under it gyroscopically; a tilt left when the spin runs out cannot be recovered.

    ## Observation Space
    ``Box(-5, 5, (5,), float32)`` (clipped), with ``θ_scale = 0.25`` rad and
    ``rate_scale = sqrt(M g R / I1)`` (rad/s, the inverted pendulum's rate):

    | Num | Observation | Min | Max |
    |-----|-------------|-----|-----|
    | 0-1 | the symmetry axis' horizontal components ``(e3,x, e3,y) / θ_scale`` (``|e3,h| = sin θ``) | -5 | 5 |
    | 2-3 | their rates ``(e3,x', e3,y') / rate_scale`` | -5 | 5 |
    | 4 | the spin ``w3 / w_c`` (1 at the critical speed) | -5 | 5 |

    ## Rewards
    ``r = exp(-(θ / θ_scale)²) - action_cost |action|²``, θ the inclination: 1 upright.

    ## Starting State
    Inclination uniform in ``initial_inclination`` (rad), azimuth and spin phase uniform, angular
    velocity ``spin_rate`` along the symmetry axis only (released at rest: the top will nod).

    ## Episode End
    Terminated when the disc reaches the table (θ > 80°, as HeavyTop-v0) or on numerical trouble;
    truncated after 800 steps (4 s).  ``info["is_success"]``: the top has been within
    ``success_angle`` (3°) of upright with its spin below ``w_c`` for ``hold_time`` (1 s) in a row,
    to half a control step (the count restarts whenever it leaves the cone; upright time above
    ``w_c`` does not count).  ``info["held_time"]``: that time so far.  At the defaults the last
    second lies 1.3 s after the crossing: success at the episode's end is an upright top without
    gyroscopic stiffness.

    ## Arguments
    {arguments}

    ## Classical Controller
    LQR on the upright linearisation, rescheduled with the spin
    (:class:`mech_envs.controllers.SleepingTopLQR`): the gain of ``ξ`` and ``ξ'`` at the current
    ``w3``, saturated.  Over seeds 0-49 it succeeds in all 50 episodes, upright within 3° 0.5-1.3 s
    after the start; zero torque in none (every top falls).  Neither regime's law does it alone:
    the same LQR with its gain frozen at the initial spin raises the top and loses it after the
    crossing (0 of 50), frozen at zero spin (the inverted pendulum's) never raises it (0 of 50),
    and switched off at 1.5 s, every top upright and sleeping, it falls after the crossing at
    1.68 s (0 of 50); at 0.5 of the bound it still succeeds in 50, at 0.35 in 34
    (benchmarks/sleeping_top_regimes.py).

    ## Version History
    * v0: initial version.

    ## References
    Goldstein, Poole & Safko, *Classical Mechanics* (3rd ed.) §5.7 (the heavy symmetric top and the
    sleeping top's condition ``I3² w3² > 4 I1 M g R``); Kibble & Berkshire, *Classical Mechanics*
    (5th ed.) ch. 12, the example "Stability of a vertical top", eq. (12.26) (friction brings the
    spin below the critical value, and the top starts to wobble).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/SleepingTop-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, round(float(env.unwrapped.critical_spin), 1)
    ((5,), (2,), 66.9)
    """

    theta_scale = 0.25
    fall_inclination = FALL_INCLINATION

    arguments = (
        Argument(
            "inertia",
            (5.5625e-5, 3.125e-5),
            "moments about the tip ``(I1, I3)``, ``I1 = I2``, kg·m²",
            vector_of(2),
        ),
        Argument("mass", 0.1, "kg", validation.greater_than_zero),
        Argument("com_distance", 0.02, "tip to centre of mass R, m", validation.greater_than_zero),
        Argument("gravity", 9.81, "m/s²", validation.greater_than_zero),
        Argument("spin_rate", 150.0, "initial spin w3, rad/s", validation.greater_than_zero),
        Argument(
            "spin_friction",
            1.5e-5,
            "c of the friction torque ``-c w3`` about the symmetry axis, N·m·s/rad",
            validation.at_least_zero,
        ),
        Argument(
            "initial_inclination",
            (float(np.radians(10.0)), float(np.radians(30.0))),
            "range of the release inclination, rad",
            inclination_range,
            "(10°, 30°)",
        ),
        Argument(
            "max_torque",
            None,
            "N·m at ``|action| = 1``",
            optional(validation.at_least_zero),
            "0.05 M g R",
        ),
        Argument(
            "success_angle",
            float(np.radians(3.0)),
            "θ (rad) to stay below for ``hold_time``",
            validation.within(0.0, FALL_INCLINATION),
            "3° (0.05236)",
        ),
        Argument(
            "hold_time",
            1.0,
            "s that θ must stay below ``success_angle`` with the spin below critical",
            validation.greater_than_zero,
        ),
        Argument("action_cost", 0.01, "weight of ``|action|²``", validation.at_least_zero),
        *timing(0.005),
    )
    challenge_ranges = challenges.presets(
        mass=challenges.around(0.1, 0.02, 0.05, 0.1),
        com_distance=challenges.around(0.02, 0.02, 0.05, 0.1),
        spin_friction=challenges.around(1.5e-5, 0.05, 0.1, 0.2),
    )
    test_widths = {"mass": 0.2, "spin_friction": 0.3}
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
        i1, i3 = self.inertia
        system = RigidBody(
            (i1, i1, i3),
            mass=self.mass,
            com_distance=self.com_distance,
            gravity=self.gravity,
            torque_frame="inertial",
            spin_friction=self.spin_friction,
        )
        self.start_env(system, render_mode)
        self.set_derived()
        self.observation_space = gym.spaces.Box(-5.0, 5.0, (O._size,), dtype=np.float32)

    @staticmethod
    def derived(a):
        """The record's entries derived from the arguments ``a`` (name -> value), on numbers or on
        arrays of rows (mech_envs.variation)."""
        i1, i3 = np.asarray(a["inertia"], dtype=np.float64).T
        mgr = gravity_torque(a["mass"], a["gravity"], a["com_distance"])
        return {
            "i1": i1,
            "i3": i3,
            "mgR": mgr,
            "max_torque": 0.05 * mgr if a["max_torque"] is None else a["max_torque"],
            "critical_spin": critical_spin(i1, i3, mgr),
            "rate_scale": np.sqrt(mgr / i1),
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

    def spin_at(self, t) -> np.ndarray:
        """``w3(t) = spin_rate · exp(-c t / I3)`` (rad/s): the spin ``t`` seconds into an episode."""
        return self.spin_rate * np.exp(-self.spin_friction * np.asarray(t, dtype=float) / self.i3)

    def crossing_time(self) -> float:
        """When the spin falls to the critical speed (s): ``(I3 / c) ln(spin_rate / w_c)``; 0 for a
        start below it, inf without friction."""
        if self.spin_rate <= self.critical_spin:
            return 0.0
        if self.spin_friction == 0.0:
            return float("inf")
        return float(self.i3 / self.spin_friction * np.log(self.spin_rate / self.critical_spin))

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
        # the horizontal torque less its component along the axis e3
        e1, e2, e3 = symmetry_axis(x[X.qw], x[X.qx], x[X.qy], x[X.qz])
        tx, ty = p[P.max_torque] * a[A.tau_x], p[P.max_torque] * a[A.tau_y]
        along = tx * e1 + ty * e2
        u[U.tau_x] = tx - along * e1
        u[U.tau_y] = ty - along * e2
        u[U.tau_z] = 0.0 - along * e3

    @staticmethod
    @formula
    def advance(x, u, p):
        body._inertial_torque_gravity_friction(
            x,
            u,
            p[P.i1],
            p[P.i1],
            p[P.i3],
            p[P.mgR],
            p[P.spin_friction],
            p[P.dt, 0],
            int(p[P.substeps, 0]),
        )

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        # the heavy top's equations with the friction torque about e3, as the kernel above
        body_rates(
            x, u, p[P.i1], p[P.i1], p[P.i3], p[P.mgR], p[P.spin_friction], True, True, True, dx
        )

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
        m[M.inclination] = inclination_of(x[X.qw], x[X.qx], x[X.qy], x[X.qz])
        m[M.held_steps] = 0.0

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        theta = inclination_of(x[X.qw], x[X.qx], x[X.qy], x[X.qz])
        subcritical = where(np.abs(x[X.w3]) < p[P.critical_spin], 1.0, 0.0)
        m[M.inclination] = theta
        m[M.held_steps] = where(theta < p[P.success_angle], m[M.held_steps] + subcritical, 0.0)

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        tilt = m[M.inclination] / p[P.theta_scale]
        terms[T.upright] = np.exp(-(tilt * tilt))
        terms[T.action] = -p[P.action_cost] * (a[A.tau_x] * a[A.tau_x] + a[A.tau_y] * a[A.tau_y])

    @staticmethod
    @formula
    def terminal(x, m, p):
        return m[M.inclination] > p[P.fall_inclination]

    @staticmethod
    @formula
    def invariants(x, p, v):
        # the frictionless top's: with friction (or torque) their drift is what it took away
        i1, i3 = p[P.i1], p[P.i3]
        v[V.energy] = energy(x[X.qx], x[X.qy], x[X.w1], x[X.w2], x[X.w3], i1, i1, i3, p[P.mgR])
        v[V.angular_momentum_z] = vertical_angular_momentum(
            x[X.qw], x[X.qx], x[X.qy], x[X.qz], x[X.w1], x[X.w2], x[X.w3], i1, i1, i3
        )
        v[V.spin] = x[X.w3]

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.inclination] = m[M.inclination]
        i[I.held_time] = m[M.held_steps] * p[P.dt]
        i[I.is_success] = np.logical_and(
            held_long_enough(m[M.held_steps], p), np.logical_not(terminated)
        )

    @staticmethod
    @formula
    def observe(x, m, p, o):
        e1, e2, _ = symmetry_axis(x[X.qw], x[X.qx], x[X.qy], x[X.qz])
        # e3' = ω x e3 = R (w x ê3) = R (w2, -w1, 0)
        r1, r2, _ = rotate(x[X.qw], x[X.qx], x[X.qy], x[X.qz], x[X.w2], -x[X.w1], 0.0)
        o[O.axis_x] = e1 / p[P.theta_scale]
        o[O.axis_y] = e2 / p[P.theta_scale]
        o[O.axis_rate_x] = r1 / p[P.rate_scale]
        o[O.axis_rate_y] = r2 / p[P.rate_scale]
        o[O.spin] = x[X.w3] / p[P.critical_spin]

    #: the picture's frame rate is ``playback_speed / dt``: slow motion, 0.25× (50 fps at dt = 5 ms)
    playback_speed = 0.25

    def render_frame(self, state):
        return draw_top(
            state,
            self.system.com_distance,
            radius=0.025,
            angular_momentum=self.system.angular_momentum(state),
            target_inclination=self.success_angle,
        )

    def caption_numbers(self, state, memory):
        theta = float(np.degrees(inclination_of(*state[X.qw : X.qz + 1])))
        return [
            f"inclination θ {theta:5.1f}°  upright within {np.degrees(self.success_angle):.2g}°",
            f"spin w3 {state[X.w3]:.0f} rad/s   critical {self.critical_spin:.0f} rad/s",
        ]
