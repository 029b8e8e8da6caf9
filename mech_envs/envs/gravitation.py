"""The gravitation tasks: KeplerTransfer-v0 and ThreeBodyStationKeeping-v0.

The physics is :mod:`mech_envs.systems.gravitation` (``TwoBody``, ``NBody``); this module holds only
the tasks.  Both steer a spacecraft by a thrust acceleration whose magnitude is at most
``max_thrust``; both count the Δv spent (``info["delta_v"]``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from mech_envs import arrays, validation
from mech_envs import fast as fast_path
from mech_envs.envs.base import MechEnv
from mech_envs.envs.compiled import CompiledStep, Layout
from mech_envs.render.gravitation import draw_heliocentric, draw_synodic, ellipse_points
from mech_envs.systems.gravitation import (
    PLANETS,
    NBody,
    TwoBody,
    collinear_lagrange_points,
    elements_from_state,
    hohmann_delta_v,
    conic,
    state_from_elements,
    step_too_coarse,
)


def _contiguous(x: np.ndarray) -> np.ndarray:
    """A C-contiguous copy of a (..., 3) slice of the state, for arithmetic on it: numpy runs an
    elementwise operation on a (4096, 3) slice of a (4096, 6) array as 4096 inner loops of 3
    (measured 45 µs for ``r * r``), on a contiguous array as one loop (a few µs); the bits are the same."""
    return np.ascontiguousarray(x)


class _ThrustTask(MechEnv):
    """Shared: thrust of magnitude ``max_thrust · min(|action|, 1)``, Δv bookkeeping, a render trail."""

    trail_length = 300

    def thrust_fraction(self, action: np.ndarray) -> np.ndarray:
        """``|thrust| / max_thrust`` of a clipped action: ``min(|action|, 1)`` (...,)."""
        return np.minimum(arrays.norm(action), 1.0)

    def scaled_action(self, action: np.ndarray) -> np.ndarray:
        """The action with its norm capped at 1: the thrust direction times ``thrust_fraction``."""
        norm = arrays.norm(action)[..., None]
        return action / np.maximum(norm, 1.0)

    def initial_memory(self, state):
        return {"delta_v": np.zeros(state.shape[:-1])}

    def record_action(self, memory, action):
        """The Δv of the step, ``max_thrust · min(|action|, 1) · dt``, added up per episode."""
        return {**memory, "delta_v": memory["delta_v"] + self.max_thrust * self.thrust_fraction(action) * self.dt}

    def trail_point(self, state: np.ndarray) -> np.ndarray:
        """The picture's point(s) (..., 3) of state(s) (..., n)."""
        raise NotImplementedError

    def trail(self) -> np.ndarray:
        """The recent trail points (k, 3) of this env's episode (:meth:`MechEnv.trail_states`, mapped to
        picture points only when a frame is drawn: the synodic mapping cost ~25 µs a step)."""
        states = self.trail_states()
        return self.trail_point(states) if len(states) else np.zeros((0, 3))


class KeplerTransferEnv(_ThrustTask):
    r"""Low-thrust transfer between heliocentric orbits, by default from Earth's orbit to Mars's.

    ## Description
    A spacecraft of negligible mass moves about the Sun under the relative two-body equation (the
    notes' eq. 5; the notes' "add equations (4)" should read *subtract*) plus its thrust ``a``:

        r' = v,   v' = -γ r / |r|³ + a,   γ = 4π² AU³/yr²,

    in AU and years, so that ``P² = a³`` (Kepler's third law).  Thrust changes the osculating
    elements; the task is to reach the target's semi-major axis and eccentricity (orientation and
    phase are free).  The thruster is weak — ``max_thrust = 1 AU/yr²`` is 1.5·10⁻⁴ m/s², an ion
    engine — so the transfer is a spiral over a few revolutions.  The two-impulse Hohmann-type
    transfer (``info["hohmann_delta_v"]``, 1.160 AU/yr = 5.50 km/s for the defaults) is the
    impulsive benchmark; a continuous-thrust spiral needs somewhat more.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: thrust in the craft's local frame, ``a = max_thrust · â · min(|action|, 1)``.

    | Num | Action | Unit |
    |-----|--------|------|
    | 0 | radial (away from the Sun, in the ecliptic) / max_thrust | AU/yr² / AU/yr² |
    | 1 | along-track (ẑ × radial) / max_thrust | AU/yr² / AU/yr² |
    | 2 | normal to the ecliptic (ẑ) / max_thrust | AU/yr² / AU/yr² |

    ## Observation Space
    ``Box(-10, 10, (9,), float32)`` (clipped), in the same local frame, with ``a*, e*`` the target
    elements and ``v* = sqrt(γ / a*)``:

    | Num | Observation |
    |-----|-------------|
    | 0 | ρ / a* - 1 (ρ: distance from the Sun in the ecliptic) |
    | 1 | z / a* |
    | 2-4 | radial, along-track, normal velocity / v* |
    | 5 | a* / a - 1 = a* (2/r - v²/γ) - 1 (finite for any orbit, 0 on target) |
    | 6 | e - e* |
    | 7-8 | eccentricity vector, radial and along-track components (the orbital phase) |

    ## Rewards
    Potential-based shaping toward the target minus fuel, with terminal terms:
    ``r = Φ(s') - Φ(s) - fuel_weight · Δv_step + success_bonus · [success] - failure_penalty · [failure]``,
    ``Φ = -shaping_scale (|a*/a - 1| + |e - e*|)``, ``Δv_step = |a| dt`` (AU/yr).  The failure
    penalty (10) exceeds the largest fuel cost an episode can still incur (5 yr · 1 AU/yr² · 1 = 5).

    ## Starting State
    On the start orbit (default circular, a = 1 AU) in the ecliptic, at a uniformly random phase.

    ## Episode End
    Terminated on success (``|a - a*| < a_tolerance`` and ``|e - e*| < e_tolerance``,
    ``info["is_success"]``), on falling into the Sun (r < 0.05 AU), on escaping (r > 20 AU), or on
    numerical trouble: a non-finite state or an RK4 step spanning more than one radian of the local
    orbital angle, ``(dt / substeps) sqrt(γ / r³) > 1`` (``info["numerical_error"]``; raise
    ``substeps`` for close solar passes).  Truncated after 500 steps (5 yr).

    ``info`` carries the specific energy, angular momentum and eccentricity vector and their drifts
    since reset (changed by thrust; conserved without it: 9·10⁻¹² relative energy drift over the
    500 uncontrolled steps).  A drift is relative to the start value with a 10⁻¹² floor, so the
    drift of a vector that starts at zero (the eccentricity vector of the circular start orbit) is
    not meaningful; read the absolute values instead.  The picture shows the start orbit (grey), the
    target ellipse (green, periapsis drawn along x: its orientation is free), the osculating orbit
    (blue), the trail (pink) and the craft (red).

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | start_orbit | (1.0, 0.0) | (a AU, e) of the start orbit, periapsis at a random angle |
    | target_orbit | Mars (1.5237, 0.093) | (a AU, e) to reach; named presets in ``PLANETS`` |
    | gamma | 4π² | G M_sun, AU³/yr² |
    | max_thrust | 1.0 | AU/yr² at ``|action| >= 1`` (1 AU/yr² = 1.50·10⁻⁴ m/s²) |
    | a_tolerance, e_tolerance | 0.01, 0.01 | success tolerances (AU, 1) |
    | shaping_scale | 10 | weight of the distance to the target elements |
    | fuel_weight | 1.0 | reward per AU/yr of Δv |
    | success_bonus, failure_penalty | 10, 10 | terminal rewards |
    | dt, substeps | 0.01, 10 | control period (yr), RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    The course notes §4.1 (eq. 5, Kepler's laws, the planets' eccentricities); Danby, *Fundamentals
    of Celestial Mechanics* ch. 6; Vallado, *Fundamentals of Astrodynamics* §6.3 (Hohmann);
    Standish, JPL mean elements (semi-major axes).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/KeplerTransfer-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, round(info["hohmann_delta_v"], 3)
    ((9,), (3,), 1.16)
    >>> obs, reward, terminated, truncated, info = env.step([0.0, 1.0, 0.0])
    >>> round(info["delta_v"], 3), terminated
    (0.01, False)
    """

    #: the task helpers its hooks call: the compiled step stands for them too
    compiled_helpers = ("thrust_fraction", "scaled_action", "local_frame", "conic", "distance_to_target", "potential", "outcome")

    observation_bound = 10.0
    sun_radius = 0.05
    escape_radius = 20.0

    def __init__(self, start_orbit=(1.0, 0.0), target_orbit=PLANETS["mars"], gamma: float = 4 * np.pi**2, max_thrust: float = 1.0,
                 a_tolerance: float = 0.01, e_tolerance: float = 0.01, shaping_scale: float = 10.0, fuel_weight: float = 1.0,
                 success_bonus: float = 10.0, failure_penalty: float = 10.0, dt: float = 0.01, substeps: int = 10,
                 render_mode: str | None = None):
        self.start_orbit = self._orbit("start_orbit", start_orbit)
        self.target_orbit = self._orbit("target_orbit", target_orbit)
        self.max_thrust = validation.positive("max_thrust", max_thrust, allow_zero=True)
        self.a_tolerance = validation.positive("a_tolerance", a_tolerance)
        self.e_tolerance = validation.positive("e_tolerance", e_tolerance)
        self.shaping_scale = validation.positive("shaping_scale", shaping_scale, allow_zero=True)
        self.fuel_weight = validation.positive("fuel_weight", fuel_weight, allow_zero=True)
        self.success_bonus = validation.positive("success_bonus", success_bonus, allow_zero=True)
        self.failure_penalty = validation.positive("failure_penalty", failure_penalty, allow_zero=True)
        super().__init__(TwoBody(gamma), dt=dt, substeps=substeps, max_control=self.max_thrust, render_mode=render_mode)
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (9,), dtype=np.float32)
        a_star = self.target_orbit[0]
        self.speed_scale = np.sqrt(self.system.gamma / a_star)
        r1, e1 = self.start_orbit
        # the impulsive benchmark is defined from a circular start orbit inside the target's periapsis
        outward = e1 == 0 and r1 < a_star * (1 - self.target_orbit[1])
        self.hohmann_delta_v = hohmann_delta_v(r1, *self.target_orbit, gamma=self.system.gamma) if outward else float("nan")

    @staticmethod
    def _orbit(name, orbit):
        a, e = validation.finite_vector(name, orbit, 2)
        if not (KeplerTransferEnv.sun_radius < a * (1 - e) and a * (1 + e) < KeplerTransferEnv.escape_radius and 0 <= e < 1):
            raise ValueError(f"{name} must be (a, e) with 0 <= e < 1 and the orbit between 0.05 and 20 AU, got {orbit!r}")
        return float(a), float(e)

    # ----- the craft's local frame, batched ------------------------------------------------
    def local_frame(self, state: np.ndarray):
        """Unit vectors radial (in the ecliptic), along-track (ẑ x radial), normal (ẑ), (..., 3) each;
        once per state (:meth:`MechEnv.derived`): ``observe`` needs it, and ``control`` on the next step."""
        return self.derived("local_frame", state, self._local_frame)

    @staticmethod
    def _local_frame(state: np.ndarray):
        # radial = (x, y, 0) / ρ ((1, 0, 0) at ρ = 0), along = ẑ x radial = (-radial_y, radial_x, 0),
        # written per component: on (B, 3) arrays the vector forms cost a dozen numpy calls more
        x, y = state[..., 0], state[..., 1]
        rho = np.sqrt(x * x + y * y)
        axis = rho > 0
        safe = np.where(axis, rho, 1.0)
        radial, along = np.zeros(state.shape[:-1] + (3,)), np.zeros(state.shape[:-1] + (3,))
        radial[..., 0], radial[..., 1] = np.where(axis, x / safe, 1.0), np.where(axis, y / safe, 0.0)
        along[..., 0], along[..., 1] = -radial[..., 1], radial[..., 0]
        normal = np.broadcast_to(np.array([0.0, 0.0, 1.0]), radial.shape)
        return radial, along, normal

    def conic(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """The osculating conic of state(s) (:func:`~mech_envs.systems.gravitation.conic`), once per
        state (:meth:`MechEnv.derived`): observe, reward (of both states), outcome and numerically_bad read it."""
        return self.derived("conic", state, lambda s: conic(s[..., :3], s[..., 3:], self.system.gamma, self.dt))

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        return self.system.invariants(state, osculating=self.conic(state))  # the step's conic, not a second one

    def distance_to_target(self, state: np.ndarray, osculating=None):
        """``|a*/a - 1|`` and ``|e - e*|``; ``a*/a = a* (2/r - v²/γ)`` is finite for every orbit."""
        c = self.conic(state) if osculating is None else osculating
        v = _contiguous(state[..., 3:])
        inverse_a = 2.0 / c["r"] - arrays.dot(v, v) / self.system.gamma
        return np.abs(self.target_orbit[0] * inverse_a - 1.0), np.abs(c["e"] - self.target_orbit[1])

    def potential(self, state: np.ndarray, osculating=None) -> np.ndarray:
        da, de = self.distance_to_target(state, osculating)
        return -self.shaping_scale * (da + de)

    def outcome(self, state: np.ndarray, osculating=None) -> dict[str, np.ndarray]:
        """The task's reading of state(s): osculating ``a`` and ``e``, and ``is_success``,
        ``fell_into_sun``, ``escaped``, batched.  :meth:`update_memory` keeps it in the episode memory,
        so that :meth:`is_terminal` and :meth:`task_info` read it instead of computing it again."""
        c = self.conic(state) if osculating is None else osculating
        a, e = c["a"], c["e"]
        success = (np.abs(a - self.target_orbit[0]) < self.a_tolerance) & (np.abs(e - self.target_orbit[1]) < self.e_tolerance)
        # inside the Sun's floor now or on a conic that plunges below it before the next step
        sun = c["closest"] < self.sun_radius
        return {"a": a, "e": e, "is_success": success, "fell_into_sun": sun, "escaped": c["r"] > self.escape_radius}

    # ----- hooks ---------------------------------------------------------------------------
    def sample_state(self, rng):
        return self.sample_states([rng])[0]

    def sample_states(self, rngs):
        # per row the periapsis argument and the true anomaly; the orbits for all rows at once (a
        # truncation resets every row of a vector env on the same step)
        a, e = self.start_orbit
        draws = np.array([(rng.uniform(0, 2 * np.pi), rng.uniform(0, 2 * np.pi)) for rng in rngs]).reshape(len(rngs), 2)
        compiled = self._compiled  # the episode's compiled step, if any: the same arithmetic (the numpy below is its reference)
        if compiled is not None:
            from mech_envs.envs import gravitation_fast

            return gravitation_fast.kepler_transfer_states(draws, compiled.parameters)
        omega, nu = draws.T
        return state_from_elements(a, e, periapsis_argument=omega, true_anomaly=nu, gamma=self.system.gamma)

    def observe(self, state):
        radial, _, _ = self.local_frame(state)
        cos, sin = radial[..., 0], radial[..., 1]  # the along-track direction is (-sin, cos, 0)
        x, y, z = state[..., 0], state[..., 1], state[..., 2]
        vx, vy, vz = state[..., 3], state[..., 4], state[..., 5]
        a_star, e_star = self.target_orbit
        c = self.conic(state)
        inverse_a = 2.0 / c["r"] - ((vx * vx + vy * vy) + vz * vz) / self.system.gamma
        ex, ey = c["e_vec"][..., 0], c["e_vec"][..., 1]
        # the table above, per component (projections on the local frame written out: fewer numpy calls)
        out = np.empty(state.shape[:-1] + (9,))
        out[..., 0] = (x * cos + y * sin) / a_star - 1.0
        out[..., 1] = z / a_star
        out[..., 2] = (vx * cos + vy * sin) / self.speed_scale
        out[..., 3] = (vy * cos - vx * sin) / self.speed_scale
        out[..., 4] = vz / self.speed_scale
        out[..., 5] = a_star * inverse_a - 1.0
        out[..., 6] = c["e"] - e_star
        out[..., 7] = ex * cos + ey * sin
        out[..., 8] = ey * cos - ex * sin
        return out

    def control(self, action, state):
        radial, along, normal = self.local_frame(state)
        a = self.scaled_action(action) * self.max_thrust
        return a[..., :1] * radial + a[..., 1:2] * along + a[..., 2:3] * normal

    def reward(self, previous, state, action):
        osculating = self.conic(state)
        shaping = self.potential(state, osculating) - self.potential(previous)
        fuel = -self.fuel_weight * self.max_thrust * self.thrust_fraction(action) * self.dt
        out = self.outcome(state, osculating)
        terminal = self.success_bonus * out["is_success"] - self.failure_penalty * (out["fell_into_sun"] | out["escaped"])
        return shaping + fuel + terminal, {"shaping": shaping, "fuel": fuel, "terminal": terminal}

    def initial_memory(self, state):
        return {**super().initial_memory(state), **self.outcome(state)}

    def update_memory(self, memory, state):
        return {**memory, **self.outcome(state)}

    def is_terminal(self, state, memory):
        return memory["is_success"] | memory["fell_into_sun"] | memory["escaped"]

    def numerically_bad(self, state):
        finite = arrays.all_finite(state)
        state = np.where(finite[..., None], state, 1.0)
        closest = self.conic(state)["closest"]
        return ~finite | step_too_coarse(np.maximum(closest, self.sun_radius), self.system.gamma, self.dt / self.substeps)

    def task_info(self, state, memory, terminated):
        return {"a": memory["a"], "e": memory["e"], "delta_v": memory["delta_v"], "hohmann_delta_v": np.full(np.shape(memory["a"]), self.hohmann_delta_v),
                "is_success": memory["is_success"], "fell_into_sun": memory["fell_into_sun"], "escaped": memory["escaped"]}

    def compiled_step(self):
        if fast_path.numba is None or not self.hooks_as_in(KeplerTransferEnv, *self.compiled_helpers):
            return None
        from mech_envs.envs import gravitation_fast

        return CompiledStep(gravitation_fast.kepler_transfer_step, gravitation_fast.kepler_transfer_begin,
                            [self.system.gamma, self.max_thrust, self.dt, self.substeps, *self.target_orbit, self.a_tolerance,
                             self.e_tolerance, self.shaping_scale, self.fuel_weight, self.success_bonus, self.failure_penalty,
                             self.sun_radius, self.escape_radius, self.speed_scale, self.hohmann_delta_v, self._observation_bound(),
                             *self.start_orbit], KEPLER_TRANSFER_LAYOUT)

    def trail_point(self, state):
        return state[..., :3].copy()

    def render_frame(self, state):
        el = elements_from_state(state, self.system.gamma)
        osculating = None
        if 0 < el["a"] and el["e"] < 1:
            periapsis_angle = float(el["ascending_node"] + el["periapsis_argument"])
            osculating = ellipse_points(float(el["a"]), float(el["e"]), periapsis_angle)
        extent = 1.15 * self.target_orbit[0] * (1 + self.target_orbit[1])
        return draw_heliocentric(state[:3], osculating, self.target_orbit, self.start_orbit, self.trail(), extent)


class _EarthMoonTask(_ThrustTask):
    """Shared by the Earth-Moon tasks: the three-body system with the primaries on their circular
    orbit, thrust along the co-rotating axes, collisions with the primaries, the close-encounter test."""

    observation_bound = 10.0
    primary_radii = (6371.0 / 384400.0, 1737.4 / 384400.0)  # Earth, Moon in units of the separation

    def __init__(self, masses, gravitational_constant, max_thrust, dt, substeps, render_mode):
        system = NBody(masses, gravitational_constant)
        if system.n_bodies != 3 or not (system.masses[0] >= system.masses[1] > 0):
            raise ValueError(f"masses must be (m1, m2, m3) with m1 >= m2 > 0 and m3 >= 0, got {masses!r}")
        self.max_thrust = validation.positive("max_thrust", max_thrust, allow_zero=True)
        super().__init__(system, dt=dt, substeps=substeps, max_control=self.max_thrust, render_mode=render_mode)
        self.mu = system.mass_ratio
        self.mean_motion = float(np.sqrt(system.gravitational_constant * (system.masses[0] + system.masses[1])))
        self.l1 = np.array([collinear_lagrange_points(self.mu)[0], 0.0, 0.0])
        self.moon = np.array([1.0 - self.mu, 0.0, 0.0])  # in the co-rotating frame

    def primaries_state(self, phase) -> np.ndarray:
        """State(s) with the primaries on their circular orbit at ``phase`` (..., batched) and the craft at the origin."""
        r, v = self.system.circular_primaries(1.0, phase)
        craft = np.zeros(r.shape[:-2] + (1, 3))
        return self.system.pack(np.concatenate([r, craft], axis=-2), np.concatenate([v, craft], axis=-2))

    def control(self, action, state):
        axes = self.system.synodic_frame(state)[2]
        return self.max_thrust * np.einsum("...ji,...j->...i", axes, self.scaled_action(action))

    def closest_approaches(self, state):
        """The craft's closest expected approach to the Earth and to the Moon before the next step;
        once per state (:meth:`MechEnv.derived`): numerically_bad, the reward and the memory's
        readings all test for collisions."""
        return self.derived("closest_approaches", state,
                            lambda s: [self.system.conic_about(s, 2, k, self.dt)["closest"] for k in (0, 1)])

    def collided(self, state):
        """Inside a primary now, or on a two-body conic that plunges into it before the next step."""
        earth, moon = self.closest_approaches(state)
        return (earth < self.primary_radii[0]) | (moon < self.primary_radii[1])

    def numerically_bad(self, state):
        """Non-finite, or an RK4 step too coarse for the closest approach to a primary above its
        surface now or within the next step (:func:`step_too_coarse`, a one-radian limit)."""
        finite = arrays.all_finite(state)
        with np.errstate(invalid="ignore", divide="ignore"):  # non-finite rows are flagged anyway
            closest = self.closest_approaches(state)
            h = self.dt / self.substeps
            coarse = np.zeros(finite.shape, dtype=bool)
            for k in (0, 1):
                coarse |= step_too_coarse(np.maximum(closest[k], self.primary_radii[k]), self.system.gm[k], h)
        return ~finite | coarse

    def trail_point(self, state):
        return self.system.to_synodic(state)[..., :3]

    def _compiled_system_parameters(self):
        s = self.system
        cached = getattr(self, "_system_numbers", None)
        if cached is None or cached[0] is not s:  # the system's constants as floats, once per system
            cached = self._system_numbers = (s, (*map(float, s.masses), float(s.gravitational_constant), *map(float, s.gm)))
        return [*cached[1], self.max_thrust, self.dt, self.substeps, *self.primary_radii]


class ThreeBodyStationKeepingEnv(_EarthMoonTask):
    r"""Hold a spacecraft at the Earth-Moon L1 point, a hyperbolic equilibrium, with minimum Δv.

    ## Description
    Three bodies under their mutual gravitation (the notes' eq. 6), integrated in the inertial frame:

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
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | masses | (1 - 0.01215, 0.01215, 0) | Earth, Moon, craft (units of m1 + m2) |
    | gravitational_constant | 1.0 | G in these units |
    | radius | 0.01 | allowed distance from L1 (3844 km) |
    | max_thrust | 0.03 | n² · separation (8.2·10⁻⁵ m/s²) at ``|action| >= 1`` |
    | position_noise, velocity_noise | 1e-3, 1e-3 | initial offset ranges (384 km, 1.0 m/s) |
    | fuel_weight | 0.25 | reward per unit thrust fraction |
    | dt, substeps | 0.05, 10 | control period (≈ 5.2 h), RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version.

    ## References
    The course notes §4.2 (eq. 6); Szebehely, *Theory of Orbits* (1967) ch. 4-5; Koon, Lo, Marsden &
    Ross, *Dynamical Systems, the Three-Body Problem and Space Mission Design* (2011) ch. 2.

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/ThreeBodyStationKeeping-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space.shape, round(info["jacobi_constant"], 3)
    ((6,), (3,), 3.188)
    """

    #: the task helpers its hooks call: the compiled step stands for them too
    compiled_helpers = ("thrust_fraction", "scaled_action", "closest_approaches", "collided", "primaries_state", "offset", "distance",
                        "readings")

    def __init__(self, masses=(1 - 0.01215, 0.01215, 0.0), gravitational_constant: float = 1.0, radius: float = 0.01,
                 max_thrust: float = 0.03, position_noise: float = 1e-3, velocity_noise: float = 1e-3, fuel_weight: float = 0.25,
                 dt: float = 0.05, substeps: int = 10, render_mode: str | None = None):
        self.radius = validation.in_range("radius", radius, 1e-6, 0.1)
        self.position_noise = validation.in_range("position_noise", position_noise, 0.0, self.radius)
        self.velocity_noise = validation.positive("velocity_noise", velocity_noise, allow_zero=True)
        self.fuel_weight = validation.in_range("fuel_weight", fuel_weight, 0.0, 0.5)
        super().__init__(masses, gravitational_constant, max_thrust, dt, substeps, render_mode)
        b = self.observation_bound
        self.observation_space = gym.spaces.Box(-b, b, (6,), dtype=np.float32)

    def offset(self, state: np.ndarray) -> np.ndarray:
        """The craft's co-rotating position and velocity relative to L1 (..., 6), physical units; once
        per state (:meth:`MechEnv.derived`): observe, reward and the memory's readings need it."""
        return self.derived("offset", state, lambda s: self.system.to_synodic(s) - np.concatenate([self.l1, np.zeros(3)]))

    def sample_state(self, rng):
        return self.sample_states([rng])[0]

    def sample_states(self, rngs):
        # per row one call for its seven draws — the phase, the position noise, the velocity noise, as
        # rng.uniform would draw them one after another (it computes low + (high - low) * rng.random())
        # — then the arithmetic and the frame change for all rows at once
        u = np.array([rng.random(7) for rng in rngs]).reshape(len(rngs), 7)
        compiled = self._compiled  # the episode's compiled step, if any: the same arithmetic (the numpy below is its reference)
        if compiled is not None:
            from mech_envs.envs import gravitation_fast

            return gravitation_fast.station_keeping_states(u, compiled.parameters)
        p, w = self.position_noise, self.velocity_noise
        phase = 0.0 + (2 * np.pi - 0.0) * u[:, 0]
        x = self.primaries_state(phase)
        noise = np.concatenate([-p + (p - -p) * u[:, 1:4], self.mean_motion * (-w + (w - -w) * u[:, 4:7])], axis=-1)
        return self.system.from_synodic(x, np.concatenate([self.l1, np.zeros(3)]) + noise)

    def observe(self, state):
        d = self.offset(state)
        return np.concatenate([d[..., :3] / self.radius, d[..., 3:] / (self.radius * self.mean_motion)], axis=-1)

    def distance(self, state):
        return arrays.norm(self.offset(state)[..., :3])

    def reward(self, previous, state, action):
        held = 1.0 - 0.5 * np.minimum(self.distance(state) / self.radius, 1.0)
        fuel = -self.fuel_weight * self.thrust_fraction(action)
        return held + fuel, {"held": held, "fuel": fuel}

    def readings(self, state):
        """The task's reading of state(s), kept in the episode memory by :meth:`update_memory` so that
        :meth:`is_terminal` and :meth:`task_info` read it instead of computing it again."""
        return {"distance_from_l1": self.distance(state), "collided": self.collided(state)}

    def initial_memory(self, state):
        now = self.readings(state)
        return {**super().initial_memory(state), **now, "worst_distance": now["distance_from_l1"]}

    def update_memory(self, memory, state):
        now = self.readings(state)
        return {**memory, **now, "worst_distance": np.maximum(memory["worst_distance"], now["distance_from_l1"])}

    def is_terminal(self, state, memory):
        return (memory["distance_from_l1"] > self.radius) | memory["collided"]

    def task_info(self, state, memory, terminated):
        return {"distance_from_l1": memory["distance_from_l1"], "delta_v": memory["delta_v"], "collided": memory["collided"],
                "is_success": (memory["worst_distance"] <= self.radius) & ~terminated}

    def compiled_step(self):
        if fast_path.numba is None or not self.system.restricted or not self.hooks_as_in(ThreeBodyStationKeepingEnv,
                                                                                          *self.compiled_helpers):
            return None
        from mech_envs.envs import gravitation_fast

        return CompiledStep(gravitation_fast.station_keeping_step, gravitation_fast.station_keeping_begin,
                            [*self._compiled_system_parameters(), float(self.l1[0]), self.radius, self.fuel_weight, self.mean_motion,
                             self._observation_bound(), self.position_noise, self.velocity_noise], STATION_KEEPING_LAYOUT)

    def render_frame(self, state):
        primaries = np.array([[-self.mu, 0.0, 0.0], [1 - self.mu, 0.0, 0.0]])
        return draw_synodic(primaries, self.l1, self.radius, self.system.to_synodic(state)[:3], self.trail())


class ThreeBodyTransferEnv(_EarthMoonTask):
    r"""Steer a low-thrust spacecraft from a high Earth orbit into a bound orbit about the Moon.

    ## Description
    The three-body system of :class:`ThreeBodyStationKeepingEnv` (the notes' eq. 6, integrated in
    the inertial frame, Earth and Moon on their circular orbit, nondimensional units: length
    384,400 km, time 4.348 days).  The craft starts on a circular prograde orbit about the Earth of
    radius ``start_radius`` (0.25 = 96,100 km).  Its Jacobi constant ``C`` (``info``) then lies far
    above ``C(L1) = 3.1883``: the zero-velocity surface seals it in the Earth's realm.  Thrust along the
    co-rotating velocity lowers C at the rate ``dC/dt = -2 ẋ·a``; once C is below C(L1) the neck
    around L1 opens and the chaotic three-body flow can carry the craft into the Moon's realm — a
    low-energy, chaos-assisted route (Koon, Lo, Marsden & Ross 2011, ch. 3; SMART-1, 2003-2004, flew a
    low-thrust version of it).  There, thrust against the Moon-relative velocity makes the craft's
    two-body energy about the Moon negative; raising C above C(L1) as well would close the neck behind
    it for good (the Moon's realm is then sealed by the zero-velocity surface).
    ``max_thrust = 0.1`` (2.7·10⁻⁴ m/s²) is of SMART-1's order.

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
    closer for hundreds of steps — as it is flown; without it PPO (3M steps, 2 seeds) settled on
    doing nothing: returns -1.22 and -1.38 with impulses 0.02 and 0.06, zero action's -1.31.  "Captured" = within
    ``capture_radius`` of the Moon with ε_Moon < 0; holding it for the ``hold_steps`` that success
    needs earns ``capture_reward · hold_steps`` (10).  The failure penalty (25) exceeds all the
    shaping there is to gain from the start orbit (at most 10 · 1.25 toward the Moon plus
    5 · (C0 - C*) ≤ 8.96, i.e. 21.5), so a crash never pays more than coasting on.  The reward is a function of the transition alone;
    the hold counter lives in the episode memory.

    ## Starting State
    Primaries at a uniformly random phase; the craft on the circular Earth orbit of radius
    ``start_radius`` (two-body speed about the Earth) at a uniformly random angle, in the Moon's plane.

    ## Episode End
    Terminated on success (captured for ``hold_steps`` consecutive steps, ``info["is_success"]``), on
    hitting the Earth or the Moon (``info["collided"]``), on escape (more than 3 separations from the
    barycentre) or on numerical trouble (a non-finite state, or an RK4 step spanning more than one
    radian of the orbital angle about a primary: raise ``substeps`` for close passes).  Truncated
    after 4000 steps (80 time units ≈ 348 days; SMART-1's spiral took 14 months).

    ## Arguments
    | Argument | Default | Meaning |
    |----------|---------|---------|
    | masses | (1 - 0.01215, 0.01215, 0) | Earth, Moon, craft (units of m1 + m2) |
    | gravitational_constant | 1.0 | G in these units |
    | start_radius | 0.25 | radius of the initial circular Earth orbit (separation units) |
    | capture_radius | 0.1 | distance from the Moon that counts as arrived (38,440 km) |
    | hold_steps | 100 | consecutive captured steps for success (2 time units ≈ 8.7 days) |
    | max_thrust | 0.1 | n² · separation at ``|action| >= 1`` |
    | shaping_scale | 10 | weight of the distance to the Moon in Φ |
    | jacobi_scale | 5 | weight of the Jacobi constant's excess over ``jacobi_target`` in Φ |
    | jacobi_target | None | C* in Φ; None: halfway between C(L1) and C(L2) |
    | fuel_weight | 1.0 | reward per unit Δv (n · separation = 1.023 km/s) |
    | capture_reward, failure_penalty | 0.1, 25 | reward per captured step; failure penalty |
    | dt, substeps | 0.02, 10 | control period (≈ 2.1 h), RK4 steps per control step |
    | render_mode | None | ``"rgb_array"`` or ``"human"`` |

    ## Version History
    * v0: initial version (unreleased).  2026-12-13: the Jacobi-constant term added to Φ (commit
      6a098a5); results from earlier commits are of the reward without it.

    ## References
    The course notes §4.2 (eq. 6); Szebehely, *Theory of Orbits* (1967) ch. 4 (Jacobi integral,
    zero-velocity surfaces); Koon, Lo, Marsden & Ross (2011) ch. 2-3; Racca et al., "SMART-1 mission
    description", Planet. Space Sci. 50 (2002).

    >>> import gymnasium as gym, mech_envs
    >>> env = gym.make("mech_envs/ThreeBodyTransfer-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, bool(obs[6] > 0)
    ((8,), True)
    """

    #: the task helpers its hooks call: the compiled step stands for them too
    compiled_helpers = ("thrust_fraction", "scaled_action", "closest_approaches", "collided", "primaries_state", "moon_relative",
                        "jacobi_constant", "captured", "is_capture", "escaped", "potential", "readings")

    escape_distance = 3.0

    def __init__(self, masses=(1 - 0.01215, 0.01215, 0.0), gravitational_constant: float = 1.0, start_radius: float = 0.25,
                 capture_radius: float = 0.1, hold_steps: int = 100, max_thrust: float = 0.1, shaping_scale: float = 10.0,
                 jacobi_scale: float = 5.0, jacobi_target: float | None = None,
                 fuel_weight: float = 1.0, capture_reward: float = 0.1, failure_penalty: float = 25.0,
                 dt: float = 0.02, substeps: int = 10, render_mode: str | None = None):
        self.start_radius = validation.in_range("start_radius", start_radius, 0.02, 0.6)
        self.capture_radius = validation.in_range("capture_radius", capture_radius, 0.005, 0.5)
        self.hold_steps = validation.integer_at_least("hold_steps", hold_steps, 1)
        self.shaping_scale = validation.positive("shaping_scale", shaping_scale, allow_zero=True)
        self.jacobi_scale = validation.positive("jacobi_scale", jacobi_scale, allow_zero=True)
        self.fuel_weight = validation.positive("fuel_weight", fuel_weight, allow_zero=True)
        self.capture_reward = validation.positive("capture_reward", capture_reward, allow_zero=True)
        self.failure_penalty = validation.positive("failure_penalty", failure_penalty, allow_zero=True)
        super().__init__(masses, gravitational_constant, max_thrust, dt, substeps, render_mode)
        self.jacobi_l1 = float(self.jacobi_at_rest(self.l1))
        l2 = np.array([collinear_lagrange_points(self.mu)[1], 0.0, 0.0])
        self.jacobi_target = (0.5 * (self.jacobi_l1 + float(self.jacobi_at_rest(l2))) if jacobi_target is None
                              else float(validation.finite_vector("jacobi_target", [jacobi_target], 1)[0]))
        self.observation_space = gym.spaces.Box(-self.observation_bound, self.observation_bound, (8,), dtype=np.float32)

    # ----- the craft relative to the Moon, batched ----------------------------------------
    def jacobi_at_rest(self, point: np.ndarray) -> float:
        """Jacobi constant of a craft at rest at a co-rotating point (``2Ω``)."""
        return self.system.jacobi_constant(self.system.from_synodic(self.primaries_state(0.0), np.concatenate([point, np.zeros(3)])))

    def moon_relative(self, state: np.ndarray):
        """The craft's distance from the Moon and its two-body energy about it, ``½|v - v_M|² - G m2 / d``;
        once per state (:meth:`MechEnv.derived`): the potential (of both states), observe, the reward's
        capture test and the memory's readings need it."""
        return self.derived("moon_relative", state, self._moon_relative)

    def jacobi_constant(self, state: np.ndarray) -> np.ndarray:
        """The craft's Jacobi constant (:meth:`NBody.jacobi_constant`), once per state: the potential
        (of both states) and observe need it."""
        return self.derived("jacobi_constant", state, self.system.jacobi_constant)

    def _moon_relative(self, state: np.ndarray):
        r, v = self.system.positions(state), self.system.velocities(state)
        dr, dv = r[..., 2, :] - r[..., 1, :], v[..., 2, :] - v[..., 1, :]
        d = arrays.norm(dr)
        return d, 0.5 * arrays.dot(dv, dv) - self.system.gm[1] / d

    def captured(self, state):
        return self.is_capture(*self.moon_relative(state))

    def is_capture(self, distance, energy):
        """Within ``capture_radius`` of the Moon and bound to it (two-body energy < 0)."""
        return (distance < self.capture_radius) & (energy < 0)

    def escaped(self, state):
        origin = self.system.synodic_frame(state)[0]
        return arrays.norm(self.system.positions(state)[..., 2, :] - origin) > self.escape_distance

    def potential(self, state):
        toward_moon = -self.shaping_scale * np.minimum(self.moon_relative(state)[0], 2.0)
        return toward_moon - self.jacobi_scale * np.maximum(self.jacobi_constant(state) - self.jacobi_target, 0.0)

    # ----- hooks ---------------------------------------------------------------------------
    def sample_state(self, rng):
        return self.sample_states([rng])[0]

    def sample_states(self, rngs):
        # per row the primaries' phase and the craft's angle; the states for all rows at once
        draws = np.array([(rng.uniform(0, 2 * np.pi), rng.uniform(0, 2 * np.pi)) for rng in rngs]).reshape(len(rngs), 2)
        compiled = self._compiled  # the episode's compiled step, if any: the same arithmetic (the numpy below is its reference)
        if compiled is not None:
            from mech_envs.envs import gravitation_fast

            return gravitation_fast.three_body_transfer_states(draws, compiled.parameters)
        phase, angle = draws.T
        x = self.primaries_state(phase)
        r, v = self.system.positions(x), self.system.velocities(x)
        speed = np.sqrt(self.system.gm[0] / self.start_radius)
        zero = np.zeros_like(angle)
        r[:, 2] = r[:, 0] + self.start_radius * np.stack([np.cos(angle), np.sin(angle), zero], axis=-1)
        v[:, 2] = v[:, 0] + speed * np.stack([-np.sin(angle), np.cos(angle), zero], axis=-1)  # prograde, like the Moon
        return self.system.pack(r, v)

    def observe(self, state):
        _, energy = self.moon_relative(state)
        extra = np.stack([self.jacobi_constant(state) - self.jacobi_l1, energy / (self.system.gm[1] / self.capture_radius)], axis=-1)
        return np.concatenate([self.system.to_synodic(state), extra], axis=-1)

    def reward(self, previous, state, action):
        shaping = self.potential(state) - self.potential(previous)
        fuel = -self.fuel_weight * self.max_thrust * self.thrust_fraction(action) * self.dt
        failure = self.collided(state) | self.escaped(state)
        terminal = self.capture_reward * self.captured(state) - self.failure_penalty * failure
        return shaping + fuel + terminal, {"shaping": shaping, "fuel": fuel, "terminal": terminal}

    def readings(self, state):
        """The task's reading of state(s), kept in the episode memory by :meth:`update_memory` so that
        :meth:`is_terminal` and :meth:`task_info` read it instead of computing it again."""
        d, energy = self.moon_relative(state)
        return {"distance_from_moon": d, "moon_energy": energy, "collided": self.collided(state), "escaped": self.escaped(state)}

    def initial_memory(self, state):
        return {**super().initial_memory(state), **self.readings(state), "held": np.zeros(state.shape[:-1], dtype=np.int64)}

    def update_memory(self, memory, state):
        now = self.readings(state)
        captured = self.is_capture(now["distance_from_moon"], now["moon_energy"])
        return {**memory, **now, "held": np.where(captured, memory["held"] + 1, 0)}

    def is_terminal(self, state, memory):
        return (memory["held"] >= self.hold_steps) | memory["collided"] | memory["escaped"]

    def task_info(self, state, memory, terminated):
        return {"distance_from_moon": memory["distance_from_moon"], "moon_energy": memory["moon_energy"], "captured_steps": memory["held"],
                "delta_v": memory["delta_v"], "collided": memory["collided"], "escaped": memory["escaped"],
                "is_success": memory["held"] >= self.hold_steps}

    def compiled_step(self):
        if fast_path.numba is None or not self.system.restricted or not self.hooks_as_in(ThreeBodyTransferEnv,
                                                                                          *self.compiled_helpers):
            return None
        from mech_envs.envs import gravitation_fast

        return CompiledStep(gravitation_fast.three_body_transfer_step, gravitation_fast.three_body_transfer_begin,
                            [*self._compiled_system_parameters(), self.shaping_scale, self.jacobi_scale, self.jacobi_target,
                             self.fuel_weight, self.capture_reward, self.failure_penalty, self.capture_radius, self.escape_distance,
                             self.hold_steps, self.jacobi_l1, self._observation_bound(), self.start_radius], THREE_BODY_TRANSFER_LAYOUT)

    def render_frame(self, state):
        primaries = np.array([[-self.mu, 0.0, 0.0], self.moon])
        return draw_synodic(primaries, self.moon, self.capture_radius, self.system.to_synodic(state)[:3], self.trail())


_FLAGS = ("is_success", "fell_into_sun", "escaped")
KEPLER_TRANSFER_LAYOUT = Layout(
    memory=("delta_v", "a", "e", *_FLAGS), start=(("energy", 1), ("angular_momentum", 3), ("eccentricity_vector", 3)),
    terms=("shaping", "fuel", "terminal"),
    info=[("energy", 1, float), ("angular_momentum", 3, float), ("eccentricity_vector", 3, float), ("energy_drift", 1, float),
          ("angular_momentum_drift", 1, float), ("eccentricity_vector_drift", 1, float), ("a", 1, float), ("e", 1, float),
          ("delta_v", 1, float), ("hohmann_delta_v", 1, float)] + [(flag, 1, bool) for flag in _FLAGS],
    observation_dim=9)
# what the Earth-Moon tasks' compiled steps report first: the N-body invariants and their drifts
_NBODY_INVARIANTS = (("energy", 1), ("linear_momentum", 3), ("angular_momentum", 3), ("jacobi_constant", 1))
_NBODY_INFO = [(name, width, float) for name, width in _NBODY_INVARIANTS] + [(f"{name}_drift", 1, float) for name, _ in _NBODY_INVARIANTS]
STATION_KEEPING_LAYOUT = Layout(
    memory=("delta_v", "distance_from_l1", "collided", "worst_distance"), start=_NBODY_INVARIANTS, terms=("held", "fuel"),
    info=[*_NBODY_INFO, ("distance_from_l1", 1, float), ("delta_v", 1, float), ("collided", 1, bool), ("is_success", 1, bool)],
    observation_dim=6)
THREE_BODY_TRANSFER_LAYOUT = Layout(
    memory=("delta_v", "distance_from_moon", "moon_energy", "collided", "escaped", "held"), start=_NBODY_INVARIANTS,
    terms=("shaping", "fuel", "terminal"),
    info=[*_NBODY_INFO, ("distance_from_moon", 1, float), ("moon_energy", 1, float), ("captured_steps", 1, int), ("delta_v", 1, float),
          ("collided", 1, bool), ("escaped", 1, bool), ("is_success", 1, bool)],
    observation_dim=8)
