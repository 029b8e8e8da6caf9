"""LyapunovOrbit-v0: enter and hold a planar Lyapunov orbit about the Earth-Moon L1 point with low thrust.

The physics is :mod:`mech_envs.systems.gravitation` (``NBody``, as ThreeBodyStationKeeping-v0 flies
it); the reference orbit is :mod:`mech_envs.systems.lyapunov` (differential correction); this module
holds the task, written once (:mod:`mech_envs.envs.task`), on the Earth-Moon pieces of
:mod:`mech_envs.envs.gravitation_common`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs import gravitation_common as common
from mech_envs.envs.gravitation_common import (
    EARTH_MOON_KM_S,
    EARTH_MOON_RECORD,
    TAU,
    EarthMoonTask,
    V,
    X,
    frame,
)
from mech_envs.envs.task import Argument, TaskLayout, fields, timing
from mech_envs.fast import numba
from mech_envs.formula import clip, formula, norm3, put3, where
from mech_envs.render.gravitation import draw_periodic_orbit
from mech_envs.systems.gravitation_formulas import inertial_coordinates
from mech_envs.systems.lyapunov import lyapunov_orbit

#: the reference orbit's table: this many states equally spaced in time over a period, joined by
#: cubic Hermite arcs (positions and velocities at both ends)
SAMPLES = 64
#: the observation's scale of the craft's position about L1 (separation units: 38,440 km) and of its
#: velocity (n · separation: 102 m/s)
FRAME_SCALE = 0.1
KM_PER_SEPARATION = 384_400.0

P = fields(
    *EARTH_MOON_RECORD,
    "tolerance",
    "max_distance",
    "fuel_weight",
    "position_noise",
    "velocity_noise",
    "hold_time",
    "sample_time",
    "velocity_unit_m_s",
    ("orbit_x", SAMPLES),
    ("orbit_y", SAMPLES),
    ("orbit_vx", SAMPLES),
    ("orbit_vy", SAMPLES),
    name="Record",
)
# the episode's Δv, the time held within tolerance so far, and the task's reading of the current state
# (reading): the nearest point of the orbit and the craft's offsets from it and from L1
M = fields(
    "delta_v",
    "distance",
    "collided",
    "held_time",
    "phase",
    "dx",
    "dy",
    "dz",
    "dvx",
    "dvy",
    "dvz",
    "sx",
    "sy",
    "sz",
    "svx",
    "svy",
    "svz",
    name="Memory",
)
T = fields("near", "on_orbit", "fuel", name="Terms")
I = fields(  # noqa: E741
    "distance_to_orbit",
    "orbit_phase",
    "held_time",
    "delta_v",
    "collided",
    "is_success",
    name="Info",
)
O = fields(
    ("offset", 3),
    ("offset_velocity", 3),
    ("phase", 2),
    ("position", 3),
    ("velocity", 3),
    name="Observation",
)
D = fields(
    "phase", "orbit_phase", ("position_noise", 2), ("velocity_noise", 2), name="Draws"
)  # uniform draws in [0, 1)


@formula
def hermite(ax, ay, avx, avy, bx, by, bvx, bvy, h, t):
    """The cubic Hermite arc between two states of the orbit ``h`` apart in time, at ``t`` in [0, 1]:
    its position and velocity."""
    t2 = t * t
    t3 = t2 * t
    h00, h10, h01, h11 = 2.0 * t3 - 3.0 * t2 + 1.0, t3 - 2.0 * t2 + t, 3.0 * t2 - 2.0 * t3, t3 - t2
    d00, d10, d01, d11 = (
        6.0 * (t2 - t),
        3.0 * t2 - 4.0 * t + 1.0,
        6.0 * (t - t2),
        3.0 * t2 - 2.0 * t,
    )
    return (
        h00 * ax + h10 * h * avx + h01 * bx + h11 * h * bvx,
        h00 * ay + h10 * h * avy + h01 * by + h11 * h * bvy,
        (d00 * ax + d01 * bx) / h + d10 * avx + d11 * bvx,
        (d00 * ay + d01 * by) / h + d10 * avy + d11 * bvy,
    )


def take(record, offset, index):
    """``record[offset + index]`` for an index that varies per row (a float holding an integer): on
    columns a gather of each row's own slot, on one row's scalars the slot itself."""
    slots = offset + np.asarray(index).astype(np.intp)
    return record[slots, np.arange(record.shape[1]) if record.shape[1] > 1 else 0]


if numba is not None:

    @numba.extending.overload(take, jit_options={"error_model": "numpy"})
    def _take(record, offset, index):
        def one(record, offset, index):
            return record[offset + int(index)]

        return one


@formula
def arc(p, k, t):
    """The Hermite arc of the table's segment ``k`` (sample k to k + 1) at fraction ``t``."""
    j = where(k < SAMPLES - 1, k + 1.0, 0.0)
    return hermite(
        take(p, P.orbit_x, k),
        take(p, P.orbit_y, k),
        take(p, P.orbit_vx, k),
        take(p, P.orbit_vy, k),
        take(p, P.orbit_x, j),
        take(p, P.orbit_y, j),
        take(p, P.orbit_vx, j),
        take(p, P.orbit_vy, j),
        p[P.sample_time],
        t,
    )


def trips(count):
    """The trip count of a loop that varies per row: on columns the largest (every row runs that
    many and keeps its own result by :func:`~mech_envs.formula.where`), on one row's scalars its own
    (a loop that most rows skip costs them nothing)."""
    return int(np.max(count, initial=0))


if numba is not None:

    @numba.extending.overload(trips, jit_options={"error_model": "numpy"})
    def _trips(count):
        def one(count):
            return int(count)

        return one


@formula
def wrapped(k):
    """A segment's number ``k`` (an integer in a float) modulo the table: ``k % SAMPLES`` without the
    floating remainder (a library call, 0.4 µs of a compiled step at a handful a row)."""
    return k - SAMPLES * np.floor(k * (1.0 / SAMPLES))


@formula
def chord_search(p, x, y, first, count, best, seg, frac):
    """The table's segments ``first, first + 1, ...`` (``count`` of them, modulo the table) searched
    for the one nearest to ``(x, y)`` by projection on its chord, from the nearest so far (its squared
    distance ``best``, segment ``seg`` and fraction ``frac``).  Of equally near segments the lowest
    numbered wins, so that any order of the segments finds what a search from 0 up finds."""
    for i in range(count):
        k = wrapped(first + i)
        j = where(k < SAMPLES - 1, k + 1.0, 0.0)
        kx, ky = take(p, P.orbit_x, k), take(p, P.orbit_y, k)
        ex, ey = take(p, P.orbit_x, j) - kx, take(p, P.orbit_y, j) - ky
        t = clip(((x - kx) * ex + (y - ky) * ey) * (1.0 / (ex * ex + ey * ey)), 0.0, 1.0)
        qx, qy = x - (kx + t * ex), y - (ky + t * ey)
        d2 = qx * qx + qy * qy
        closer = np.logical_or(d2 < best, np.logical_and(d2 == best, k < seg))
        best = where(closer, d2, best)
        seg, frac = where(closer, k, seg), where(closer, t, frac)
    return best, seg, frac


#: After a step the nearest segment is searched for among this many segments either side of the one
#: the previous step's nearest point lies in once moved on by the step at the orbit's own rate (1.1
#: segments a step at the defaults); at a start, or where the window's nearest segment is one of
#: its two ends, every segment is.  Nearer the craft than the orbit's radius of curvature (it is
#: within ``max_distance`` of the orbit) the segments' distances fall towards the nearest one, so
#: a nearest segment inside the window is the nearest of all: the search finds what the search of
#: every segment finds (tests/test_lyapunov_orbit.py).  (Not the distance along the chords, which
#: has a minimum in each of several segments on the orbit's inner side: a window's nearest *point*
#: at neither end does not suffice.)  Random-action episodes move the nearest segment 0 from the
#: prediction at 86 % of steps, ±1 at 12 %, ±2 or more at 2 % (then every segment is searched); the
#: classical controller's, 0 at all but 1 of 4000 steps.
#:
#: Why: every row's record is a column of the (P, B) parameters, so each table entry a row reads
#: is a cache line of its own, 32 KB from the next at N = 4096, shared with few other rows (they
#: are at other phases).  With the search of all 64 segments a step (192 table reads) the compiled
#: step took 2.56 µs a row at N = 4096 (ThreeBodyStationKeeping's 1.04 µs); with this window (12
#: reads, the arc's 4 more) 1.47 µs; on one row 2.73-2.84 µs, was 2.89-2.94.  With the resets
#: made cheaper too (pack_record, the vector env's parameter columns), benchmarks/throughput.py
#: --repeats 5 (ratios to CartPole timed in the same rounds; before and after run side by side,
#: load 3.8-5.2): the single env 0.423 -> 0.697, the vector env at N = 4096 0.024 -> 0.033.
WINDOW = 2


@formula
def nearest_point(p, x, y, after):
    """The point of the reference orbit nearest to the co-rotating position ``(x, y)``: the segment
    between consecutive samples nearest to it (projection on the chord; searched for near the phase
    ``after`` of the previous step's nearest point, :data:`WINDOW`, or everywhere where ``after`` is
    negative), then the Hermite arc there, its fraction refined by two Gauss-Newton steps from the
    projection's.  Returns its position, velocity and phase (in [0, 1) of a period)."""
    h = p[P.sample_time]
    first = np.floor(after * SAMPLES + p[P.dt] / h) - WINDOW
    start = wrapped(first)
    best, seg, frac = chord_search(
        p, x, y, first, 2 * WINDOW + 1, np.inf * x, start + 0.0 * x, 0.0 * x
    )
    place = wrapped(seg - start)  # in the window: 0 to 2 WINDOW
    everywhere = np.logical_or(after < 0.0, np.logical_or(place == 0.0, place == 2.0 * WINDOW))
    _, anywhere, fraction = chord_search(
        p, x, y, 0.0 * x, trips(where(everywhere, SAMPLES, 0)), np.inf * x, 0.0 * x, 0.0 * x
    )
    seg, frac = where(everywhere, anywhere, seg), where(everywhere, fraction, frac)
    for _ in range(2):  # Gauss-Newton on the arc's fraction: the chord's is off along the track
        rx, ry, rvx, rvy = arc(p, seg, frac)
        step = ((x - rx) * rvx + (y - ry) * rvy) / (h * (rvx * rvx + rvy * rvy))
        frac = clip(frac + step, 0.0, 1.0)
    rx, ry, rvx, rvy = arc(p, seg, frac)
    return rx, ry, rvx, rvy, (seg + frac) / SAMPLES


@formula
def orbit_point(p, phase):
    """The reference orbit's position and velocity at ``phase`` in [0, 1) of a period."""
    s = phase * SAMPLES
    k = np.minimum(np.floor(s), SAMPLES - 1.0)
    return arc(p, k, s - k)


@formula(inline=True)
def reading(x, m, p, after):
    """The task's reading of a state into the memory: the craft's co-rotating state about L1, the
    nearest point of the orbit (searched near the phase ``after``, or everywhere where it is
    negative), the offsets from it and their distance, the collision test."""
    sx, sy, sz, svx, svy, svz = common.synodic_craft(x, p)
    rx, ry, rvx, rvy, phase = nearest_point(p, sx, sy, after)
    m[M.sx], m[M.sy], m[M.sz] = sx - p[P.l1_x], sy, sz
    m[M.svx], m[M.svy], m[M.svz] = svx, svy, svz
    m[M.dx], m[M.dy], m[M.dz] = sx - rx, sy - ry, sz
    m[M.dvx], m[M.dvy], m[M.dvz] = svx - rvx, svy - rvy, svz
    m[M.distance] = norm3(sx - rx, sy - ry, sz)
    m[M.phase] = phase
    m[M.collided] = common.collided(x, p)


@formula(inline=True)
def noise(u, size):
    """A uniform draw ``u`` in [0, 1) as a uniform offset in [-size, size) (as ``rng.uniform`` computes it)."""
    return -size + (size - -size) * u


class LyapunovOrbitEnv(EarthMoonTask):
    r"""Enter and hold a planar Lyapunov orbit about the Earth-Moon L1 point with low thrust.

    ## Description
    The Earth, the Moon and a massless craft under their mutual gravitation, integrated in the
    inertial frame as in ThreeBodyStationKeeping-v0 (``masses = (1 - μ, μ, 0)``, μ = 0.01215, the
    Earth-Moon mass ratio of Koon, Lo, Marsden & Ross 2011, Table 2.1; G = 1; unit separation and
    unit mean motion).  The units: length 384,400 km, time 1/n = 4.348 days, velocity 1.023 km/s,
    acceleration 2.73·10⁻³ m/s².  In the frame co-rotating with the primaries L1 lies at x = 0.83692
    (0.1509 from the Moon); its in-plane linearisation has a saddle (±2.93) and a centre (±2.334i), and
    the centre continues into the nonlinear family of planar Lyapunov orbits.

    The reference orbit is the family's member whose Earth-side x-axis crossing lies ``amplitude``
    from L1, computed at construction by differential correction (single shooting with the state
    transition matrix on the symmetric x-axis crossings, Koon et al. 2011 §4.4;
    :mod:`mech_envs.systems.lyapunov`).  At the default amplitude 0.02 (7,688 km; the orbit spans
    about ±24,000 km in y) its period is 2.8273 time units (12.29 days), its Jacobi constant 3.15391
    and its largest Floquet multiplier about 1950: a deviation grows ×1950 a period, so the orbit is
    held only by steering.  The reference point is the orbit's point nearest the craft (a table of
    64 states equally spaced in time joined by Hermite arcs), so the task is to be on the orbit, at
    any phase.  ``env.unwrapped.orbit`` holds the corrected orbit (period, Jacobi constant,
    monodromy).

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: thrust along the co-rotating axes (x Earth → Moon, z the orbit
    normal), ``a = max_thrust · â · min(|action|, 1)``, in units of ``n² · separation``: at the
    default 0.05, 1.37·10⁻⁴ m/s² (0.14 N on a 1000 kg craft).  The orbit is planar; thrust along z
    only costs Δv.

    ## Observation Space
    ``Box(-10, 10, (14,), float32)`` (clipped), in the co-rotating frame:

    | Num | Observation |
    |-----|-------------|
    | 0-2 | the craft's offset from the orbit's nearest point (δx, δy, z) / max_distance |
    | 3-5 | its velocity minus the orbit's there, / (max_distance · n) |
    | 6-7 | cos, sin of 2π × the nearest point's phase (0 at the Earth-side x-axis crossing) |
    | 8-10 | (x - x_L1, y, z) / 0.1 (units of 38,440 km) |
    | 11-13 | co-rotating velocity (ẋ, ẏ, ż) / (0.1 n) (units of 102 m/s) |

    ## Rewards
    CartPole-shaped, positive while the craft is kept: ``r = 0.5 (1 - d / max_distance) + 0.5 [d <=
    tolerance] - fuel_weight · |a| / max_thrust``, d the distance to the orbit's nearest point.

    ## Starting State
    Primaries on their circular orbit at a uniformly random phase; the craft on the reference orbit
    at a uniformly random phase of it, co-rotating with it, plus a uniform random offset of
    ``±position_noise`` in x and y (separation units; 769 km at the default) and ``±velocity_noise``
    in ẋ and ẏ (n · separation; 2.0 m/s at the default), in the orbit's plane.

    ## Episode End
    Terminated when the craft is farther than ``max_distance`` from the orbit or inside a primary, or
    on numerical trouble (a non-finite state, or an RK4 step too coarse for a close encounter).
    Truncated after 400 steps (20 time units ≈ 87 days ≈ 7 periods at the default amplitude).
    ``info["is_success"]``: within ``tolerance`` of the orbit at every step of the last
    ``hold_periods`` periods (``info["held_time"]``, time units, counts the time within tolerance
    since the craft last left it), not terminated; at truncation, the task's verdict.

    ``info["delta_v"]`` is the episode's Δv in m/s (``∫ |a| dt``), ``info["distance_to_orbit"]`` the
    distance in separation units (× 384,400 km), ``info["orbit_phase"]`` the nearest point's phase;
    ``info`` carries energy, momenta, the craft's Jacobi constant and their drifts since reset.  The
    picture shows the co-rotating system and a zoom on L1 with the reference orbit, the trail and the
    craft.

    ## Arguments
    {arguments}

    ## Classical controller
    Time-varying LQR along the periodic reference (``classical_controller(env)``): the planar
    linearisation along the orbit, discretised over one control period at each of the period's
    control steps (state transition matrices of the variational equations), gives a periodic
    discrete Riccati equation, iterated over periods until its gains repeat; the law applies the
    gain of the nearest point's phase to the offset from it (observations 0-7), capped at the bound.
    It succeeds on 50 of 50 seeded episodes at the defaults (tests/test_lyapunov_orbit.py).

    ## Version History
    * v0: initial version.

    ## References
    Szebehely, *Theory of Orbits* (1967) ch. 4-5; Koon, Lo, Marsden & Ross, *Dynamical Systems, the
    Three-Body Problem and Space Mission Design* (2011) ch. 2 and 4; Howell, "Three-dimensional,
    periodic, 'halo' orbits", Celestial Mechanics 32 (1984).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/LyapunovOrbit-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, round(env.unwrapped.orbit.period, 4)
    ((14,), (3,), 2.8273)
    """

    arguments = (
        Argument(
            "masses",
            common.DEFAULT_MASSES,
            "Earth, Moon, craft (units of m1 + m2)",
            common.check_masses,
            "(1 - 0.01215, 0.01215, 0)",
        ),
        Argument("gravitational_constant", 1.0, "G in these units", validation.greater_than_zero),
        Argument(
            "amplitude",
            0.02,
            "the orbit's Earth-side x-axis crossing's distance from L1, separation units (7,688 km)",
            validation.within(1e-4, 0.05),
        ),
        Argument(
            "tolerance",
            1e-3,
            "success: the distance to the orbit held within this (384 km)",
            validation.within(1e-6, 0.05),
        ),
        Argument(
            "max_distance",
            0.01,
            "the episode ends farther than this from the orbit (3,844 km)",
            validation.within(1e-5, 0.1),
        ),
        Argument(
            "max_thrust",
            0.05,
            "n² · separation (1.37·10⁻⁴ m/s²) at ``|action| >= 1``",
            validation.at_least_zero,
        ),
        Argument(
            "position_noise",
            2e-3,
            "initial offset range in x and y, at most ``max_distance / 2`` (769 km)",
            validation.within(0.0, 0.05),
        ),
        Argument(
            "velocity_noise",
            2e-3,
            "initial velocity offset range in ẋ and ẏ, n · separation (2.0 m/s)",
            validation.at_least_zero,
        ),
        Argument(
            "hold_periods",
            2.0,
            "success: held within ``tolerance`` over this many final periods",
            validation.within(0.0, 20.0),
        ),
        Argument(
            "fuel_weight", 0.25, "reward per unit thrust fraction", validation.within(0.0, 0.5)
        ),
        *timing(0.05, "control period (≈ 5.2 h)"),
    )
    challenge_ranges = challenges.presets(max_thrust=challenges.around(0.05, 0.05, 0.1, 0.2))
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
        booleans=("collided", "is_success"),
    )
    #: ``info["delta_v"]`` is in m/s
    velocity_unit_km_s = 1e-3

    def setup(self, render_mode):
        if (
            self.position_noise > 0.5 * self.max_distance
        ):  # both named: either may be the one not given
            raise ValueError(
                f"position_noise must be at most max_distance / 2: position_noise "
                f"{self.position_noise:g} (its default, if not given) > max_distance "
                f"{self.max_distance:g} / 2; give a smaller position_noise with this max_distance"
            )
        self.start_earth_moon(render_mode)
        n = self.mean_motion
        self.orbit = lyapunov_orbit(self.mu, self.amplitude)
        table = self.orbit.samples(SAMPLES)
        self.orbit_x, self.orbit_y = table[:, 0], table[:, 1]
        self.orbit_vx, self.orbit_vy = table[:, 2] * n, table[:, 3] * n
        self.period = self.orbit.period / n
        self.sample_time = self.period / SAMPLES
        self.hold_time = self.hold_periods * self.period
        self.velocity_unit_m_s = 1000.0 * EARTH_MOON_KM_S
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (O._size,), dtype=np.float32)

    # the start's six uniform draws (the primaries' phase, the orbit's phase, the position noise, the
    # velocity noise) are the draws record itself: a vector env takes every resetting row's at once
    # (rng.random(6) of each row's generator, as the single env's draw), not row by row in Python
    uniform_draws = (0, D._size)

    def episode_of_uniforms(self, units):
        return {}

    def draws_of_uniforms(self, units):
        return units

    # the single env's reset, without the derived forms' array round trips (1.3 µs, were 3.3 µs):
    # the same numbers, drawn as a vector env draws them
    def sample_episode(self, rng):
        return {}

    def draw(self, rng):
        return rng.random(D._size)

    # ----- the formulas (control, advance, numerically_bad, invariants: EarthMoonTask's) -----------
    @staticmethod
    @formula
    def begin(x, m, p):
        reading(x, m, p, -1.0)
        m[M.delta_v], m[M.held_time] = 0.0, 0.0

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        m[M.delta_v] = common.spent(m[M.delta_v], a, p[P.max_thrust], p[P.dt])
        reading(x, m, p, m[M.phase])
        m[M.held_time] = where(m[M.distance] <= p[P.tolerance], m[M.held_time] + p[P.dt], 0.0)

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        terms[T.near] = 0.5 * (1.0 - np.minimum(m[M.distance] / p[P.max_distance], 1.0))
        terms[T.on_orbit] = where(m[M.distance] <= p[P.tolerance], 0.5, 0.0)
        terms[T.fuel] = -p[P.fuel_weight] * common.thrust_fraction(a)

    @staticmethod
    @formula
    def terminal(x, m, p):
        return np.logical_or(m[M.distance] > p[P.max_distance], m[M.collided] != 0.0)

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.distance_to_orbit], i[I.orbit_phase] = m[M.distance], m[M.phase]
        i[I.held_time], i[I.collided] = m[M.held_time], m[M.collided]
        i[I.delta_v] = m[M.delta_v] * p[P.velocity_unit_m_s]
        # the held time is a sum of dt's: half a step of slack against its rounding
        held = m[M.held_time] + 0.5 * p[P.dt] >= p[P.hold_time]
        i[I.is_success] = np.logical_and(held, np.logical_not(terminated))

    @staticmethod
    @formula
    def observe(x, m, p, o):
        r, n = p[P.max_distance], p[P.mean_motion]
        put3(o, O.offset, m[M.dx] / r, m[M.dy] / r, m[M.dz] / r)
        put3(o, O.offset_velocity, m[M.dvx] / (r * n), m[M.dvy] / (r * n), m[M.dvz] / (r * n))
        o[O.phase], o[O.phase + 1] = np.cos(TAU * m[M.phase]), np.sin(TAU * m[M.phase])
        s, v = FRAME_SCALE, FRAME_SCALE * n
        put3(o, O.position, m[M.sx] / s, m[M.sy] / s, m[M.sz] / s)
        put3(o, O.velocity, m[M.svx] / v, m[M.svy] / v, m[M.svz] / v)

    @staticmethod
    @formula
    def initial_state(d, p, x):
        # the primaries on their circle at a uniform phase, the craft on the orbit at a uniform phase
        # of it plus uniform in-plane offsets
        common.place_primaries(x, 0.0 + (TAU - 0.0) * d[D.phase], p)
        ox, oy, ovx, ovy = orbit_point(p, d[D.orbit_phase])
        r, w = p[P.position_noise], p[P.velocity_noise] * p[P.mean_motion]
        rx, ry, rz, vx, vy, vz = inertial_coordinates(
            frame(x, p),
            ox + noise(d[D.position_noise], r),
            oy + noise(d[D.position_noise + 1], r),
            0.0 * ox,
            ovx + noise(d[D.velocity_noise], w),
            ovy + noise(d[D.velocity_noise + 1], w),
            0.0 * ox,
        )
        put3(x, X.x3, rx, ry, rz)
        put3(x, X.vx3, vx, vy, vz)

    #: the picture's frame rate is ``playback_speed / dt``: 2 time units a second (40 fps at 0.05)
    playback_speed = 2.0

    def render_frame(self, state):
        primaries = np.array([[-self.mu, 0.0, 0.0], [1 - self.mu, 0.0, 0.0]])
        orbit = np.stack([self.orbit_x, self.orbit_y, np.zeros(SAMPLES)], axis=-1)
        return draw_periodic_orbit(
            primaries, self.l1, orbit, self.system.to_synodic(state)[:3], self.trail()
        )

    def caption_numbers(self, state, memory):
        lines = []
        if "distance" in memory:
            d = float(memory["distance"])
            lines.append(
                f"distance to the orbit {d * KM_PER_SEPARATION:.0f} km  "
                f"(tolerance {self.tolerance * KM_PER_SEPARATION:.0f} km)"
            )
        if "delta_v" in memory:
            lines.append(f"Δv used {float(memory['delta_v']) * self.velocity_unit_m_s:.2f} m/s")
        return lines


common.with_any_masses(LyapunovOrbitEnv)
