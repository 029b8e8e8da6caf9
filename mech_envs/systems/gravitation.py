"""Gravitation: the N-body problem (the notes' eq. 4 and 6) and the relative two-body problem (eq. 5).

``NBody``: state ``(r_1, ..., r_N, v_1, ..., v_N)`` (positions first, then velocities, 3-D),
masses ``m_i >= 0`` and the constant G.  Newton's law of gravitation for every body,

    r_i'' = -G Σ_{j≠i} m_j (r_i - r_j) / |r_i - r_j|³   (+ thrust on the last body),

the last body being the steered one (its control is a thrust acceleration, so a massless body
works: its own mass never enters its equation of motion).

``TwoBody``: state ``(x, y, z, vx, vy, vz)`` of ``r = r_2 - r_1``.  The notes (§4.1) say to "add
equations (4)"; the relative equation comes from *subtracting* them: ``r'' = r_2'' - r_1''
= -G (m_1 + m_2) r / |r|³`` (Goldstein §3.1; Danby §6.1), i.e. ``r'' = -γ r / |r|³`` with
``γ = G (m_1 + m_2)``.  The default ``γ = 4π²`` measures lengths in AU and times in years, so that
Kepler's third law reads ``P² = a³`` as the notes write it (for ``m_2 << m_1 = M_sun``).

Also here: orbital elements to and from a two-body state, the notes' planet table (a, e) as
presets, the synodic (co-rotating) frame of two primaries, the collinear Lagrange points and the
linearisation about them (the restricted three-body problem, Szebehely 1967, ch. 4-5).  Everything
is batched over leading axes and works in Cartesian coordinates, which have no singularity except
at collisions.
"""

from __future__ import annotations

import numpy as np

from mech_envs import fast as fast_path
from mech_envs import arrays, validation
from mech_envs.rotations import cross
from mech_envs.systems import gravitation_fast
from mech_envs.systems.base import System

GAMMA_SUN_AU_YR = 4.0 * np.pi**2  # G M_sun in AU³/yr²: P² = a³ for a in AU and P in years
KM_PER_AU = 1.495978707e8  # IAU 2012 (the notes round it to 149,600,000 km)
AU_PER_YR_IN_KM_PER_S = KM_PER_AU / (365.25 * 86400.0)  # 1 AU/yr = 4.74 km/s

# Semi-major axes (AU): J2000 mean elements of E. M. Standish, "Keplerian Elements for Approximate
# Positions of the Major Planets" (JPL Solar System Dynamics), rounded; eccentricities: the notes' table.
PLANETS: dict[str, tuple[float, float]] = {
    "mercury": (0.3871, 0.206),
    "venus": (0.7233, 0.007),
    "earth": (1.0000, 0.017),
    "mars": (1.5237, 0.093),
    "jupiter": (5.2034, 0.048),
    "saturn": (9.5371, 0.056),
    "uranus": (19.1913, 0.046),
    "neptune": (30.0690, 0.010),
    "pluto": (39.4817, 0.248),
}


def _norm(x: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (numpy's bits, without np.sum's small-axis overhead)."""
    return arrays.norm(x)


class NBody(System):
    """N point masses under their mutual gravitation; the last one carries a thruster.

    Args:
        masses: ``(m_1, ..., m_N)``, each finite and ``>= 0``, at least one positive; N >= 2.
        gravitational_constant: G > 0 (any consistent units; 1 in nondimensional problems).

    Control: the thrust acceleration ``(a_x, a_y, a_z)`` of body N (length/time²).
    """

    control_labels = ("thrust_x", "thrust_y", "thrust_z")
    vector_invariants = frozenset({"linear_momentum", "angular_momentum"})

    def __init__(self, masses=(1.0, 1.0, 1.0), gravitational_constant: float = 1.0):
        m = np.array(masses, dtype=np.float64)
        if m.ndim != 1 or m.size < 2:
            raise ValueError(f"masses must be a sequence of at least 2 masses, got {masses!r}")
        if not np.all(np.isfinite(m)) or np.any(m < 0) or not np.any(m > 0):
            raise ValueError(f"masses must be finite and >= 0 with at least one > 0, got {masses!r}")
        self.masses = m
        self.n_bodies = m.size
        self.gravitational_constant = validation.positive("gravitational_constant", gravitational_constant)
        self.gm = self.gravitational_constant * m
        n = self.n_bodies
        self.state_labels = tuple(f"{c}{i}" for i in range(1, n + 1) for c in "xyz") + tuple(
            f"v{c}{i}" for i in range(1, n + 1) for c in "xyz")
        self._off_diagonal = 1.0 - np.eye(n)

    def validate_state(self, state) -> np.ndarray:
        s = super().validate_state(state)
        dist = self.separations(s)[np.triu_indices(self.n_bodies, 1)]
        if np.any(dist <= 0):
            raise ValueError("state: two bodies are at the same position (a collision)")
        return s

    # ----- layout -------------------------------------------------------------------------
    def positions(self, state: np.ndarray) -> np.ndarray:
        """(..., N, 3) positions."""
        return state[..., : 3 * self.n_bodies].reshape(state.shape[:-1] + (self.n_bodies, 3))

    def velocities(self, state: np.ndarray) -> np.ndarray:
        """(..., N, 3) velocities."""
        return state[..., 3 * self.n_bodies :].reshape(state.shape[:-1] + (self.n_bodies, 3))

    def pack(self, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """(..., N, 3) positions and velocities -> (..., 6N) state."""
        lead = positions.shape[:-2]
        return np.concatenate([positions.reshape(lead + (-1,)), velocities.reshape(lead + (-1,))], axis=-1)

    def separations(self, state: np.ndarray) -> np.ndarray:
        """(..., N, N) distances |r_i - r_j| (zero on the diagonal)."""
        r = self.positions(state)
        return _norm(r[..., None, :, :] - r[..., :, None, :])

    # ----- dynamics -----------------------------------------------------------------------
    def accelerations(self, state: np.ndarray) -> np.ndarray:
        """(..., N, 3) gravitational accelerations ``-G Σ_j m_j (r_i - r_j) / |r_i - r_j|³``."""
        r = self.positions(state)
        d = r[..., None, :, :] - r[..., :, None, :]  # d[..., i, j] = r_j - r_i
        dist2 = arrays.dot(d, d)
        # the diagonal (i = j) gets 1 added before the power and is then zeroed: no 0/0
        inv3 = (dist2 + (1.0 - self._off_diagonal)) ** -1.5 * self._off_diagonal
        return np.einsum("...ij,...ijk->...ik", inv3 * self.gm, d)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(v, a)`` of shape (..., 6N); ``control`` (..., 3) is body N's thrust acceleration."""
        acc = self.accelerations(state)
        acc[..., -1, :] += control
        lead = state.shape[:-1]
        return np.concatenate([state[..., 3 * self.n_bodies :], acc.reshape(lead + (-1,))], axis=-1)

    def fast_integrator(self):
        """The compiled kernel of :mod:`mech_envs.systems.gravitation_fast` (None without numba)."""
        return self._integrate_fast if fast_path.numba is not None else None

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 3)
        out = gravitation_fast.integrate_nbody(rows, controls, self.gm, float(dt), int(substeps))
        return out.reshape(lead + (self.state_dim,))

    # ----- invariants ---------------------------------------------------------------------
    def kinetic_energy(self, state: np.ndarray) -> np.ndarray:
        v = self.velocities(state)
        return 0.5 * arrays.sum_last(self.masses * arrays.dot(v, v))

    def potential_energy(self, state: np.ndarray) -> np.ndarray:
        """``-G Σ_{i<j} m_i m_j / |r_i - r_j|``, summed over the pairs in order (i, j ascending).

        Pair by pair on (..., 3) arrays rather than on the (..., N, N) separations: for the three-body
        tasks that was ~1.5 ms of every vector step at N = 4096; pairs with a massless body do not
        interact and are skipped.
        """
        r = self.positions(state)
        total = np.zeros(state.shape[:-1])
        for i in range(self.n_bodies):
            for j in range(i + 1, self.n_bodies):
                product = self.masses[i] * self.masses[j]
                if product != 0:
                    total = total + product / _norm(r[..., j, :] - r[..., i, :])
        return -self.gravitational_constant * total

    def energy(self, state: np.ndarray) -> np.ndarray:
        return self.kinetic_energy(state) + self.potential_energy(state)

    def linear_momentum(self, state: np.ndarray) -> np.ndarray:
        return np.einsum("i,...ik->...k", self.masses, self.velocities(state))

    def angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """``Σ m_i r_i x v_i`` about the origin."""
        return np.einsum("i,...ik->...k", self.masses, cross(self.positions(state), self.velocities(state)))

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Energy, linear and angular momentum (the steered body's thrust changes them only if it has
        mass); for three bodies with a massless third, also its Jacobi constant (:meth:`jacobi_constant`)."""
        out = {"energy": self.energy(state), "linear_momentum": self.linear_momentum(state),
               "angular_momentum": self.angular_momentum(state)}
        if self.restricted:
            out["jacobi_constant"] = self.jacobi_constant(state)
        return out

    # ----- the restricted three-body problem ----------------------------------------------
    @property
    def restricted(self) -> bool:
        """Three bodies, the third massless, the primaries massive: the restricted problem."""
        return self.n_bodies == 3 and self.masses[2] == 0 and self.masses[0] > 0 and self.masses[1] > 0

    @property
    def mass_ratio(self) -> float:
        """μ = m_2 / (m_1 + m_2) of the two primaries (bodies 1 and 2)."""
        return float(self.masses[1] / (self.masses[0] + self.masses[1]))

    def synodic_frame(self, state: np.ndarray):
        """The co-rotating frame of primaries 1 and 2 at this instant, read from the state alone.

        Returns ``(origin, origin_velocity, axes, omega)``: the primaries' barycentre and its velocity
        (..., 3), the frame's axes as rows (..., 3, 3) — x from primary 1 to primary 2, z along their
        orbital angular momentum — and the angular velocity vector ``(r_12 x v_12) / |r_12|²`` (..., 3),
        which is the mean motion n ẑ when the primaries are on a circular orbit.

        On the fast path one compiled pass (:func:`mech_envs.systems.gravitation_fast.synodic_frame_rows`;
        :meth:`synodic_frame_reference` is its numpy reference, tests/test_fast.py): the Earth-Moon
        tasks read the frame in several hooks of every step, and ~25 numpy calls on (B, 3) arrays each
        time dominated the vector step.
        """
        if not (fast_path.ENABLED and fast_path.numba is not None):
            return self.synodic_frame_reference(state)
        state = np.asarray(state, dtype=np.float64)
        lead = state.shape[:-1]
        rows = np.ascontiguousarray(state).reshape(-1, state.shape[-1])
        out = gravitation_fast.synodic_frame_rows(rows, float(self.masses[0]), float(self.masses[1]), self.n_bodies,
                                                  np.empty((rows.shape[0], 18))).reshape(lead + (18,))
        return out[..., 0:3], out[..., 3:6], out[..., 6:15].reshape(lead + (3, 3)), out[..., 15:18]

    def synodic_frame_reference(self, state: np.ndarray):
        """:meth:`synodic_frame` in numpy."""
        r, v = self.positions(state), self.velocities(state)
        m1, m2 = self.masses[0], self.masses[1]
        origin = (m1 * r[..., 0, :] + m2 * r[..., 1, :]) / (m1 + m2)
        origin_velocity = (m1 * v[..., 0, :] + m2 * v[..., 1, :]) / (m1 + m2)
        d, dv = r[..., 1, :] - r[..., 0, :], v[..., 1, :] - v[..., 0, :]
        h = cross(d, dv)
        x_axis = d / _norm(d)[..., None]
        z_axis = h / _norm(h)[..., None]
        axes = np.stack([x_axis, cross(z_axis, x_axis), z_axis], axis=-2)
        omega = h / arrays.dot(d, d)[..., None]
        return origin, origin_velocity, axes, omega

    def to_synodic(self, state: np.ndarray, body: int = -1) -> np.ndarray:
        """Position and velocity (..., 6) of ``body`` in the synodic frame (barycentric, co-rotating)."""
        origin, origin_velocity, axes, omega = self.synodic_frame(state)
        rho = self.positions(state)[..., body, :] - origin
        rel_v = self.velocities(state)[..., body, :] - origin_velocity - cross(omega, rho)
        return np.concatenate([np.einsum("...ij,...j->...i", axes, rho), np.einsum("...ij,...j->...i", axes, rel_v)], axis=-1)

    def from_synodic(self, state: np.ndarray, synodic: np.ndarray, body: int = -1) -> np.ndarray:
        """``state`` with ``body`` moved to the synodic position and velocity ``synodic`` (..., 6)."""
        origin, origin_velocity, axes, omega = self.synodic_frame(state)
        rho = np.einsum("...ji,...j->...i", axes, synodic[..., :3])
        vel = np.einsum("...ji,...j->...i", axes, synodic[..., 3:]) + origin_velocity + cross(omega, rho)
        r, v = self.positions(state).copy(), self.velocities(state).copy()
        r[..., body, :], v[..., body, :] = origin + rho, vel
        return self.pack(r, v)

    def jacobi_constant(self, state: np.ndarray) -> np.ndarray:
        """Jacobi constant of body 3 about primaries on a circular orbit (dimensional form):

            C = 2 (G m_1 / r_13 + G m_2 / r_23) + 2 ω·(ρ x v) - |v|²,

        with ρ, v the craft's position and velocity relative to the primaries' barycentre (inertial)
        and ω the frame's rotation; equal to the textbook ``2Ω(x, y) - |ẋ|²`` in the rotating frame,
        ``Ω = ½ n² (x² + y²) + G m_1 / r_13 + G m_2 / r_23`` (Szebehely 1967 §1.6; ``-2 ×`` the
        energy in the rotating frame).  Conserved only while the primaries move on a circle.
        """
        origin, origin_velocity, _, omega = self.synodic_frame(state)
        r, v = self.positions(state), self.velocities(state)
        rho, vel = r[..., 2, :] - origin, v[..., 2, :] - origin_velocity
        potential = self.gm[0] / _norm(r[..., 2, :] - r[..., 0, :]) + self.gm[1] / _norm(r[..., 2, :] - r[..., 1, :])
        return 2.0 * potential + 2.0 * arrays.dot(omega, cross(rho, vel)) - arrays.dot(vel, vel)

    def conic_about(self, state: np.ndarray, body: int, primary: int, dt: float) -> dict[str, np.ndarray]:
        """:func:`conic` of ``body`` relative to ``primary`` about the latter's mass (``G m_primary``)."""
        body, primary = body % self.n_bodies, primary % self.n_bodies
        gm = self.gm[primary]
        if not (fast_path.ENABLED and fast_path.numba is not None):
            r, v = self.positions(state), self.velocities(state)
            return conic_reference(r[..., body, :] - r[..., primary, :], v[..., body, :] - v[..., primary, :], gm, dt)
        state = np.asarray(state, dtype=np.float64)
        rows = np.ascontiguousarray(state).reshape(-1, state.shape[-1])
        out = gravitation_fast.conic_between_rows(rows, body, primary, self.n_bodies, float(gm), float(dt), np.empty((7, rows.shape[0])))
        return _conic_dict(out, state.shape[:-1])

    def circular_primaries(self, separation: float = 1.0, phase=0.0) -> np.ndarray:
        """Positions and velocities (..., 2, 3), (..., 2, 3) of primaries 1 and 2 on their circular
        orbit in the xy plane (barycentre at rest at the origin), the line 1 -> 2 at angle ``phase``."""
        phase = np.asarray(phase, dtype=np.float64)
        m1, m2 = self.masses[0], self.masses[1]
        n = np.sqrt(self.gravitational_constant * (m1 + m2) / separation**3)
        u = np.stack([np.cos(phase), np.sin(phase), np.zeros_like(phase)], axis=-1)
        w = np.stack([-np.sin(phase), np.cos(phase), np.zeros_like(phase)], axis=-1)
        fractions = np.array([-m2, m1]) / (m1 + m2) * separation  # signed distances from the barycentre
        r = fractions[:, None] * u[..., None, :]
        v = n * fractions[:, None] * w[..., None, :]
        return r, v


def collinear_lagrange_points(mu: float) -> np.ndarray:
    """x of L1, L2, L3 in the synodic frame (unit separation, primaries at -μ and 1-μ, barycentre 0).

    Roots of ``Ω_x = x - (1-μ)(x+μ)/|x+μ|³ - μ(x-1+μ)/|x-1+μ|³ = 0`` between and beyond the primaries,
    by bisection (the function is monotone on each interval; Szebehely 1967 §4.5).
    """
    mu = validation.in_range("mu", mu, 1e-12, 0.5)

    def omega_x(x):
        return x - (1 - mu) * (x + mu) / abs(x + mu) ** 3 - mu * (x - 1 + mu) / abs(x - 1 + mu) ** 3

    def bisect(lo, hi):
        flo = omega_x(lo)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if (omega_x(mid) > 0) == (flo > 0):
                lo, flo = mid, omega_x(mid)
            else:
                hi = mid
        return 0.5 * (lo + hi)

    eps = 1e-9
    return np.array([bisect(-mu + eps, 1 - mu - eps), bisect(1 - mu + eps, 3.0), bisect(-3.0, -mu - eps)])


def collinear_linearisation(mu: float, point: int = 1) -> np.ndarray:
    """The 6 x 6 matrix A of ``δx' = A δx`` about collinear point L``point`` (synodic frame, n = 1):

        ẍ - 2ẏ = (1 + 2 c2) x,   ÿ + 2ẋ = (1 - c2) y,   z̈ = -c2 z,   c2 = (1-μ)/|x_L+μ|³ + μ/|x_L-1+μ|³,

    (Richardson 1980; Koon, Lo, Marsden & Ross 2011 §2.6).  In-plane eigenvalues ±λ, ±iν with
    ``λ² = (c2 - 2 + sqrt(9 c2² - 8 c2)) / 2``; for the Earth-Moon μ = 0.01215 at L1, λ ≈ 2.93.
    """
    x = collinear_lagrange_points(mu)[point - 1]
    c2 = (1 - mu) / abs(x + mu) ** 3 + mu / abs(x - 1 + mu) ** 3
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    a[3, 0], a[4, 1], a[5, 2] = 1 + 2 * c2, 1 - c2, -c2
    a[3, 4], a[4, 3] = 2.0, -2.0
    return a


class TwoBody(System):
    """Relative two-body motion ``r'' = -γ r / |r|³ + a_thrust`` (the notes' eq. 5, with a thruster).

    Args:
        gamma: ``γ = G (m_1 + m_2) > 0``; default ``4π²`` AU³/yr² (the Sun: lengths in AU, time in yr).

    Control: thrust acceleration ``(a_x, a_y, a_z)`` in length/time² (AU/yr² by default).
    """

    state_labels = ("x", "y", "z", "vx", "vy", "vz")
    control_labels = ("thrust_x", "thrust_y", "thrust_z")
    vector_invariants = frozenset({"angular_momentum", "eccentricity_vector"})

    def __init__(self, gamma: float = GAMMA_SUN_AU_YR):
        self.gamma = validation.positive("gamma", gamma)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        r, v = state[..., :3], state[..., 3:]
        rr = np.sum(r * r, axis=-1, keepdims=True)
        return np.concatenate([v, -self.gamma * r / (rr * np.sqrt(rr)) + control], axis=-1)

    def fast_integrator(self):
        """The compiled kernel of :mod:`mech_envs.systems.gravitation_fast` (None without numba)."""
        return self._integrate_fast if fast_path.numba is not None else None

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 3)
        return gravitation_fast.integrate_two_body(rows, controls, self.gamma, float(dt), int(substeps)).reshape(lead + (6,))

    def energy(self, state: np.ndarray) -> np.ndarray:
        """Specific orbital energy ``ε = |v|²/2 - γ/|r|`` (per unit reduced mass)."""
        return 0.5 * arrays.dot(state[..., 3:], state[..., 3:]) - self.gamma / _norm(state[..., :3])

    def angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """Specific angular momentum ``h = r x v``; twice the areal velocity (Kepler's second law)."""
        return cross(state[..., :3], state[..., 3:])

    def eccentricity_vector(self, state: np.ndarray) -> np.ndarray:
        """Laplace-Runge-Lenz vector / γ: ``e = v x h / γ - r / |r|``, pointing to periapsis."""
        return eccentricity_vector(state[..., :3], state[..., 3:], self.gamma)

    def invariants(self, state: np.ndarray, osculating: dict | None = None) -> dict[str, np.ndarray]:
        """Energy, angular momentum and eccentricity vector; the last from ``osculating``, the state's
        :func:`conic` if the caller has it, else through :func:`conic` (compiled on the fast path, the
        same bits: every step of every env reports it; dt only sets the unused look-ahead)."""
        if osculating is None:
            osculating = conic(state[..., :3], state[..., 3:], self.gamma, 1.0)
        return {"energy": self.energy(state), "angular_momentum": self.angular_momentum(state), "eccentricity_vector": osculating["e_vec"]}

    def validate_state(self, state) -> np.ndarray:
        s = super().validate_state(state)
        if not np.linalg.norm(s[:3]) > 0:
            raise ValueError("state: the relative position (x, y, z) must be nonzero (a collision)")
        return s

    def elements(self, state: np.ndarray) -> dict[str, np.ndarray]:
        return elements_from_state(state, self.gamma)

    def state_from_elements(self, **elements) -> np.ndarray:
        return state_from_elements(gamma=self.gamma, **elements)


def eccentricity_vector(r: np.ndarray, v: np.ndarray, gamma) -> np.ndarray:
    """``e = v x (r x v) / γ - r / |r|`` (..., 3) of the conic through relative position r and velocity v."""
    return cross(v, cross(r, v)) / gamma - r / _norm(r)[..., None]


def semi_major_axis(r: np.ndarray, v: np.ndarray, gamma) -> np.ndarray:
    """``a = -γ / 2ε``, ``ε = |v|²/2 - γ/|r|`` (negative for hyperbolae, inf for a parabola), batched."""
    energy = 0.5 * arrays.dot(v, v) - gamma / _norm(r)
    with np.errstate(divide="ignore"):
        return -gamma / (2.0 * energy)


def elements_from_state(state: np.ndarray, gamma: float) -> dict[str, np.ndarray]:
    """Classical elements of a relative state (..., 6), batched.

    Returns ``a`` (semi-major axis, ``-γ / 2ε``; negative for hyperbolae, inf for a parabola),
    ``e``, ``inclination``, ``ascending_node`` Ω, ``periapsis_argument`` ω, ``true_anomaly`` ν (rad).
    Where they are undefined the conventions are: Ω = 0 for an equatorial orbit (the node line is
    then the x axis), ω = 0 for a circular one (ν is then measured from the node line), and the
    plane normal ẑ for a radial orbit (h = 0).
    """
    r, v = state[..., :3], state[..., 3:]
    h = cross(r, v)
    h_norm = _norm(h)
    a = semi_major_axis(r, v, gamma)
    e_vec = eccentricity_vector(r, v, gamma)
    e = _norm(e_vec)
    radial = h_norm == 0  # a radial (degenerate) orbit: take the plane normal as z
    h_hat = np.where(radial[..., None], np.array([0.0, 0.0, 1.0]), h / np.where(radial, 1.0, h_norm)[..., None])
    inclination = np.arctan2(np.hypot(h[..., 0], h[..., 1]), h[..., 2])
    node = np.stack([-h[..., 1], h[..., 0], np.zeros_like(h_norm)], axis=-1)
    node_norm = _norm(node)
    equatorial = node_norm <= 1e-12 * h_norm
    node_hat = np.where(equatorial[..., None], np.array([1.0, 0.0, 0.0]), node / np.where(equatorial, 1.0, node_norm)[..., None])
    ascending_node = np.where(equatorial, 0.0, np.arctan2(node_hat[..., 1], node_hat[..., 0]))
    circular = e <= 1e-12
    p_hat = np.where(circular[..., None], node_hat, e_vec / np.where(circular, 1.0, e)[..., None])  # toward periapsis
    node_normal = cross(h_hat, node_hat)
    periapsis_argument = np.where(circular, 0.0, np.arctan2(arrays.dot(p_hat, node_normal), arrays.dot(p_hat, node_hat)))
    q_hat = cross(h_hat, p_hat)
    true_anomaly = np.arctan2(arrays.dot(r, q_hat), arrays.dot(r, p_hat))
    return {"a": a, "e": e, "inclination": inclination, "ascending_node": ascending_node,
            "periapsis_argument": periapsis_argument, "true_anomaly": true_anomaly}


def state_from_elements(a, e, inclination=0.0, ascending_node=0.0, periapsis_argument=0.0, true_anomaly=0.0,
                        gamma: float = GAMMA_SUN_AU_YR) -> np.ndarray:
    """Relative state (..., 6) of an elliptic orbit (``a > 0``, ``0 <= e < 1``), broadcast over inputs.

    Perifocal position ``p / (1 + e cos ν) (cos ν, sin ν, 0)`` and velocity ``sqrt(γ/p) (-sin ν,
    e + cos ν, 0)``, ``p = a (1 - e²)``, rotated by ``R_z(Ω) R_x(i) R_z(ω)`` (Danby §6.3; Vallado §2.6).
    """
    a, e, i, big_omega, omega, nu = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in
                                                          (a, e, inclination, ascending_node, periapsis_argument, true_anomaly)))
    if np.any(~np.isfinite(a) | (a <= 0)):
        raise ValueError(f"a must be finite and > 0 (an ellipse), got {a}")
    if np.any(~np.isfinite(e) | (e < 0) | (e >= 1)):
        raise ValueError(f"e must lie in [0, 1) (an ellipse), got {e}")
    p = a * (1.0 - e * e)
    radius = p / (1.0 + e * np.cos(nu))
    speed = np.sqrt(gamma / p)
    r_pf = np.stack([radius * np.cos(nu), radius * np.sin(nu), np.zeros_like(nu)], axis=-1)
    v_pf = np.stack([-speed * np.sin(nu), speed * (e + np.cos(nu)), np.zeros_like(nu)], axis=-1)
    co, so, ci, si, cw, sw = np.cos(big_omega), np.sin(big_omega), np.cos(i), np.sin(i), np.cos(omega), np.sin(omega)
    # columns: the perifocal P and Q directions in the reference frame
    p_dir = np.stack([co * cw - so * sw * ci, so * cw + co * sw * ci, sw * si], axis=-1)
    q_dir = np.stack([-co * sw - so * cw * ci, -so * sw + co * cw * ci, cw * si], axis=-1)
    r = r_pf[..., :1] * p_dir + r_pf[..., 1:2] * q_dir
    v = v_pf[..., :1] * p_dir + v_pf[..., 1:2] * q_dir
    return np.concatenate([r, v], axis=-1)


def planet_state(name: str, true_anomaly=0.0, gamma: float = GAMMA_SUN_AU_YR) -> np.ndarray:
    """Heliocentric state of a planet preset on its (a, e) ellipse in the xy plane, periapsis along x."""
    if name not in PLANETS:
        raise ValueError(f"planet must be one of {sorted(PLANETS)}, got {name!r}")
    a, e = PLANETS[name]
    return state_from_elements(a, e, true_anomaly=true_anomaly, gamma=gamma)


def hohmann_delta_v(r1: float, a2: float, e2: float = 0.0, gamma: float = GAMMA_SUN_AU_YR) -> float:
    """Δv of the two-impulse Hohmann-type transfer from a circular orbit of radius ``r1`` to a coplanar
    ellipse ``(a2, e2)`` outside it, with a half ellipse tangent to both (Vallado §6.3).

    The transfer's far apsis is one of the target's apsides ``a2 (1 ∓ e2)``; the cheaper one is taken.
    For ``e2 = 0`` this is the classical Hohmann transfer.
    """
    best = np.inf
    for rt in (a2 * (1 - e2), a2 * (1 + e2)):
        at = 0.5 * (r1 + rt)
        v1, vt1 = np.sqrt(gamma / r1), np.sqrt(gamma * (2 / r1 - 1 / at))
        vt2, v2 = np.sqrt(gamma * (2 / rt - 1 / at)), np.sqrt(gamma * (2 / rt - 1 / a2))
        best = min(best, abs(vt1 - v1) + abs(v2 - vt2))
    return float(best)


def step_too_coarse(separation: np.ndarray, gm: np.ndarray, h: float, limit: float = 1.0) -> np.ndarray:
    """A fixed-step close-encounter test: True where an RK4 step ``h`` spans more than ``limit`` rad of
    the local circular-orbit angle, ``h sqrt(G m / r³) > limit`` (RK4 then loses its accuracy; raise
    ``substeps``).  Batched over the leading axes of ``separation`` and ``gm``."""
    with np.errstate(divide="ignore"):
        return h * np.sqrt(gm / separation**3) > limit


def periapsis_distance(rel_r: np.ndarray, rel_v: np.ndarray, gm) -> np.ndarray:
    """Periapsis ``q = p / (1 + e)`` of the two-body conic about a mass ``gm`` through the relative
    position and velocity (..., 3): ``p = |r x v|² / gm``, e from the eccentricity vector."""
    h = cross(rel_r, rel_v)
    return arrays.dot(h, h) / gm / (1.0 + _norm(eccentricity_vector(rel_r, rel_v, gm)))


def closest_approach(rel_r: np.ndarray, rel_v: np.ndarray, gm, dt: float) -> np.ndarray:
    """The smallest distance from a mass ``gm`` expected before ``dt`` elapses, on the two-body conic.

    A check at the end of each control step misses a periapsis pass (or a plunge) between two
    checks, and RK4 may fling the body out of a pass it cannot resolve with garbage energy.  So look
    ahead: if the body approaches and the gap to periapsis ``q`` closes within ``2 dt`` at the current
    radial speed (gravity only speeds the fall up; the factor 2 covers that), the answer is ``q``;
    otherwise the current distance.
    """
    r = _norm(rel_r)
    radial_speed = arrays.dot(rel_r, rel_v) / r
    q = periapsis_distance(rel_r, rel_v, gm)
    imminent = (radial_speed < 0) & (r - q < -2.0 * radial_speed * dt)
    return np.where(imminent, np.minimum(q, r), r)


def conic(rel_r: np.ndarray, rel_v: np.ndarray, gm, dt: float) -> dict[str, np.ndarray]:
    """The two-body conic about a mass ``gm`` through relative position(s) and velocity(ies) (..., 3),
    what the tasks read from it: ``r`` = |rel_r|, ``a`` (:func:`semi_major_axis`), ``e_vec``
    (:func:`eccentricity_vector`, (..., 3)), ``e`` = |e_vec| and ``closest`` (:func:`closest_approach`
    within ``dt``).

    On the fast path one compiled pass (:func:`mech_envs.systems.gravitation_fast.conic_rows`), the
    numpy functions named above being its reference (:func:`conic_reference`; tests/test_fast.py
    holds the two to 1e-12): the tasks evaluate these on every step of every env, where ~60 numpy
    calls on (B, 3) arrays dominated the vector step.
    """
    if not (fast_path.ENABLED and fast_path.numba is not None):
        return conic_reference(rel_r, rel_v, gm, dt)
    rel_r, rel_v, lead = fast_path.as_rows(rel_r, rel_v, 3)
    return _conic_dict(gravitation_fast.conic_rows(rel_r, rel_v, float(gm), float(dt), np.empty((7, rel_r.shape[0]))), lead)


def _conic_dict(out: np.ndarray, lead: tuple) -> dict[str, np.ndarray]:
    out = out.reshape((7,) + lead)
    return {"r": out[0], "a": out[1], "e_vec": np.stack([out[2], out[3], out[4]], axis=-1), "e": out[5], "closest": out[6]}


def conic_reference(rel_r: np.ndarray, rel_v: np.ndarray, gm, dt: float) -> dict[str, np.ndarray]:
    """:func:`conic` from the numpy functions."""
    e_vec = eccentricity_vector(rel_r, rel_v, gm)
    return {"r": _norm(rel_r), "a": semi_major_axis(rel_r, rel_v, gm), "e_vec": e_vec, "e": _norm(e_vec),
            "closest": closest_approach(rel_r, rel_v, gm, dt)}
