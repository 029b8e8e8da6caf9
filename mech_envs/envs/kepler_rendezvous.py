"""KeplerRendezvous-v0: Zavoli & Federici's low-thrust Earth-Mars rendezvous, mass in the state.

The physics is :mod:`mech_envs.systems.low_thrust` (``RocketTwoBody``: Kepler's problem with a
rocket, in AU and μ_sun = 1); the published problem and its reference solution are
:mod:`mech_envs.systems.rendezvous_reference` (stored: :mod:`mech_envs.systems.rendezvous_solution`); this module
holds the task, written once (:mod:`mech_envs.envs.task`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import challenges, validation
from mech_envs.envs.gravitation_common import ThrustTask, capped_thrust
from mech_envs.envs.task import Argument, TaskLayout, fields, pack_record, state_fields, timing
from mech_envs.formula import all_finite, formula, norm3, put3, where
from mech_envs.render.canvas import Canvas
from mech_envs.render.gravitation import CRAFT, GUIDE, SUN, TRAIL
from mech_envs.render.gravitation import TARGET as GREEN
from mech_envs.render.text import draw_legend
from mech_envs.systems import low_thrust_fast as kernels
from mech_envs.systems.gravitation_formulas import conic_elements, too_coarse
from mech_envs.systems.low_thrust import (
    ACCELERATION_UNIT_M_S2,
    G0_M_S2,
    TIME_UNIT_DAYS,
    VELOCITY_UNIT_KM_S,
    RocketTwoBody,
    rocket_rates,
)
from mech_envs.systems.rendezvous_reference import (
    PUBLISHED_OPTIMUM_KG,
    PUBLISHED_RL_KG,
    START,
    TARGET,
    TIME_OF_FLIGHT,
)
from mech_envs.systems.rendezvous_solution import FLOWN_FINAL_MASS_KG

X = state_fields(RocketTwoBody)
U = fields(*RocketTwoBody.control_labels, name="Control")
P = fields(
    "dt",
    "substeps",
    "mu",
    "max_thrust",
    "exhaust_speed",
    "initial_mass_kg",
    "segments",
    *(f"start_{name}" for name in ("x", "y", "z", "vx", "vy", "vz")),
    *(f"target_{name}" for name in ("x", "y", "z", "vx", "vy", "vz")),
    "target_distance",
    "target_speed",
    "launch_position_error",
    "launch_velocity_error",
    "tolerance",
    "constraint_weight",
    "min_radius",
    "max_radius",
    name="Record",
)
# the control steps flown, and the task's reading of the latest state (the reward, terminal,
# info and observe formulas read it rather than computing it again)
M = fields(
    "steps", "position_error", "velocity_error", "arrived", "lost", "is_success", name="Memory"
)
V = fields("energy", ("angular_momentum", 3), name="Invariants")
T = fields("fuel", "terminal", name="Terms")
I = fields(  # noqa: E741
    "mass_kg",
    "position_error",
    "velocity_error",
    "time_days",
    "arrived",
    "lost",
    "is_success",
    name="Info",
)
O = fields("x", "y", "z", "vx", "vy", "vz", "mass", "time", name="Observation")
D = fields("dx", "dy", "dz", "dvx", "dvy", "dvz", name="Draws")

MIN_RADIUS, MAX_RADIUS = 0.1, 10.0  # AU: the craft is lost inside or outside these


def conic_points(state, count: int = 180) -> np.ndarray:
    """(count, 3) points of the Keplerian ellipse (μ = 1) through a state ``(r, v)``, for the picture."""
    r, v = np.asarray(state[:3], float), np.asarray(state[3:6], float)
    h = np.cross(r, v)
    e = np.cross(v, h) - r / np.linalg.norm(r)
    size = np.linalg.norm(e)
    p_hat = e / size if size > 1e-12 else r / np.linalg.norm(r)
    q_hat = np.cross(h / np.linalg.norm(h), p_hat)
    nu = np.linspace(0.0, 2 * np.pi, count)[:, None]
    radius = (h @ h) / (1.0 + min(size, 0.99) * np.cos(nu))
    return radius * (np.cos(nu) * p_hat + np.sin(nu) * q_hat)


def check_state(name, value):
    """A heliocentric ``(x, y, z, vx, vy, vz)`` (AU, AU per time unit) between 0.1 and 10 AU."""
    s = validation.finite_vector(name, value, 6)
    if not MIN_RADIUS < float(np.linalg.norm(s[:3])) < MAX_RADIUS:
        raise ValueError(f"{name} must lie between 0.1 and 10 AU from the Sun, got {value!r}")
    return tuple(float(v) for v in s)


def check_launch_error(name, value):
    """``(position AU, velocity AU per time unit)``, each in [0, 0.01]."""
    s = validation.finite_vector(name, value, 2)
    if not (0.0 <= s[0] <= 0.01 and 0.0 <= s[1] <= 0.01):
        raise ValueError(f"{name} must be two numbers in [0, 0.01], got {value!r}")
    return float(s[0]), float(s[1])


@formula(inline=True)
def errors(x, p):
    """The relative arrival errors of a state, ``|r - r*| / |r*|`` and ``|v - v*| / |v*|``
    (Zavoli & Federici's constraint violations)."""
    dr = norm3(x[X.x] - p[P.target_x], x[X.y] - p[P.target_y], x[X.z] - p[P.target_z])
    dv = norm3(x[X.vx] - p[P.target_vx], x[X.vy] - p[P.target_vy], x[X.vz] - p[P.target_vz])
    return dr / p[P.target_distance], dv / p[P.target_speed]


@formula(inline=True)
def outcome(x, m, p):
    """The task's reading of a state into the memory: errors, arrival, loss, success."""
    m[M.position_error], m[M.velocity_error] = errors(x, p)
    radius = norm3(x[X.x], x[X.y], x[X.z])
    m[M.arrived] = m[M.steps] >= p[P.segments] - 0.5
    m[M.lost] = np.logical_or(radius < p[P.min_radius], radius > p[P.max_radius])
    m[M.is_success] = np.logical_and(
        m[M.arrived] != 0.0,
        np.logical_and(
            m[M.position_error] <= p[P.tolerance], m[M.velocity_error] <= p[P.tolerance]
        ),
    )


class KeplerRendezvousEnv(ThrustTask):
    r"""Zavoli & Federici's mass-optimal low-thrust rendezvous from the Earth to Mars in 348.79 days.

    ## Description
    A 1000 kg spacecraft with a 0.5 N, 2000 s electric thruster leaves the Earth's heliocentric
    state and must arrive at Mars's position *and* velocity after exactly 348.79 days,
    spending as little propellant as possible: the benchmark problem of Zavoli & Federici (2021),
    whose numbers (start, target, time) are their data file ``missions/Earth_Mars.dat``.  The
    motion is Kepler's problem in three dimensions with a rocket whose mass is part of the state:

        r' = v,   v' = -μ r / |r|³ + T / m,   m' = -|T| / (Isp g0),

    in units where μ_sun = 1: length AU (Zavoli & Federici's 1.496·10⁸ km), time
    ``sqrt(AU³/μ)`` = 58.1337 days (one year / 2π; the time of flight 5.99979199 is 348.79 days),
    velocity 29.7845 km/s, acceleration 5.92991·10⁻³ m/s², mass the initial mass (m = 1 at the
    start).  The thrust bound in these units is ``T_max / (m0 · μ/AU²)`` = 0.5 N / (1000 kg ·
    5.92991·10⁻³ m/s²) = 0.0843182 and the exhaust speed ``Isp g0 / (AU/TU)`` = 2000 s ·
    9.80665 m/s² / 29.7845 km/s = 0.658507 (:mod:`mech_envs.systems.low_thrust` converts them).

    The episode is ``segments`` (40, as Zavoli & Federici) equal segments of constant thrust, one a
    step of ``dt`` = 5.99979199 / 40 (8.72 days), each integrated by ``substeps`` RK4 steps; the
    time of flight is ``segments · dt``.  ``info["mass_kg"]`` is the mass at every step.
    Yardsticks, in final mass: Zavoli & Federici's indirect-method optimum arrives with
    **599.97 kg**, their PPO agent (an impulsive Sims-Flanagan model, the constraint met to 10⁻³)
    with **600.23 kg**.  This project's optimum of the very same equations, by direct multiple
    shooting with IPOPT (:mod:`mech_envs.systems.rendezvous_reference`; each solution flown again by
    SciPy's DOP853), is **603.45 kg** on the env's 40 segments and **603.91 kg** on 400: 0.58 %
    and 0.66 % *above* the published optimum, so that 599.97 kg is not the optimum of these
    equations and constants (their trajectory, whose thrust differentiated from their data file
    and flown bang-bang here reaches Mars to 3·10⁻³ with ≈ 600.5 kg, is feasible; the solver
    started from it converges to the same 603.45 kg as from a plain interpolation).  The classical
    reference (:class:`~mech_envs.controllers.RendezvousTracking`) tracks the stored 40-segment
    optimum in closed loop: on seeds 0-49 it arrives within tolerance every time with
    **603.21-603.45 kg** (603.45 kg from the exact start); on the Randomized rung (thrust bound
    ±5 %, the optimum for each episode's bound interpolated in a stored family) 50/50 with
    599.3-607.0 kg; on the Noisy rung 0/50 — the easy challenge's observation noise (σ = 0.005 AU
    and 0.005 · 29.8 km/s a step, 0.0025 of the observation bound) exceeds the tolerance, and the
    tracker does not filter.

    The project's agent is far from these yet: PPO with ``training/hyperparams/ppo.yml``'s entry,
    one seed, 1.02M steps (7.5 min on two shared cores; ``python -m training.train --env
    mech_envs/KeplerRendezvous-v0 --timesteps 1024000``), arrives on seeds 1000-1049 with
    **480.3 kg** and relative errors of 1.8·10⁻² in position and 2.1·10⁻² in velocity (0/50 within
    tolerance); Zavoli & Federici trained theirs for 48M steps.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: the thrust force ``T = T_max · â · min(|action|, 1)`` — the
    direction and the throttle — in the inertial ecliptic (J2000) axes, as Zavoli & Federici's.

    | Num | Action | Unit |
    |-----|--------|------|
    | 0-2 | thrust along x, y, z / T_max | N / N |

    ## Observation Space
    ``Box(-2, 2, (8,), float32)``: Zavoli & Federici's observation (clipped).

    | Num | Observation | Unit |
    |-----|-------------|------|
    | 0-2 | position x, y, z | AU |
    | 3-5 | velocity vx, vy, vz | AU / time unit (29.7845 km/s) |
    | 6 | mass / initial mass | 1 |
    | 7 | time / (segments · dt): the segments flown / segments | 1 |

    ## Rewards
    Zavoli & Federici's: the propellant fraction spent each step, and at the end the terminal
    constraint's violation beyond the tolerance,
    ``r = (m' - m) / m0 - constraint_weight · max(0, max(e_r, e_v) - tolerance) · [end]``, with
    ``e_r = |r - r*| / |r*|`` and ``e_v = |v - v*| / |v*|`` (``info["position_error"]``,
    ``info["velocity_error"]``).  The fuel terms sum to ``m_f / m0 - 1``: the return of a rendezvous
    within tolerance is its final mass fraction less one (-0.3965 for the 40-segment optimum).

    ## Starting State
    The Earth's state of ``start_state`` (Earth_Mars.dat's first row) with a launch error drawn
    uniformly in ``±launch_error``, position (AU) and velocity (AU per time unit) componentwise
    (default 10⁻⁵ AU = 1496 km and 10⁻⁴ = 2.98 m/s; ``launch_error=(0, 0)`` is the published
    problem exactly), mass 1.

    ## Episode End
    Terminated at arrival, after ``segments`` steps (``info["arrived"]``), when the craft is lost
    (r < 0.1 AU or r > 10 AU, ``info["lost"]``), or on numerical trouble (a non-finite state, or
    an RK4 substep spanning more than a radian of the orbit at the closest approach within the
    step: ``info["numerical_error"]``).  ``info["is_success"]``: arrived with both relative errors
    within ``tolerance`` (10⁻³, Zavoli & Federici's final ε: 1.65·10⁻³ AU = 247,000 km and 22 m/s).
    ``gym.make`` truncates at 40 steps, which never comes first with the default ``segments``.

    ``info`` carries the specific orbital energy and angular momentum and their drifts (changed by
    thrust; conserved without it, and the mass with them: tests/test_kepler_rendezvous.py).

    ## Arguments
    {arguments}

    ## Version History
    * v0: initial version.

    ## References
    A. Zavoli & L. Federici, "Reinforcement Learning for Robust Trajectory Design of Interplanetary
    Missions", *J. Guidance, Control, and Dynamics* 44(8) (2021), doi 10.2514/1.G005794;
    their code and data: github.com/LorenzoFederici/RobustTrajectoryDesignbyRL (missions/
    Earth_Mars.dat, gym-lowthrust).  J. T. Betts, *Practical Methods for Optimal Control Using
    Nonlinear Programming* (direct shooting); Goldstein, *Classical Mechanics* §3.7 (the Kepler
    problem).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/KeplerRendezvous-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, round(info["mass_kg"], 3)
    ((8,), (3,), 1000.0)
    >>> obs, reward, terminated, truncated, info = env.step([0.0, 1.0, 0.0])
    >>> round(info["mass_kg"], 2), round(info["time_days"], 3), terminated
    (980.79, 8.72, False)
    """

    observation_bound = 2.0
    arguments = (
        Argument("max_thrust_n", 0.5, "thrust at ``|action| >= 1``, N", validation.at_least_zero),
        Argument("specific_impulse_s", 2000.0, "specific impulse, s", validation.greater_than_zero),
        Argument("initial_mass_kg", 1000.0, "initial mass, kg", validation.greater_than_zero),
        Argument(
            "segments",
            40,
            "equal segments (control steps) of the fixed time of flight ``segments · dt``",
            validation.integer(1, 10_000),
        ),
        Argument(
            "start_state",
            START,
            "(r AU, v AU/time unit) at the start",
            check_state,
            "the Earth (Earth_Mars.dat)",
        ),
        Argument(
            "target_state",
            TARGET,
            "(r AU, v AU/time unit) to arrive at",
            check_state,
            "Mars (Earth_Mars.dat)",
        ),
        Argument(
            "launch_error",
            (1e-5, 1e-4),
            "uniform launch error: position AU, velocity AU/time unit, per component",
            check_launch_error,
        ),
        Argument(
            "tolerance",
            1e-3,
            "success tolerance of the relative position and velocity errors",
            validation.greater_than_zero,
        ),
        Argument(
            "constraint_weight",
            50.0,
            "reward per unit of constraint violation beyond the tolerance",
            validation.at_least_zero,
        ),
        Argument(
            "dt",
            TIME_OF_FLIGHT / 40,
            "segment length, time units of 58.1337 d (8.72 d; 40 of them are 348.79 d)",
            validation.greater_than_zero,
            "5.99979199 / 40",
        ),
        timing(1.0)[1],  # substeps
    )
    challenge_ranges = challenges.presets(max_thrust_n=challenges.around(0.5, 0.02, 0.05, 0.1))
    test_widths = {"max_thrust_n": 0.15}
    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        draws=D,
        booleans=("arrived", "lost", "is_success"),
    )

    #: the picture's frame rate is ``playback_speed / dt``: 15 segments a second
    playback_speed = 15 * TIME_OF_FLIGHT / 40
    time_unit = f"× {TIME_UNIT_DAYS:.2f} d"
    velocity_unit_km_s = VELOCITY_UNIT_KM_S
    published_optimum_kg, published_rl_kg = PUBLISHED_OPTIMUM_KG, PUBLISHED_RL_KG

    def setup(self, render_mode):
        self.set_derived()
        self.start_env(RocketTwoBody(self.mu, self.exhaust_speed), render_mode)
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (O._size,), dtype=np.float32)
        self.start, self.target = self.start_state, self.target_state

    @staticmethod
    def derived(a):
        """The record's entries derived from the arguments ``a`` (name -> value, or arrays of rows'
        values: mech_envs.variation): the thrust bound and exhaust speed in the task's units
        (:func:`~mech_envs.systems.low_thrust.thrust_unit`,
        :func:`~mech_envs.systems.low_thrust.exhaust_speed_unit`, on arrays), the start's and
        target's components, the target's distance and speed, the launch errors."""
        start = np.asarray(a["start_state"], dtype=np.float64).T
        target = np.asarray(a["target_state"], dtype=np.float64).T
        error = np.asarray(a["launch_error"], dtype=np.float64).T
        with np.errstate(divide="ignore", over="ignore"):
            max_thrust = a["max_thrust_n"] / (a["initial_mass_kg"] * ACCELERATION_UNIT_M_S2)
            exhaust_speed = a["specific_impulse_s"] * G0_M_S2 / (1000.0 * VELOCITY_UNIT_KM_S)
        # extreme but valid arguments can overflow in the task's units: say which arguments
        if not np.all(np.isfinite(max_thrust)):
            raise ValueError(
                f"the thrust bound max_thrust_n / initial_mass_kg is not a finite number for "
                f"max_thrust_n {a['max_thrust_n']!r} and initial_mass_kg {a['initial_mass_kg']!r}"
            )
        if not np.all(np.isfinite(exhaust_speed) & (exhaust_speed > 0)):  # over- or underflow
            raise ValueError(
                "the exhaust speed specific_impulse_s · g0 is not a finite number > 0 for "
                f"specific_impulse_s {a['specific_impulse_s']!r}"
            )
        out = {
            "mu": 1.0,
            "max_thrust": max_thrust,
            "exhaust_speed": exhaust_speed,
            "time_of_flight": a["dt"] * a["segments"],
            "target_distance": np.sqrt(target[0] ** 2 + target[1] ** 2 + target[2] ** 2),
            "target_speed": np.sqrt(target[3] ** 2 + target[4] ** 2 + target[5] ** 2),
            "launch_position_error": error[0],
            "launch_velocity_error": error[1],
            "min_radius": MIN_RADIUS,
            "max_radius": MAX_RADIUS,
        }
        for k, name in enumerate(("x", "y", "z", "vx", "vy", "vz")):
            out[f"start_{name}"], out[f"target_{name}"] = start[k], target[k]
        return out

    def draw(self, rng):
        # six uniforms in [-1, 1): the launch error's components, in units of launch_error
        return tuple(2.0 * rng.random() - 1.0 for _ in range(6))

    def errors(self, state: np.ndarray):
        """The relative arrival errors ``(e_r, e_v)`` of state(s) (..., 7)."""
        return tuple(np.asarray(e) for e in errors(np.moveaxis(state, -1, 0), pack_record(self)))

    # ----- the formulas ---------------------------------------------------------------------------
    @staticmethod
    @formula
    def control(x, a, p, u):
        bx, by, bz, _ = capped_thrust(a)
        put3(u, U.thrust_x, bx * p[P.max_thrust], by * p[P.max_thrust], bz * p[P.max_thrust])

    @staticmethod
    @formula
    def advance(x, u, p):
        kernels.rocket_columns(x, u, p[P.mu], p[P.exhaust_speed], p[P.dt, 0], int(p[P.substeps, 0]))

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        (
            dx[X.x],
            dx[X.y],
            dx[X.z],
            dx[X.vx],
            dx[X.vy],
            dx[X.vz],
            dx[X.mass],
        ) = rocket_rates(
            x[X.x],
            x[X.y],
            x[X.z],
            x[X.vx],
            x[X.vy],
            x[X.vz],
            x[X.mass],
            u[U.thrust_x],
            u[U.thrust_y],
            u[U.thrust_z],
            p[P.mu],
            p[P.exhaust_speed],
        )

    @staticmethod
    @formula
    def numerically_bad(x, p):
        """Non-finite, no mass left, or an RK4 substep spanning more than a radian of the local
        orbital angle at the closest approach to the Sun (above the loss radius) within the step."""
        ok = all_finite(x)
        closest = conic_elements(
            where(ok, x[X.x], 1.0),
            where(ok, x[X.y], 1.0),
            where(ok, x[X.z], 1.0),
            where(ok, x[X.vx], 1.0),
            where(ok, x[X.vy], 1.0),
            where(ok, x[X.vz], 1.0),
            p[P.mu],
            p[P.dt],
        ).closest
        coarse = too_coarse(
            np.maximum(closest, p[P.min_radius]), p[P.mu], p[P.dt] / p[P.substeps], 1.0
        )
        empty = np.logical_not(where(ok, x[X.mass], 1.0) > 0.0)
        return np.logical_or(np.logical_or(np.logical_not(ok), coarse), empty)

    @staticmethod
    @formula
    def begin(x, m, p):
        m[M.steps] = 0.0
        outcome(x, m, p)

    @staticmethod
    @formula
    def remember(x0, x, a, m, p):
        m[M.steps] = m[M.steps] + 1.0
        outcome(x, m, p)

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        terms[T.fuel] = x[X.mass] - x0[X.mass]
        ended = np.logical_or(m[M.arrived] != 0.0, m[M.lost] != 0.0)
        violation = np.maximum(
            np.maximum(m[M.position_error], m[M.velocity_error]) - p[P.tolerance], 0.0
        )
        terms[T.terminal] = -p[P.constraint_weight] * where(ended, violation, 0.0)

    @staticmethod
    @formula
    def terminal(x, m, p):
        return np.logical_or(m[M.arrived] != 0.0, m[M.lost] != 0.0)

    @staticmethod
    @formula
    def invariants(x, p, v):
        r = norm3(x[X.x], x[X.y], x[X.z])
        speed2 = (x[X.vx] * x[X.vx] + x[X.vy] * x[X.vy]) + x[X.vz] * x[X.vz]
        v[V.energy] = 0.5 * speed2 - p[P.mu] / r
        put3(
            v,
            V.angular_momentum,
            x[X.y] * x[X.vz] - x[X.z] * x[X.vy],
            x[X.z] * x[X.vx] - x[X.x] * x[X.vz],
            x[X.x] * x[X.vy] - x[X.y] * x[X.vx],
        )

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.mass_kg] = x[X.mass] * p[P.initial_mass_kg]
        i[I.position_error], i[I.velocity_error] = m[M.position_error], m[M.velocity_error]
        i[I.time_days] = m[M.steps] * p[P.dt] * TIME_UNIT_DAYS
        i[I.arrived], i[I.lost], i[I.is_success] = m[M.arrived], m[M.lost], m[M.is_success]

    @staticmethod
    @formula
    def observe(x, m, p, o):
        o[O.x], o[O.y], o[O.z] = x[X.x], x[X.y], x[X.z]
        o[O.vx], o[O.vy], o[O.vz] = x[X.vx], x[X.vy], x[X.vz]
        o[O.mass] = x[X.mass]
        o[O.time] = m[M.steps] / p[P.segments]

    @staticmethod
    @formula
    def initial_state(d, p, x):
        e, w = p[P.launch_position_error], p[P.launch_velocity_error]
        put3(
            x,
            X.x,
            p[P.start_x] + e * d[D.dx],
            p[P.start_y] + e * d[D.dy],
            p[P.start_z] + e * d[D.dz],
        )
        put3(
            x,
            X.vx,
            p[P.start_vx] + w * d[D.dvx],
            p[P.start_vy] + w * d[D.dvy],
            p[P.start_vz] + w * d[D.dvz],
        )
        x[X.mass] = 1.0

    # ----- the picture ----------------------------------------------------------------------------
    def trail_point(self, state):
        return state[..., :3].copy()

    def render_frame(self, state):
        canvas = Canvas(400, 400, extent=1.25 * max(self.target_distance, 1.0))
        canvas.polyline(conic_points(self.start)[:, :2], GUIDE, 2.0)
        canvas.polyline(conic_points(self.target)[:, :2], GREEN, 2.0)
        trail = self.trail()
        if len(trail) > 1:
            canvas.polyline(trail[:, :2], TRAIL, 2.0)
        canvas.disc(np.zeros(2), 9, SUN)
        canvas.disc(np.asarray(self.target[:2]), 6, GREEN)
        canvas.disc(np.asarray(state[:2]), 5, CRAFT)
        draw_legend(
            canvas.image,
            [(GUIDE, "Earth's orbit"), (GREEN, "Mars's orbit, Mars at arrival"), (TRAIL, "trail")],
        )
        return canvas.image

    def caption_numbers(self, state, memory):
        e_r, e_v = (float(e) for e in self.errors(np.asarray(state)))
        return [
            f"mass {float(state[6]) * self.initial_mass_kg:7.2f} kg  (published optimum "
            f"{PUBLISHED_OPTIMUM_KG}, 40-segment {FLOWN_FINAL_MASS_KG:.2f})",
            f"to Mars: |Δr|/|r*| {e_r:.2e}  |Δv|/|v*| {e_v:.2e}  (tolerance {self.tolerance:g})",
        ]
