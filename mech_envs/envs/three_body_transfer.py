"""ThreeBodyTransfer-v0: steer a low-thrust spacecraft from a high Earth orbit into a bound orbit about the Moon.

The physics is :mod:`mech_envs.systems.gravitation` (``NBody``); this module holds the task, written
once (:mod:`mech_envs.envs.task`), on the Earth-Moon pieces of :mod:`mech_envs.envs.gravitation_common`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs import gravitation_common as common
from mech_envs.envs.gravitation_common import EARTH_MOON_RECORD, EarthMoonTask, V, X
from mech_envs.envs.task import Argument, TaskLayout, fields, pack_record, timing
from mech_envs.formula import formula, get3, norm3, put3, where
from mech_envs.render.gravitation import draw_synodic
from mech_envs.systems.gravitation import collinear_lagrange_points
from mech_envs.systems.gravitation_formulas import (
    inertial_coordinates,
    jacobi_integral,
    position,
    synodic_coordinates,
    velocity,
)

P = fields(
    *EARTH_MOON_RECORD,
    "shaping_scale",
    "jacobi_scale",
    "jacobi_target",
    "fuel_weight",
    "capture_reward",
    "failure_penalty",
    "capture_radius",
    "escape_distance",
    "hold_steps",
    "jacobi_l1",
    "start_radius",
    "neck_start",
    name="Record",
)
# the episode's Δv and hold count, and the task's reading of the current state (reading): kept so that
# the reward, terminal, info and observe formulas read it rather than computing it again
M = fields(
    "delta_v",
    "distance_from_moon",
    "moon_energy",
    "collided",
    "escaped",
    "held",
    "jacobi_constant",
    "sx",
    "sy",
    "sz",
    "svx",
    "svy",
    "svz",
    name="Memory",
)
T = fields("shaping", "fuel", "terminal", name="Terms")
I = fields(
    "distance_from_moon",
    "moon_energy",
    "captured_steps",
    "delta_v",
    "collided",
    "escaped",
    "is_success",
    name="Info",
)  # noqa: E741
O = fields(("position", 3), ("velocity", 3), "jacobi_constant", "moon_energy", name="Observation")
D = fields("phase", "angle", name="Draws")


def check_jacobi_target(name, value):
    """None (halfway between C(L1) and C(L2)) or a finite number."""
    return None if value is None else float(validation.finite_vector(name, [value], 1)[0])


@formula(inline=True)
def moon_relative(x, p):
    """The craft's distance from the Moon and its two-body energy about it, ``½|v - v_M|² - G m2 / d``."""
    cx, cy, cz = position(x, common.CRAFT)
    mx, my, mz = position(x, common.MOON)
    cvx, cvy, cvz = velocity(x, common.CRAFT, 3)
    mvx, mvy, mvz = velocity(x, common.MOON, 3)
    ux, uy, uz = cvx - mvx, cvy - mvy, cvz - mvz
    d = norm3(cx - mx, cy - my, cz - mz)
    return d, 0.5 * ((ux * ux + uy * uy) + uz * uz) - p[P.gm_moon] / d


@formula(inline=True)
def escaped(x, f, p):
    """More than ``escape_distance`` from the primaries' barycentre (the origin of the frame ``f``)."""
    cx, cy, cz = position(x, common.CRAFT)
    return norm3(cx - f.ox, cy - f.oy, cz - f.oz) > p[P.escape_distance]


@formula(inline=True)
def is_capture(distance, energy, p):
    """Within ``capture_radius`` of the Moon and bound to it (two-body energy < 0)."""
    return np.logical_and(distance < p[P.capture_radius], energy < 0)


@formula(inline=True)
def potential(distance, jacobi, p):
    """``Φ = -shaping_scale · min(d_Moon, 2) - jacobi_scale · max(C - C*, 0)``."""
    return -p[P.shaping_scale] * np.minimum(distance, 2.0) - p[P.jacobi_scale] * np.maximum(
        jacobi - p[P.jacobi_target], 0.0
    )


@formula(inline=True)
def reading(x, m, p):
    """The task's reading of a state into the memory: distance and two-body energy about the Moon,
    the collision and escape tests, the Jacobi constant and the co-rotating position and velocity."""
    f = common.frame(x, p)
    m[M.distance_from_moon], m[M.moon_energy] = moon_relative(x, p)
    m[M.collided], m[M.escaped] = common.collided(x, p), escaped(x, f, p)
    m[M.jacobi_constant] = jacobi_integral(x, f, p[P.gm_earth], p[P.gm_moon])
    sx, sy, sz, svx, svy, svz = synodic_coordinates(x, common.CRAFT, 3, f)
    m[M.sx], m[M.sy], m[M.sz], m[M.svx], m[M.svy], m[M.svz] = sx, sy, sz, svx, svy, svz


class ThreeBodyTransferEnv(EarthMoonTask):
    r"""Steer a low-thrust spacecraft from a high Earth orbit into a bound orbit about the Moon.

    ## Description
    The three-body system of :class:`ThreeBodyStationKeepingEnv` (Newton's equations of the three
    bodies, integrated in the inertial frame, Earth and Moon on their circular orbit,
    nondimensional units: length 384,400 km, time 4.348 days).  The craft starts on a circular
    prograde orbit about the Earth of radius ``start_radius`` (0.25 = 96,100 km).  Its Jacobi
    constant ``C`` (``info``) then lies far above ``C(L1) = 3.1883``: the zero-velocity surface seals
    it in the Earth's realm.  Thrust along the co-rotating velocity lowers C at the rate
    ``dC/dt = -2 ẋ·a``; once C is below C(L1) the neck around L1 opens and the chaotic three-body
    flow can carry the craft into the Moon's realm — a low-energy, chaos-assisted route (Koon, Lo,
    Marsden & Ross 2011, ch. 3; SMART-1, 2003-2004, flew a low-thrust version of it).  There, thrust
    against the Moon-relative velocity makes the craft's two-body energy about the Moon negative;
    raising C above C(L1) as well would close the neck behind it for good (the Moon's realm is then
    sealed by the zero-velocity surface).  ``max_thrust = 0.1`` (2.7·10⁻⁴ m/s²) is of SMART-1's
    order.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: thrust along the co-rotating axes (x Earth → Moon, z the orbit
    normal), ``a = max_thrust · â · min(|action|, 1)``, in units of ``n² · separation``.

    ## Observation Space
    ``Box(-10, 10, (8,), float32)`` (clipped), in the co-rotating frame (barycentric):

    | Num | Observation |
    |-----|-------------|
    | 0-2 | craft position (x, y, z), separation units |
    | 3-5 | craft co-rotating velocity, n · separation |
    | 6 | C - C(L1), the Jacobi constant relative to L1's |
    | 7 | ε_Moon / (μ / capture_radius): two-body energy about the Moon (negative = bound) |

    ## Rewards
    ``r = Φ(s') - Φ(s) - fuel_weight · |a| dt + capture_reward · [captured] - failure_penalty · [failure]``,
    with the potential-based shaping

        Φ = -shaping_scale · min(d_Moon, 2) - jacobi_scale · max(C - C*, 0),

    toward the Moon and toward the Jacobi constant ``C* = (C(L1) + C(L2)) / 2`` = 3.1802 (default
    ``jacobi_target``): below C(L1) the neck to the Moon's realm is open, above C(L2) the one to the
    outside is still shut, so the craft can reach the Moon but cannot escape.  The Jacobi term credits
    the first leg of the transfer — spiralling out of the Earth's realm, which brings the Moon no
    closer for hundreds of steps — as it is flown.  "Captured" = within ``capture_radius`` of the
    Moon with ε_Moon < 0; holding it for the ``hold_steps`` that success needs earns
    ``capture_reward · hold_steps`` (10).  The failure penalty (25) exceeds all the shaping there is
    to gain from the start orbit (at most 10 · 1.25 toward the Moon plus 5 · (C0 - C*) ≤ 8.96, i.e.
    21.5), so a crash never pays more than coasting on.  The reward is a function of the transition
    alone; the hold counter lives in the episode memory.

    ## Starting State
    Primaries at a uniformly random phase; the craft on the circular Earth orbit of radius
    ``start_radius`` (two-body speed about the Earth) at a uniformly random angle, in the Moon's plane.
    With ``neck_start > 0`` the craft starts instead in the L1 neck: at L1, moving at
    ``sqrt(neck_start)`` in the co-rotating frame (so ``C = C(L1) - neck_start``), heading within 45°
    of the line to the Moon (the drawn angle sets the heading).  Starts closer to the goal
    (``neck_start=0.005``, ``start_radius=0.55`` or ``0.4``) are the rungs of
    ``mech_envs.transfer_reference.LADDER``.

    ## Episode End
    Terminated on success (captured for ``hold_steps`` consecutive steps, ``info["is_success"]``), on
    hitting the Earth or the Moon (``info["collided"]``), on escape (more than 3 separations from the
    barycentre) or on numerical trouble (a non-finite state, or an RK4 step spanning more than one
    radian of the orbital angle about a primary: raise ``substeps`` for close passes).  Truncated
    after 4000 steps (80 time units ≈ 348 days; SMART-1's spiral took 14 months).

    ## Arguments
    {arguments}

    ## Classical Controller
    ``mech_envs.controllers.classical_controller(env)`` (:class:`~mech_envs.controllers.JacobiTransfer`)
    leaves the start orbit at a planned co-rotating angle (the same transfer for every seed), raises
    the two-body apogee about the Earth to L1's distance by prograde thrust (C falls to ~0.16 below
    C(L1): both necks open, the timing brings the apogee to the Moon), and brakes into an orbit about
    the Moon.  Its success, Δv and times of flight on the default task and each rung, beside the
    Hohmann, Edelbaum, SMART-1 and low-energy yardsticks, are in ``benchmarks/transfer_reference.md``
    (``python benchmarks/transfer_reference.py``).  Δv in km/s:
    ``mech_envs.envs.gravitation_common.delta_v_km_s(env, info["delta_v"])``.  The trained agent
    (``training/hyperparams/ppo.yml``) first clones a learnable form of this controller
    (:mod:`training.imitation`), then runs PPO on this reward.

    ## Version History
    * v0: initial version (unreleased).

    ## References
    Szebehely, *Theory of Orbits* (1967) ch. 4 (Jacobi integral, zero-velocity surfaces); Koon, Lo,
    Marsden & Ross (2011) ch. 2-3; Koon, Lo, Marsden & Ross, "Low energy transfer to the Moon",
    Celest. Mech. Dyn. Astron. 81 (2001) 63-73; García & Gómez, "A note on weak stability
    boundaries", Celest. Mech. Dyn. Astron. 97 (2007) 87-100; Racca et al., "SMART-1 mission
    description", Planet. Space Sci. 50 (2002); ESA, "Europe reaches the Moon!" (16 November 2004);
    Edelbaum, "Propulsion requirements for controllable satellites", ARS Journal 31 (1961).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/ThreeBodyTransfer-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, bool(obs[6] > 0)
    ((8,), True)
    """

    escape_distance = 3.0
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
            "start_radius",
            0.25,
            "radius of the initial circular Earth orbit (separation units)",
            validation.within(0.02, 0.6),
        ),
        Argument(
            "neck_start",
            0.0,
            "> 0: start in the L1 neck instead, with C this far below C(L1) (0: on the Earth orbit)",
            validation.within(0.0, 0.1),
        ),
        Argument(
            "capture_radius",
            0.1,
            "distance from the Moon that counts as arrived (38,440 km)",
            validation.within(0.005, 0.5),
        ),
        Argument(
            "hold_steps",
            100,
            "consecutive captured steps for success (2 time units ≈ 8.7 days)",
            validation.integer(1),
        ),
        Argument(
            "max_thrust", 0.1, "n² · separation at ``|action| >= 1``", validation.at_least_zero
        ),
        Argument(
            "shaping_scale",
            10.0,
            "weight of the distance to the Moon in Φ",
            validation.at_least_zero,
        ),
        Argument(
            "jacobi_scale",
            5.0,
            "weight of the Jacobi constant's excess over ``jacobi_target`` in Φ",
            validation.at_least_zero,
        ),
        Argument(
            "jacobi_target",
            None,
            "C* in Φ; None: halfway between C(L1) and C(L2)",
            check_jacobi_target,
        ),
        Argument(
            "fuel_weight",
            1.0,
            "reward per unit Δv (n · separation = 1.023 km/s)",
            validation.at_least_zero,
        ),
        Argument("capture_reward", 0.1, "reward per captured step", validation.at_least_zero),
        Argument(
            "failure_penalty", 25.0, "penalty of a collision or an escape", validation.at_least_zero
        ),
        *timing(0.02, "control period (≈ 2.1 h)"),
    )
    challenge_ranges = challenges.presets(max_thrust=challenges.around(0.1, 0.05, 0.1, 0.2))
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
        booleans=("collided", "escaped", "is_success"),
        integers=("captured_steps",),
    )

    def setup(self, render_mode):
        self.start_earth_moon(render_mode)
        self.jacobi_l1 = float(self.jacobi_at_rest(self.l1))
        if self.jacobi_target is None:
            l2 = np.array([collinear_lagrange_points(self.mu)[1], 0.0, 0.0])
            self.jacobi_target = 0.5 * (self.jacobi_l1 + float(self.jacobi_at_rest(l2)))
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (O._size,), dtype=np.float32)

    def draw(self, rng):
        # rng.uniform(0, 2π) twice: 0 + 2π · rng.random(), the same bits, without uniform's overhead
        return common.TAU * rng.random(), common.TAU * rng.random()

    # ----- numpy readings of states (..., 18), from the formulas ---------------------------------
    def jacobi_at_rest(self, point: np.ndarray) -> float:
        """Jacobi constant of a craft at rest at a co-rotating point (``2Ω``)."""
        return self.system.jacobi_constant(
            self.system.from_synodic(
                self.primaries_state(0.0), np.concatenate([point, np.zeros(3)])
            )
        )

    def moon_relative(self, state: np.ndarray):
        """The craft's distance from the Moon and its two-body energy about it."""
        d, energy = moon_relative(np.moveaxis(state, -1, 0), pack_record(self))
        return np.asarray(d), np.asarray(energy)

    def jacobi_constant(self, state: np.ndarray) -> np.ndarray:
        """The craft's Jacobi constant (:meth:`NBody.jacobi_constant`)."""
        return self.system.jacobi_constant(state)

    def potential(self, state: np.ndarray) -> np.ndarray:
        """The shaping potential Φ of state(s)."""
        return np.asarray(
            potential(self.moon_relative(state)[0], self.jacobi_constant(state), pack_record(self))
        )

    # ----- the formulas (control, advance, numerically_bad, invariants: EarthMoonTask's) -----------
    @staticmethod
    @formula
    def begin(x, m, p):
        reading(x, m, p)
        m[M.delta_v], m[M.held] = 0.0, 0.0

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        m[M.delta_v] = common.spent(m[M.delta_v], a, p[P.max_thrust], p[P.dt])
        reading(x, m, p)
        m[M.held] = where(
            is_capture(m[M.distance_from_moon], m[M.moon_energy], p), m[M.held] + 1.0, 0.0
        )

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        before = potential(moon_relative(x0, p)[0], common.jacobi(x0, p), p)
        terms[T.shaping] = potential(m[M.distance_from_moon], m[M.jacobi_constant], p) - before
        terms[T.fuel] = -p[P.fuel_weight] * p[P.max_thrust] * common.thrust_fraction(a) * p[P.dt]
        failed = np.logical_or(m[M.collided] != 0.0, m[M.escaped] != 0.0)
        captured = is_capture(m[M.distance_from_moon], m[M.moon_energy], p)
        terms[T.terminal] = p[P.capture_reward] * captured - p[P.failure_penalty] * failed

    @staticmethod
    @formula
    def terminal(x, m, p):
        failed = np.logical_or(m[M.collided] != 0.0, m[M.escaped] != 0.0)
        return np.logical_or(m[M.held] >= p[P.hold_steps], failed)

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.distance_from_moon], i[I.moon_energy], i[I.captured_steps] = (
            m[M.distance_from_moon],
            m[M.moon_energy],
            m[M.held],
        )
        i[I.delta_v], i[I.collided], i[I.escaped] = m[M.delta_v], m[M.collided], m[M.escaped]
        i[I.is_success] = m[M.held] >= p[P.hold_steps]

    @staticmethod
    @formula
    def observe(x, m, p, o):
        put3(o, O.position, m[M.sx], m[M.sy], m[M.sz])
        put3(o, O.velocity, m[M.svx], m[M.svy], m[M.svz])
        o[O.jacobi_constant] = m[M.jacobi_constant] - p[P.jacobi_l1]
        o[O.moon_energy] = m[M.moon_energy] / (p[P.gm_moon] / p[P.capture_radius])

    @staticmethod
    @formula
    def initial_state(d, p, x):
        # the primaries on their circle at the drawn phase, the craft on a prograde circular Earth orbit
        common.place_primaries(x, d[D.phase], p)
        r1x, r1y, r1z = get3(x, X.x1)
        v1x, v1y, v1z = get3(x, X.vx1)
        radius, speed = p[P.start_radius], np.sqrt(p[P.gm_earth] / p[P.start_radius])
        c, s = np.cos(d[D.angle]), np.sin(d[D.angle])
        # or the neck start: at L1, moving at sqrt(neck_start) in the co-rotating frame (so that
        # C = C(L1) - neck_start), heading within 45° of the line to the Moon (the drawn angle)
        heading = (d[D.angle] / common.TAU - 0.5) * (0.5 * np.pi)
        w = np.sqrt(p[P.neck_start])
        nx, ny, nz, nvx, nvy, nvz = inertial_coordinates(
            common.frame(x, p), p[P.l1_x], 0.0, 0.0, w * np.cos(heading), w * np.sin(heading), 0.0
        )
        neck = p[P.neck_start] > 0.0
        put3(
            x,
            X.x3,
            where(neck, nx, r1x + radius * c),
            where(neck, ny, r1y + radius * s),
            where(neck, nz, r1z + radius * 0.0),
        )
        put3(
            x,
            X.vx3,
            where(neck, nvx, v1x + speed * -s),
            where(neck, nvy, v1y + speed * c),
            where(neck, nvz, v1z + speed * 0.0),
        )

    #: the picture's frame rate is ``playback_speed / dt``: 1 time unit a second (50 fps at 0.02)
    playback_speed = 1.0

    def render_frame(self, state):
        primaries = np.array([[-self.mu, 0.0, 0.0], self.moon])
        return draw_synodic(
            primaries,
            self.moon,
            self.capture_radius,
            self.system.to_synodic(state)[:3],
            self.trail(),
            labels=("the Moon", f"capture: within {self.capture_radius:g}, bound"),
        )

    def caption_numbers(self, state, memory):
        distance = float(np.linalg.norm(self.system.to_synodic(state)[:3] - self.moon))
        lines = [f"distance to Moon {distance:.3f}  capture < {self.capture_radius:g}"]
        if "moon_energy" in memory:
            lines.append(
                f"energy about Moon {float(memory['moon_energy']):+.3f} (bound < 0)"
                f"  held {int(memory['held'])}/{self.hold_steps}"
            )
        if "delta_v" in memory:
            lines.append(f"Δv used {float(memory['delta_v']):.3f} (× 1.02 km/s)")
        return lines


common.with_any_masses(ThreeBodyTransferEnv)
