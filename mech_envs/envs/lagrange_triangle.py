"""LagrangeTriangle-v0: hold three equal masses in Lagrange's rotating equilateral triangle.

The physics is :mod:`mech_envs.systems.gravitation` (``NBody``, three massive bodies; Lagrange's
solution and its linearisation: :func:`~mech_envs.systems.gravitation.lagrange_triangle`,
:func:`~mech_envs.systems.gravitation.triangle_linearisation`); this module holds the task, written
once (:mod:`mech_envs.envs.task`), on the shared thrust pieces of
:mod:`mech_envs.envs.gravitation_common`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs.gravitation_common import V_ANY_MASSES as V
from mech_envs.envs.gravitation_common import ThrustTask, U, X, three_body_rates
from mech_envs.envs.task import Argument, TaskLayout, fields, pack_record, timing
from mech_envs.formula import all_finite, formula, put3, where
from mech_envs.render.canvas import Canvas
from mech_envs.render.gravitation import CRAFT, GUIDE, PLANET, TARGET, TRAIL, circle_points
from mech_envs.render.text import draw_legend
from mech_envs.systems import gravitation_fast as kernels
from mech_envs.systems.gravitation import NBody, lagrange_triangle
from mech_envs.systems.gravitation_formulas import (
    kinetic_energy,
    momenta,
    potential_energy,
    too_coarse,
)

TAU = 2.0 * np.pi
#: the reference vertices' record entries (body i's ``c_i`` about the centre of mass)
VERTICES = tuple(f"c{i}{axis}" for i in (1, 2, 3) for axis in "xy")
P = fields(
    "dt",
    "substeps",
    "max_thrust",
    "m1",
    "m2",
    "m3",
    "total_mass",
    "gravitational_constant",
    "gm1",
    "gm2",
    "gm3",
    "side",
    "angular_rate",
    *VERTICES,
    "position_noise",
    "velocity_noise",
    "tolerance",
    "breakup",
    "hold_time",
    "shape_weight",
    "thrust_weight",
    name="Record",
)
#: the offsets of the bodies from their vertices in the frame of best fit (positions, then velocities)
OFFSETS = tuple(f"d{kind}{i}{axis}" for kind in "qw" for i in (1, 2, 3) for axis in "xy")
# the task's reading of the latest state (the reward, terminal, info and observe formulas read it
# rather than computing it again), the time held within tolerance and the Δv spent
M = fields(
    *OFFSETS,
    "side12",
    "side23",
    "side31",
    "rate_error",
    "error",
    "held_time",
    "delta_v",
    name="Memory",
)
A = fields(("thrust", 2), name="Action")
T = fields("alive", "shape", "thrust", name="Terms")
I = fields(  # noqa: E741
    "side_error", "rate_error", "error", "held_time", "delta_v", "broken", "is_success", name="Info"
)
O = fields(
    ("position_offsets", 6),
    ("velocity_offsets", 6),
    ("side_errors", 3),
    "rate_error",
    name="Observation",
)
D = fields(
    "phase", ("position_noise", 6), ("velocity_noise", 6), name="Draws"
)  # uniforms in [0, 1)

DEFAULT_MASSES = (1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0)


def check_masses(name, value):
    """Three masses, each finite and > 0, as a tuple of floats."""
    system = NBody(value)
    if system.n_bodies != 3 or not np.all(system.masses > 0):
        raise ValueError(f"{name} must be three masses (m1, m2, m3), each > 0, got {value!r}")
    return tuple(float(m) for m in system.masses)


@formula(inline=True)
def noise(u, size):
    """A uniform draw ``u`` in [0, 1) as a uniform offset in [-size, size) (as ``rng.uniform`` computes it)."""
    return -size + (size - -size) * u


@formula(inline=True)
def centre_of_mass(x, p):
    """The bodies' centre of mass and its velocity in the plane: ``(X, Y, VX, VY)``."""
    m1, m2, m3, total = p[P.m1], p[P.m2], p[P.m3], p[P.total_mass]
    return (
        ((m1 * x[X.x1] + m2 * x[X.x2]) + m3 * x[X.x3]) / total,
        ((m1 * x[X.y1] + m2 * x[X.y2]) + m3 * x[X.y3]) / total,
        ((m1 * x[X.vx1] + m2 * x[X.vx2]) + m3 * x[X.vx3]) / total,
        ((m1 * x[X.vy1] + m2 * x[X.vy2]) + m3 * x[X.vy3]) / total,
    )


@formula(inline=True)
def best_fit(x, p):
    """The frame of best mass-weighted fit of the state to the reference triangle (Eckart's
    conditions): its origin the centre of mass, its angle ``θ`` the one maximising
    ``Σ m_i c_i · R(-θ) ρ_i`` (``ρ_i`` about the centre of mass), i.e. ``tan θ = Σ m_i c_i x ρ_i /
    Σ m_i c_i · ρ_i``.  Returns ``(cos θ, sin θ, X, Y, VX, VY)``."""
    cx, cy, cvx, cvy = centre_of_mass(x, p)
    s = (
        p[P.m1] * (p[P.c1x] * (x[X.y1] - cy) - p[P.c1y] * (x[X.x1] - cx))
        + p[P.m2] * (p[P.c2x] * (x[X.y2] - cy) - p[P.c2y] * (x[X.x2] - cx))
    ) + p[P.m3] * (p[P.c3x] * (x[X.y3] - cy) - p[P.c3y] * (x[X.x3] - cx))
    c = (
        p[P.m1] * (p[P.c1x] * (x[X.x1] - cx) + p[P.c1y] * (x[X.y1] - cy))
        + p[P.m2] * (p[P.c2x] * (x[X.x2] - cx) + p[P.c2y] * (x[X.y2] - cy))
    ) + p[P.m3] * (p[P.c3x] * (x[X.x3] - cx) + p[P.c3y] * (x[X.y3] - cy))
    size = np.sqrt(s * s + c * c)
    return c / size, s / size, cx, cy, cvx, cvy


@formula
def body_offsets(x, y, vx, vy, cx, cy, cvx, cvy, ct, st, rate, vertex_x, vertex_y):
    """A body's offset from its vertex ``(vertex_x, vertex_y)`` in the frame of best fit (origin
    ``(cx, cy)`` moving at ``(cvx, cvy)``, angle ``θ``, rotating at the nominal ``rate``): the position
    ``q - c`` with ``q = R(-θ) ρ``, and the co-rotating velocity ``R(-θ) (v - V) - Ω ẑ x q``."""
    rx, ry = x - cx, y - cy
    qx, qy = ct * rx + st * ry, ct * ry - st * rx
    ux, uy = vx - cvx, vy - cvy
    return (
        qx - vertex_x,
        qy - vertex_y,
        (ct * ux + st * uy) + rate * qy,
        (ct * uy - st * ux) - rate * qx,
    )


@formula
def side_length(x1, y1, x2, y2):
    dx, dy = x2 - x1, y2 - y1
    return np.sqrt(dx * dx + dy * dy)


@formula
def moments(x, y, vx, vy, cx, cy, cvx, cvy, mass):
    """A body's angular momentum ``m ρ x u`` and moment of inertia ``m |ρ|²`` about the centre of mass
    ``(cx, cy)`` moving at ``(cvx, cvy)`` (in-plane)."""
    rx, ry, ux, uy = x - cx, y - cy, vx - cvx, vy - cvy
    return mass * (rx * uy - ry * ux), mass * (rx * rx + ry * ry)


@formula(inline=True)
def reading(x, m, p):
    """The task's reading of a state into the memory: the bodies' offsets in the frame of best fit,
    the relative side errors ``s_ij / a - 1``, the rate error ``ω / Ω - 1`` with ``ω = L / I`` (the
    angular momentum about the centre of mass over the moment of inertia about it) and the largest
    of their sizes (``error``)."""
    ct, st, cx, cy, cvx, cvy = best_fit(x, p)
    rate = p[P.angular_rate]
    m[M.dq1x], m[M.dq1y], m[M.dw1x], m[M.dw1y] = body_offsets(
        x[X.x1], x[X.y1], x[X.vx1], x[X.vy1], cx, cy, cvx, cvy, ct, st, rate, p[P.c1x], p[P.c1y]
    )
    m[M.dq2x], m[M.dq2y], m[M.dw2x], m[M.dw2y] = body_offsets(
        x[X.x2], x[X.y2], x[X.vx2], x[X.vy2], cx, cy, cvx, cvy, ct, st, rate, p[P.c2x], p[P.c2y]
    )
    m[M.dq3x], m[M.dq3y], m[M.dw3x], m[M.dw3y] = body_offsets(
        x[X.x3], x[X.y3], x[X.vx3], x[X.vy3], cx, cy, cvx, cvy, ct, st, rate, p[P.c3x], p[P.c3y]
    )
    a = p[P.side]
    m[M.side12] = side_length(x[X.x1], x[X.y1], x[X.x2], x[X.y2]) / a - 1.0
    m[M.side23] = side_length(x[X.x2], x[X.y2], x[X.x3], x[X.y3]) / a - 1.0
    m[M.side31] = side_length(x[X.x3], x[X.y3], x[X.x1], x[X.y1]) / a - 1.0
    l1, i1 = moments(x[X.x1], x[X.y1], x[X.vx1], x[X.vy1], cx, cy, cvx, cvy, p[P.m1])
    l2, i2 = moments(x[X.x2], x[X.y2], x[X.vx2], x[X.vy2], cx, cy, cvx, cvy, p[P.m2])
    l3, i3 = moments(x[X.x3], x[X.y3], x[X.vx3], x[X.vy3], cx, cy, cvx, cvy, p[P.m3])
    m[M.rate_error] = ((l1 + l2) + l3) / ((i1 + i2) + i3) / rate - 1.0
    m[M.error] = np.maximum(
        np.maximum(np.abs(m[M.side12]), np.abs(m[M.side23])),
        np.maximum(np.abs(m[M.side31]), np.abs(m[M.rate_error])),
    )


@formula(inline=True)
def capped_thrust(a):
    """The action with its norm capped at 1, and the fraction ``|thrust| / max_thrust = min(|action|, 1)``."""
    ax, ay = a[A.thrust], a[A.thrust + 1]
    size = np.sqrt(ax * ax + ay * ay)
    scale = np.maximum(size, 1.0)
    return ax / scale, ay / scale, np.minimum(size, 1.0)


class LagrangeTriangleEnv(ThrustTask):
    r"""Hold three equal masses in Lagrange's rotating equilateral triangle, which they cannot keep alone.

    ## Description
    The general three-body problem: three massive bodies under their mutual Newtonian gravitation,

        r_i'' = -G Σ_{j≠i} m_j (r_i - r_j) / |r_i - r_j|³   (+ thrust a on body 3),

    integrated in the inertial frame (``NBody``: every body feels every other).  Lagrange (1772)
    found that any three masses at the corners of an equilateral triangle of side ``a`` rotate
    rigidly about their centre of mass at ``Ω = sqrt(G M / a³)`` (M the total mass): a relative
    equilibrium, as two bodies on a circular orbit are — but where the two bodies' circle is stable
    (a perturbed circle is a nearby ellipse), the three bodies' triangle need not be.  Routh (1875)
    showed it is linearly stable only when ``27 (m1 m2 + m2 m3 + m3 m1) < (m1 + m2 + m3)²`` (a
    dominant mass: the Sun, Jupiter and a Trojan); for equal masses the left side is 9 times the
    right, and the co-rotating linearisation has the eigenvalues ``λ = Ω (±1/√2 ± i)`` (the roots of
    Routh's quartic ``λ⁴ + Ω² λ² + (27/4) β Ω⁴ = 0``, ``β = Σ m_i m_j / M²``): a perturbation grows
    ×e every ``√2 / Ω`` = 1.41 time units while it turns once per orbit.  Uncontrolled, from this
    task's start (10⁻³ of the side), the triangle breaks up (an error above ``breakup`` = 0.25)
    after 7.2-11.2 time units on seeds 0-49, one to two orbits (tests/test_lagrange_triangle.py).
    Body 3 carries a small thruster that must hold the triangle for the whole episode.

    Units: G = 1, the side a = 1 and the total mass 1 (``masses = (1/3, 1/3, 1/3)``), so Ω = 1 and
    one orbit takes 2π; thrust in units of ``G M / a²`` (= Ω² a).  The motion is planar (the
    equilateral solution is): the bodies start in the xy plane with velocities in it and the
    thrust lies in it, so z stays exactly 0.  The task reads the state in the frame of best fit
    (Eckart's conditions, as molecular physics separates rotation from vibration): origin at the
    centre of mass, rotated by the angle θ that best aligns the bodies, mass-weighted, with the
    reference triangle (``tan θ = Σ m_i c_i x ρ_i / Σ m_i c_i · ρ_i``, ``c_i`` the reference
    vertices, ``ρ_i`` the positions about the centre of mass), velocities co-rotating at the nominal
    Ω.  The centre of mass's drift (thrust on one body moves it) and the triangle's phase are thus
    not the task's; its shape and its rate of rotation are.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: the thrust acceleration on body 3 along the axes of the frame of
    best fit (x along body 1 → body 2 of the reference triangle), ``a = max_thrust · â · min(|action|,
    1)``, in units of ``G M / a²``.  The default bound 0.01 is 1.7 % of the gravitational pull on a
    body of the equal-mass triangle (``√3 G m / a²``).

    ## Observation Space
    ``Box(-10, 10, (16,), float32)`` (clipped), in units of ``tolerance`` (1 = at the success bound):

    | Num | Observation | Unit |
    |-----|-------------|------|
    | 0-5 | bodies 1, 2, 3 (x, y) offsets from their reference vertices in the frame of best fit | tolerance · a |
    | 6-11 | their co-rotating velocities ``R(-θ)(v_i - V) - Ω ẑ x q_i`` | tolerance · a Ω |
    | 12-14 | relative side errors ``s_12 / a - 1``, ``s_23 / a - 1``, ``s_31 / a - 1`` | tolerance |
    | 15 | relative rate error ``ω / Ω - 1``, ``ω = L / I`` about the centre of mass | tolerance |

    ## Rewards
    CartPole-shaped, positive while the triangle holds: ``r = 1 - shape_weight · min(error / breakup,
    1) - thrust_weight · |a| / max_thrust`` (terms ``alive``, ``shape``, ``thrust``), with ``error``
    (``info["error"]``) the largest of the three relative side errors and the rate error; at least
    0.25 with the defaults, and the episode ends when the triangle breaks up.

    ## Starting State
    Lagrange's solution of side ``a`` (``side``), centre of mass at rest at the origin, at a uniformly
    random phase in [0, 2π), plus uniform random offsets of each body's co-rotating position in
    ``±position_noise · a`` and velocity in ``±velocity_noise · a Ω`` per in-plane axis (10⁻³ each;
    ``position_noise = velocity_noise = 0`` is the exact solution).

    ## Episode End
    Terminated when the triangle breaks up (``error > breakup``, ``info["broken"]``) or on numerical
    trouble (a non-finite state, or an RK4 substep spanning more than a radian of the circular-orbit
    angle at the closest pair's separation).  ``gym.make`` truncates after 200 steps of 0.2 (40 time
    units, 6.4 orbits: 3.3 times the longest uncontrolled break-up above).
    ``info["held_time"]``: the time since the error last exceeded ``tolerance`` (0.01);
    ``info["is_success"]``: ``held_time >= hold_time`` (20), i.e. at the episode's end the triangle
    has been held within 1 % in every side and in its rate of rotation over the final half of the
    horizon.  ``info["delta_v"]``: the Δv spent (units of ``a Ω``).

    ``info`` carries the energy, linear and angular momentum of the three bodies and their drifts
    since reset: conserved without thrust (energy drift 5·10⁻¹⁰ over the first orbit at the
    default step), changed by it.

    ## Arguments
    {arguments}

    ## Classical Controller
    :class:`~mech_envs.controllers.TriangleLQR`: an LQR on the co-rotating linearisation
    (:func:`~mech_envs.systems.gravitation.triangle_linearisation`), reduced to what the observation
    holds (the shape and the rate, :func:`~mech_envs.systems.gravitation.triangle_reduction`: 7 of
    the 12 planar dimensions, controllable from body 3 alone), weights of one tolerance per offset
    and a gentle thrust weight (a stiff gain saturates the thrust and loses the triangle); its
    thrust is scaled back to the bound where it exceeds it.  It holds the default task on seeds
    0-49 50 times of 50, with Δv 0.002-0.021 a Ω an episode.

    ## Version History
    * v0: initial version.

    ## References
    J.-L. Lagrange, *Essai sur le problème des trois corps* (1772); E. J. Routh, "On Laplace's
    three particles, with a supplement on the stability of steady motion", *Proc. London Math.
    Soc.* 6 (1875) 86-97; Danby, *Fundamentals of Celestial Mechanics* §8.5; Szebehely, *Theory of
    Orbits* (1967) §1.9 and §5.5 (the restricted limit, L4); C. Eckart, *Phys. Rev.* 47 (1935) 552
    (the frame of best fit).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/LagrangeTriangle-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, info["error"] < 0.01
    ((16,), (2,), True)
    """

    arguments = (
        Argument(
            "masses",
            DEFAULT_MASSES,
            "m1, m2, m3 (units of the total mass of the default)",
            check_masses,
            "(1/3, 1/3, 1/3)",
        ),
        Argument("gravitational_constant", 1.0, "G in these units", validation.greater_than_zero),
        Argument("side", 1.0, "the triangle's side a (length unit)", validation.greater_than_zero),
        Argument(
            "max_thrust",
            0.01,
            "thrust acceleration on body 3 at ``|action| >= 1``, G M / a²",
            validation.at_least_zero,
        ),
        Argument(
            "position_noise",
            1e-3,
            "initial offset range per body and axis, fraction of a",
            validation.within(0.0, 0.1),
        ),
        Argument(
            "velocity_noise",
            1e-3,
            "initial velocity offset range per body and axis, fraction of a Ω",
            validation.within(0.0, 0.1),
        ),
        Argument(
            "tolerance",
            0.01,
            "success bound of the relative side and rate errors",
            validation.within(1e-6, 0.2),
        ),
        Argument(
            "breakup",
            0.25,
            "relative error at which the triangle counts as broken (ends the episode)",
            validation.within(1e-3, 0.9),
        ),
        Argument(
            "hold_time",
            20.0,
            "time within tolerance that counts as success (the final half of the 40 of gym.make)",
            validation.greater_than_zero,
        ),
        Argument(
            "shape_weight", 0.5, "reward per unit of error / breakup", validation.within(0.0, 0.5)
        ),
        Argument(
            "thrust_weight", 0.25, "reward per unit thrust fraction", validation.within(0.0, 0.25)
        ),
        *timing(0.2, "control period, time units of 1/Ω at the defaults (1/31 of an orbit)"),
    )
    challenge_ranges = challenges.presets(
        max_thrust=challenges.around(0.01, 0.05, 0.1, 0.2),
        masses=challenges.around(DEFAULT_MASSES, 0.02, 0.05, 0.1),
    )
    test_widths = {"max_thrust": 0.3}
    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        draws=D,
        booleans=("broken", "is_success"),
    )
    #: the caption's time unit, 1 / Ω (the picture's font has no Ω): an orbit is 2π of them
    time_unit = "× 1/rate"
    #: the picture's frame rate is ``playback_speed / dt``: 2 time units a second (10 fps at 0.2)
    playback_speed = 2.0

    def setup(self, render_mode):
        # a derived entry that overflows is refused by set_derived, a scale that over- or
        # underflows below
        with np.errstate(all="ignore"):
            self.set_derived()
            rate, side = self.angular_rate, self.side
            scales = np.array(
                [rate, 1.0 / rate, side * rate, side * rate * rate, self.tolerance * side * rate]
            )
        if not np.all(np.isfinite(scales) & (scales > 0)):
            raise ValueError(
                f"masses {self.masses!r}, gravitational_constant {self.gravitational_constant!r} "
                f"and side {self.side!r} give no finite scales (Ω = sqrt(G M / a³) = {rate!r}, "
                "a Ω, a Ω²): choose values nearer 1"
            )
        self.start_env(NBody(self.masses, self.gravitational_constant), render_mode)
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (O._size,), dtype=np.float32)

    @property
    def action_dim(self) -> int:
        return A._size

    @staticmethod
    def derived(a):
        """The record's entries derived from the arguments ``a`` (name -> value, or arrays of rows'
        values: mech_envs.variation): G m_i, the total mass, the reference vertices about the centre
        of mass and the angular rate (:func:`~mech_envs.systems.gravitation.lagrange_triangle`, on
        arrays)."""
        masses = np.asarray(a["masses"], dtype=np.float64)
        g, side = a["gravitational_constant"], a["side"]
        vertices, rate = lagrange_triangle(masses, g, side)
        m = masses.T
        out = {
            "m1": m[0],
            "m2": m[1],
            "m3": m[2],
            "total_mass": m[0] + m[1] + m[2],
            "gm1": g * m[0],
            "gm2": g * m[1],
            "gm3": g * m[2],
            "angular_rate": rate,
        }
        for k, name in enumerate(VERTICES):
            out[name] = vertices[..., k // 2, k % 2]
        return out

    def draw(self, rng):
        # one call for the thirteen uniform draws: the phase, the position noise, the velocity noise
        return rng.random(13)

    def reading(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """The task's reading of state(s) (..., 18): the memory's offsets, side and rate errors and
        ``error`` by name (:func:`reading` on arrays)."""
        x = np.moveaxis(np.asarray(state, dtype=np.float64), -1, 0)
        m = np.zeros((M._size,) + x.shape[1:])
        reading(x, m, pack_record(self))
        return {name: m[getattr(M, name)] for name in M._fields[: M.held_time]}

    def vertices(self) -> np.ndarray:
        """The reference vertices ``c_i`` (3, 2) about the centre of mass."""
        return np.array([getattr(self, name) for name in VERTICES]).reshape(3, 2)

    # ----- the formulas ---------------------------------------------------------------------------
    @staticmethod
    @formula
    def control(x, a, p, u):
        bx, by, _ = capped_thrust(a)
        ct, st, _, _, _, _ = best_fit(x, p)
        thrust = p[P.max_thrust]
        put3(u, U.thrust_x, thrust * (ct * bx - st * by), thrust * (st * bx + ct * by), 0.0 * bx)

    @staticmethod
    @formula
    def advance(x, u, p):
        kernels.three_body_columns(
            x, u, p[P.gm1], p[P.gm2], p[P.gm3], p[P.dt, 0], int(p[P.substeps, 0])
        )

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        three_body_rates(x, u, p[P.gm1], p[P.gm2], p[P.gm3], dx)

    @staticmethod
    @formula
    def numerically_bad(x, p):
        """Non-finite, or an RK4 substep spanning more than a radian of the circular-orbit angle
        ``sqrt(G M / d³)`` at the closest pair's separation ``d`` (a close encounter: raise ``substeps``)."""
        ok = all_finite(x)
        closest = np.minimum(
            np.minimum(
                side_length(x[X.x1], x[X.y1], x[X.x2], x[X.y2]),
                side_length(x[X.x2], x[X.y2], x[X.x3], x[X.y3]),
            ),
            side_length(x[X.x3], x[X.y3], x[X.x1], x[X.y1]),
        )
        gm = p[P.gravitational_constant] * p[P.total_mass]
        closest = where(ok, closest, 1.0)
        coarse = too_coarse(closest, gm, p[P.dt] / p[P.substeps], 1.0)
        return np.logical_or(np.logical_not(ok), coarse)

    @staticmethod
    @formula
    def begin(x, m, p):
        reading(x, m, p)
        m[M.held_time] = 0.0
        m[M.delta_v] = 0.0

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        _, _, fraction = capped_thrust(a)
        m[M.delta_v] = m[M.delta_v] + p[P.max_thrust] * fraction * p[P.dt]
        reading(x, m, p)
        m[M.held_time] = where(m[M.error] <= p[P.tolerance], m[M.held_time] + p[P.dt], 0.0)

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        _, _, fraction = capped_thrust(a)
        terms[T.alive] = 1.0 + 0.0 * fraction
        terms[T.shape] = -p[P.shape_weight] * np.minimum(m[M.error] / p[P.breakup], 1.0)
        terms[T.thrust] = -p[P.thrust_weight] * fraction

    @staticmethod
    @formula
    def terminal(x, m, p):
        return m[M.error] > p[P.breakup]

    @staticmethod
    @formula
    def invariants(x, p, v):
        masses = (p[P.m1], p[P.m2], p[P.m3])
        v[V.energy] = kinetic_energy(x, masses) + potential_energy(
            x, masses, p[P.gravitational_constant]
        )
        px, py, pz, lx, ly, lz = momenta(x, masses)
        put3(v, V.linear_momentum, px, py, pz)
        put3(v, V.angular_momentum, lx, ly, lz)

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.side_error] = np.maximum(
            np.maximum(np.abs(m[M.side12]), np.abs(m[M.side23])), np.abs(m[M.side31])
        )
        i[I.rate_error] = np.abs(m[M.rate_error])
        i[I.error], i[I.held_time], i[I.delta_v] = m[M.error], m[M.held_time], m[M.delta_v]
        i[I.broken] = m[M.error] > p[P.breakup]
        i[I.is_success] = np.logical_and(
            m[M.held_time] >= p[P.hold_time] - 1e-9 * p[P.dt], np.logical_not(terminated)
        )

    @staticmethod
    @formula
    def observe(x, m, p, o):
        scale = p[P.tolerance] * p[P.side]
        for k in range(6):
            o[O.position_offsets + k] = m[M.dq1x + k] / scale
            o[O.velocity_offsets + k] = m[M.dw1x + k] / (scale * p[P.angular_rate])
        tolerance = p[P.tolerance]
        o[O.side_errors] = m[M.side12] / tolerance
        o[O.side_errors + 1] = m[M.side23] / tolerance
        o[O.side_errors + 2] = m[M.side31] / tolerance
        o[O.rate_error] = m[M.rate_error] / tolerance

    @staticmethod
    @formula
    def initial_state(d, p, x):
        # Lagrange's solution at a uniform phase, each body's co-rotating position and velocity offset
        phase = 0.0 + (TAU - 0.0) * d[D.phase]
        c, s = np.cos(phase), np.sin(phase)
        rate, side = p[P.angular_rate], p[P.side]
        r, w = p[P.position_noise] * side, p[P.velocity_noise] * side * rate
        for body in range(3):
            vertex_x, vertex_y = p[P.c1x + 2 * body], p[P.c1y + 2 * body]
            qx = vertex_x + noise(d[D.position_noise + 2 * body], r)
            qy = vertex_y + noise(d[D.position_noise + 2 * body + 1], r)
            ux = noise(d[D.velocity_noise + 2 * body], w) - rate * qy
            uy = noise(d[D.velocity_noise + 2 * body + 1], w) + rate * qx
            put3(x, 3 * body, c * qx - s * qy, s * qx + c * qy, 0.0 * qx)
            put3(x, 9 + 3 * body, c * ux - s * uy, s * ux + c * uy, 0.0 * qx)

    # ----- the picture ----------------------------------------------------------------------------
    def trail_point(self, state):
        state = np.asarray(state)
        return self.system.positions(state)[..., :2].reshape(state.shape[:-1] + (6,))

    def render_frame(self, state):
        """Two panels: the three bodies in the inertial frame with their trails and the triangle
        between them; and the frame of best fit with each body's offset from its vertex magnified
        so that the tolerance (green circles) is a fifth of the side (beyond 0.45 of the side, drawn
        at 0.45 in its direction)."""
        size = 400
        reach = 1.6 * float(np.max(np.linalg.norm(self.vertices(), axis=1)))
        whole = Canvas(size, size, extent=reach)
        whole.polyline(circle_points(np.zeros(2), reach / 1.6, 120), GUIDE, 1.0)
        trail = self.trail()
        positions = self.system.positions(np.asarray(state))[:, :2]
        colours = (PLANET, (150, 150, 150), CRAFT)
        if len(trail) > 1:
            for body in range(3):
                whole.polyline(trail[:, 2 * body : 2 * body + 2], TRAIL, 1.5)
        whole.polyline(np.concatenate([positions, positions[:1]]), GUIDE, 1.5)
        for body in range(3):
            whole.disc(positions[body], 7, colours[body])
        draw_legend(
            whole.image,
            [
                (PLANET, "body 1"),
                ((150, 150, 150), "body 2"),
                (CRAFT, "body 3 (thruster)"),
                (TRAIL, "trails (inertial frame)"),
            ],
        )
        vertices = self.vertices()
        zoom = Canvas(size, size, extent=reach / 1.6 + 0.6 * self.side)
        zoom.polyline(np.concatenate([vertices, vertices[:1]]), GUIDE, 1.5)
        magnification = 0.2 / self.tolerance
        reading = self.reading(np.asarray(state))
        for body in range(3):
            zoom.polyline(
                circle_points(vertices[body], 0.2 * self.side), TARGET, 1.5
            )  # the tolerance, magnified
            shown = magnification * np.array(
                [float(reading[f"dq{body + 1}x"]), float(reading[f"dq{body + 1}y"])]
            )
            length = float(np.linalg.norm(shown))
            if length > 0.45 * self.side:  # a broken triangle: the direction, at the panel's reach
                shown *= 0.45 * self.side / length
            zoom.line(vertices[body], vertices[body] + shown, colours[body], 1.5)
            zoom.disc(vertices[body] + shown, 6, colours[body])
        draw_legend(
            zoom.image,
            [
                (GUIDE, "frame of best fit (co-rotating)"),
                (TARGET, f"offsets x {magnification:g}: {self.tolerance:g} of a"),
            ],
        )
        image = np.concatenate([whole.image, zoom.image], axis=1)
        image[:, size - 1 : size + 1] = 120  # a divider
        return image

    def caption_numbers(self, state, memory):
        reading = self.reading(np.asarray(state))
        lines = [
            f"error {float(reading['error']):.2e}  (success within {self.tolerance:g}, "
            f"breaks above {self.breakup:g})"
        ]
        if "held_time" in memory:
            lines.append(
                f"held {float(memory['held_time']):.1f} of {self.hold_time:g}  "
                f"Δv used {float(memory['delta_v']):.4f} (a × rate)"
            )
        return lines
