"""ThreeBodyStationKeeping-v0: hold a spacecraft at the Earth-Moon L1 point with minimum Δv.

The physics is :mod:`mech_envs.systems.gravitation` (``NBody``); this module holds the task, written
once (:mod:`mech_envs.envs.task`), on the Earth-Moon pieces of :mod:`mech_envs.envs.gravitation_common`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs import gravitation_common as common
from mech_envs.envs.gravitation_common import EARTH_MOON_RECORD, TAU, EarthMoonTask, V, X, frame
from mech_envs.envs.task import Argument, TaskLayout, fields, pack_record, timing
from mech_envs.formula import formula, get3, norm3, put3
from mech_envs.render.gravitation import draw_synodic
from mech_envs.systems.gravitation_formulas import inertial_coordinates

P = fields(
    *EARTH_MOON_RECORD, "radius", "fuel_weight", "position_noise", "velocity_noise", name="Record"
)
# the episode's Δv and worst distance, and the task's reading of the current state (reading): kept so
# that the reward, terminal, info and observe formulas read it rather than computing it again
M = fields(
    "delta_v",
    "distance_from_l1",
    "collided",
    "worst_distance",
    "dx",
    "dy",
    "dz",
    "dvx",
    "dvy",
    "dvz",
    name="Memory",
)
T = fields("held", "fuel", name="Terms")
I = fields("distance_from_l1", "delta_v", "collided", "is_success", name="Info")  # noqa: E741
O = fields(("position", 3), ("velocity", 3), name="Observation")
D = fields(
    "phase", ("position_noise", 3), ("velocity_noise", 3), name="Draws"
)  # uniform draws in [0, 1)


@formula(inline=True)
def offset(x, p):
    """The craft's co-rotating position and velocity relative to L1, physical units."""
    sx, sy, sz, svx, svy, svz = common.synodic_craft(x, p)
    return sx - p[P.l1_x], sy, sz, svx, svy, svz


@formula(inline=True)
def reading(x, m, p):
    """The task's reading of a state into the memory: the offset from L1, its distance, the collision test."""
    dx, dy, dz, dvx, dvy, dvz = offset(x, p)
    m[M.dx], m[M.dy], m[M.dz], m[M.dvx], m[M.dvy], m[M.dvz] = dx, dy, dz, dvx, dvy, dvz
    m[M.distance_from_l1] = norm3(dx, dy, dz)
    m[M.collided] = common.collided(x, p)


@formula(inline=True)
def noise(u, size):
    """A uniform draw ``u`` in [0, 1) as a uniform offset in [-size, size) (as ``rng.uniform`` computes it)."""
    return -size + (size - -size) * u


class ThreeBodyStationKeepingEnv(EarthMoonTask):
    r"""Hold a spacecraft at the Earth-Moon L1 point, a hyperbolic equilibrium, with minimum Δv.

    ## Description
    Three bodies under their mutual gravitation, integrated in the inertial frame:

        r_i'' = -G Σ_{j≠i} m_j (r_i - r_j) / |r_i - r_j|³ (+ thrust a on the craft, body 3),

    with the Earth and Moon (``masses = (1 - μ, μ, 0)``, μ = 0.01215, G = 1) on their circular orbit
    of unit separation and unit mean motion.  The units: length 384,400 km, time 1/n = 4.348 days,
    velocity 1.023 km/s, acceleration 2.73·10⁻³ m/s².  In the frame co-rotating with the primaries the
    collinear point L1 (0.1509 from the Moon) is an equilibrium; linearised about it the in-plane
    motion has eigenvalues ±2.93 and ±2.33i (Koon, Lo, Marsden & Ross 2011): a displacement grows
    ×e every 0.34 time units (1.5 days) — the orbital cousin of the intermediate axis.  The Jacobi
    constant of the craft is in ``info`` (conserved without thrust; its drift measures the integrator).
    ``masses`` and ``gravitational_constant`` may be anything; the reset puts the primaries on their
    circular two-body orbit and the craft at L1 of ``μ = m2 / (m1 + m2)`` (exact only for ``m3 = 0``).

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: thrust along the co-rotating axes (x Earth → Moon, z the orbit
    normal), ``a = max_thrust · â · min(|action|, 1)``, in units of ``n² · separation``.

    ## Observation Space
    ``Box(-10, 10, (6,), float32)`` (clipped): the craft relative to L1 in the co-rotating frame.

    | Num | Observation |
    |-----|-------------|
    | 0-2 | (x - x_L1, y, z) / radius |
    | 3-5 | co-rotating velocity (ẋ, ẏ, ż) / (radius · n) |

    ## Rewards
    CartPole-shaped, positive while the craft is held: ``r = 1 - 0.5 |δr| / radius - fuel_weight · |a| / max_thrust``
    (at least 0.25 with the defaults), and the episode ends when the craft strays.

    ## Starting State
    Primaries on their circular orbit at a uniformly random phase; the craft at L1 co-rotating plus a
    uniform random offset of ``±position_noise`` per axis (separation units) and ``±velocity_noise``
    (n · separation).

    ## Episode End
    Terminated when ``|δr| > radius`` or the craft is inside a primary (radius 6371 km / 1737 km), or
    on numerical trouble (a non-finite state, or an RK4 step spanning more than one radian of the
    orbital angle about a primary: a close encounter, raise ``substeps``).  Truncated after 400 steps
    (20 time units ≈ 87 days).  ``info["is_success"]``: held within ``radius`` so far.

    ``info`` carries energy, linear and angular momentum, the Jacobi constant and their drifts since
    reset (2·10⁻¹¹ relative Jacobi drift uncontrolled until the craft strays; the linear momentum
    starts at ~10⁻¹⁷ and its relative drift against the 10⁻¹² floor is not meaningful).  The picture
    shows the co-rotating system (Earth, Moon, L1's circle) and a zoom on L1 with the trail.

    ## Arguments
    {arguments}

    ## Version History
    * v0: initial version.

    ## References
    Szebehely, *Theory of Orbits* (1967) ch. 4-5; Koon, Lo, Marsden & Ross, *Dynamical Systems, the
    Three-Body Problem and Space Mission Design* (2011) ch. 2.

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/ThreeBodyStationKeeping-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, round(info["jacobi_constant"], 3)
    ((6,), (3,), 3.188)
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
            "radius", 0.01, "allowed distance from L1 (3844 km)", validation.within(1e-6, 0.1)
        ),
        Argument(
            "max_thrust",
            0.03,
            "n² · separation (8.2·10⁻⁵ m/s²) at ``|action| >= 1``",
            validation.at_least_zero,
        ),
        Argument(
            "position_noise",
            1e-3,
            "initial offset range per axis, at most ``radius`` (384 km)",
            validation.within(0.0, 0.1),
        ),
        Argument(
            "velocity_noise",
            1e-3,
            "initial velocity offset range per axis, n · separation (1.0 m/s)",
            validation.at_least_zero,
        ),
        Argument(
            "fuel_weight", 0.25, "reward per unit thrust fraction", validation.within(0.0, 0.5)
        ),
        *timing(0.05, "control period (≈ 5.2 h)"),
    )
    challenge_ranges = challenges.presets(max_thrust=challenges.around(0.03, 0.05, 0.1, 0.2))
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

    def setup(self, render_mode):
        if self.position_noise > self.radius:  # both named: either may be the one not given
            raise ValueError(
                f"position_noise must be at most radius: position_noise {self.position_noise:g} "
                f"(its default, if not given) > radius {self.radius:g}; give a smaller "
                "position_noise with this radius"
            )
        self.start_earth_moon(render_mode)
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (O._size,), dtype=np.float32)

    def draw(self, rng):
        # one call for the seven uniform draws: the phase, the position noise, the velocity noise, as
        # rng.uniform would draw them one after another (low + (high - low) * rng.random())
        return rng.random(7)

    def offset(self, state: np.ndarray) -> np.ndarray:
        """The craft's co-rotating position and velocity relative to L1 (..., 6), physical units."""
        return np.stack(
            np.broadcast_arrays(*offset(np.moveaxis(state, -1, 0), pack_record(self))), axis=-1
        )

    def distance(self, state: np.ndarray) -> np.ndarray:
        """The craft's distance from L1."""
        return np.linalg.norm(self.offset(state)[..., :3], axis=-1)

    # ----- the formulas (control, advance, numerically_bad, invariants: EarthMoonTask's) -----------
    @staticmethod
    @formula
    def begin(x, m, p):
        reading(x, m, p)
        m[M.delta_v], m[M.worst_distance] = 0.0, m[M.distance_from_l1]

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        m[M.delta_v] = common.spent(m[M.delta_v], a, p[P.max_thrust], p[P.dt])
        reading(x, m, p)
        m[M.worst_distance] = np.maximum(m[M.worst_distance], m[M.distance_from_l1])

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        terms[T.held] = 1.0 - 0.5 * np.minimum(m[M.distance_from_l1] / p[P.radius], 1.0)
        terms[T.fuel] = -p[P.fuel_weight] * common.thrust_fraction(a)

    @staticmethod
    @formula
    def terminal(x, m, p):
        return np.logical_or(m[M.distance_from_l1] > p[P.radius], m[M.collided] != 0.0)

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.distance_from_l1], i[I.delta_v], i[I.collided] = (
            m[M.distance_from_l1],
            m[M.delta_v],
            m[M.collided],
        )
        i[I.is_success] = np.logical_and(
            m[M.worst_distance] <= p[P.radius], np.logical_not(terminated)
        )

    @staticmethod
    @formula
    def observe(x, m, p, o):
        radius, scale = p[P.radius], p[P.radius] * p[P.mean_motion]
        put3(o, O.position, m[M.dx] / radius, m[M.dy] / radius, m[M.dz] / radius)
        put3(o, O.velocity, m[M.dvx] / scale, m[M.dvy] / scale, m[M.dvz] / scale)

    @staticmethod
    @formula
    def initial_state(d, p, x):
        # the primaries on their circle at a uniform phase, the craft at L1 co-rotating plus uniform offsets
        common.place_primaries(x, 0.0 + (TAU - 0.0) * d[D.phase], p)
        r, w, n = p[P.position_noise], p[P.velocity_noise], p[P.mean_motion]
        ux, uy, uz = get3(d, D.position_noise)
        wx, wy, wz = get3(d, D.velocity_noise)
        rx, ry, rz, vx, vy, vz = inertial_coordinates(
            frame(x, p),
            p[P.l1_x] + noise(ux, r),
            0.0 + noise(uy, r),
            0.0 + noise(uz, r),
            0.0 + n * noise(wx, w),
            0.0 + n * noise(wy, w),
            0.0 + n * noise(wz, w),
        )
        put3(x, X.x3, rx, ry, rz)
        put3(x, X.vx3, vx, vy, vz)

    #: the picture's frame rate is ``playback_speed / dt``: 2 time units a second (40 fps at 0.05)
    playback_speed = 2.0

    def render_frame(self, state):
        primaries = np.array([[-self.mu, 0.0, 0.0], [1 - self.mu, 0.0, 0.0]])
        return draw_synodic(
            primaries,
            self.l1,
            self.radius,
            self.system.to_synodic(state)[:3],
            self.trail(),
            labels=("L1", f"allowed: {self.radius:g} of L1"),
        )

    def caption_numbers(self, state, memory):
        distance = float(np.linalg.norm(self.system.to_synodic(state)[:3] - self.l1))
        lines = [
            f"distance to L1 {distance:.5f} ({distance * 384400:.0f} km)  fails > {self.radius:g}"
        ]
        if "delta_v" in memory:
            lines.append(f"Δv used {float(memory['delta_v']):.4f} (× 1.02 km/s)")
        return lines


common.with_any_masses(ThreeBodyStationKeepingEnv)
