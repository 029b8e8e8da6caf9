"""Gravitation: the N-body problem and the relative two-body (Kepler) problem.

``NBody``: state ``(r_1, ..., r_N, v_1, ..., v_N)`` (positions first, then velocities, 3-D),
masses ``m_i >= 0`` and the constant G.  Newton's law of gravitation for every body,

    r_i'' = -G Σ_{j≠i} m_j (r_i - r_j) / |r_i - r_j|³   (+ thrust on the last body),

the last body being the steered one (its control is a thrust acceleration, so a massless body
works: its own mass never enters its equation of motion).

``TwoBody``: state ``(x, y, z, vx, vy, vz)`` of ``r = r_2 - r_1``.  Subtracting the two bodies'
equations of motion gives the relative equation ``r'' = r_2'' - r_1'' = -G (m_1 + m_2) r / |r|³``
(Goldstein §3.1; Danby §6.1), i.e. ``r'' = -γ r / |r|³`` with ``γ = G (m_1 + m_2)``.  The default
``γ = 4π²`` measures lengths in AU and times in years, so that Kepler's third law reads ``P² = a³``
(for ``m_2 << m_1 = M_sun``).

Also here: orbital elements to and from a two-body state, the planets' semi-major axes and
eccentricities (``PLANETS``) as presets, the synodic (co-rotating) frame of two primaries, the
collinear Lagrange points and the linearisation about them (the restricted three-body problem,
Szebehely 1967, ch. 4-5).  Everything is batched over leading axes and works in Cartesian
coordinates, which have no singularity except at collisions.

The equations the tasks need as well (the conic through a relative state, the N-body invariants,
the synodic frame, the Jacobi constant, the elliptic and the circular states) are written once, as
formulas on components, in :mod:`mech_envs.systems.gravitation_formulas`: the methods here call them
on arrays, the tasks' compiled driver inlines them.
"""

from __future__ import annotations

import numpy as np

from mech_envs import arrays, validation
from mech_envs import fast as fast_path
from mech_envs.rotations import cross
from mech_envs.systems import gravitation_fast
from mech_envs.systems import gravitation_formulas as formulas
from mech_envs.systems.base import System

GAMMA_SUN_AU_YR = 4.0 * np.pi**2  # G M_sun in AU³/yr²: P² = a³ for a in AU and P in years
KM_PER_AU = 1.495978707e8  # IAU 2012 (149,597,870.7 km exactly)

# Semi-major axes (AU): J2000 mean elements of E. M. Standish, "Keplerian Elements for Approximate
# Positions of the Major Planets" (JPL Solar System Dynamics), rounded; eccentricities to three
# decimals (Saturn's, Uranus's, Neptune's and Pluto's differ from Standish's J2000 values by up to
# 0.003).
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


def nbody_state_labels(n_bodies: int) -> tuple[str, ...]:
    """The state labels of ``n_bodies`` bodies: ``x1, y1, z1, ..., vx1, vy1, vz1, ...``."""
    return tuple(f"{c}{i}" for i in range(1, n_bodies + 1) for c in "xyz") + tuple(
        f"v{c}{i}" for i in range(1, n_bodies + 1) for c in "xyz"
    )


def _norm(x: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (numpy's bits, without np.sum's small-axis overhead)."""
    return arrays.norm(x)


def _record(state) -> np.ndarray:
    """A state (..., n) as a record of components (n, ...) (a view), for the formulas."""
    return np.moveaxis(np.asarray(state, dtype=np.float64), -1, 0)


def _stacked(*components) -> np.ndarray:
    """Components (scalars or arrays of one shape) stacked on a last axis."""
    return np.stack(np.broadcast_arrays(*components), axis=-1)


class NBody(System):
    """N point masses under their mutual gravitation; the last one carries a thruster.

    Args:
        masses: ``(m_1, ..., m_N)``, each finite and ``>= 0``, at least one positive; N >= 2.
        gravitational_constant: G > 0 (any consistent units; 1 in nondimensional problems).

    Control: the thrust acceleration ``(a_x, a_y, a_z)`` of body N (length/time²).
    """

    control_labels = ("thrust_x", "thrust_y", "thrust_z")

    def __init__(self, masses=(1.0, 1.0, 1.0), gravitational_constant: float = 1.0):
        m = validation.real_array("masses", masses, "a sequence of at least 2 masses >= 0")
        if m.ndim != 1 or m.size < 2:
            raise ValueError(f"masses must be a sequence of at least 2 masses, got {masses!r}")
        if not np.all(np.isfinite(m)) or np.any(m < 0) or not np.any(m > 0):
            raise ValueError(
                f"masses must be finite and >= 0 with at least one > 0, got {masses!r}"
            )
        self.masses = m
        self.n_bodies = m.size
        self.gravitational_constant = validation.positive(
            "gravitational_constant", gravitational_constant
        )
        self.gm = self.gravitational_constant * m
        self.state_labels = nbody_state_labels(self.n_bodies)
        self._mass_tuple = tuple(float(x) for x in m)  # the formulas' masses
        self._off_diagonal = 1.0 - np.eye(self.n_bodies)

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
        return np.concatenate(
            [positions.reshape(lead + (-1,)), velocities.reshape(lead + (-1,))], axis=-1
        )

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

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 3)
        out = gravitation_fast.integrate_nbody(rows, controls, self.gm, float(dt), int(substeps))
        return out.reshape(lead + (self.state_dim,))

    # ----- invariants ---------------------------------------------------------------------
    def kinetic_energy(self, state: np.ndarray) -> np.ndarray:
        """``Σ ½ m_i |v_i|²`` (:func:`~mech_envs.systems.gravitation_formulas.kinetic_energy`)."""
        return np.asarray(formulas.kinetic_energy(_record(state), self._mass_tuple))

    def potential_energy(self, state: np.ndarray) -> np.ndarray:
        """``-G Σ_{i<j} m_i m_j / |r_i - r_j|``, summed over the pairs in order (i, j ascending); pairs
        with a massless body do not interact and are skipped
        (:func:`~mech_envs.systems.gravitation_formulas.potential_energy`)."""
        return np.asarray(
            formulas.potential_energy(_record(state), self._mass_tuple, self.gravitational_constant)
        )

    def energy(self, state: np.ndarray) -> np.ndarray:
        return self.kinetic_energy(state) + self.potential_energy(state)

    def linear_momentum(self, state: np.ndarray) -> np.ndarray:
        """``Σ m_i v_i`` (:func:`~mech_envs.systems.gravitation_formulas.momenta`)."""
        return _stacked(*formulas.momenta(_record(state), self._mass_tuple)[:3])

    def angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """``Σ m_i r_i x v_i`` about the origin (:func:`~mech_envs.systems.gravitation_formulas.momenta`)."""
        return _stacked(*formulas.momenta(_record(state), self._mass_tuple)[3:])

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Energy, linear and angular momentum (the steered body's thrust changes them only if it has
        mass); for three bodies with a massless third, also its Jacobi constant (:meth:`jacobi_constant`)."""
        out = {
            "energy": self.energy(state),
            "linear_momentum": self.linear_momentum(state),
            "angular_momentum": self.angular_momentum(state),
        }
        if self.restricted:
            out["jacobi_constant"] = self.jacobi_constant(state)
        return out

    # ----- the restricted three-body problem ----------------------------------------------
    @property
    def restricted(self) -> bool:
        """Three bodies, the third massless, the primaries massive: the restricted problem."""
        return (
            self.n_bodies == 3 and self.masses[2] == 0 and self.masses[0] > 0 and self.masses[1] > 0
        )

    @property
    def mass_ratio(self) -> float:
        """μ = m_2 / (m_1 + m_2) of the two primaries (bodies 1 and 2)."""
        return float(self.masses[1] / (self.masses[0] + self.masses[1]))

    def synodic_frame(self, state: np.ndarray):
        """The co-rotating frame of primaries 1 and 2 at this instant, read from the state alone.

        Returns ``(origin, origin_velocity, axes, omega)``: the primaries' barycentre and its velocity
        (..., 3), the frame's axes as rows (..., 3, 3) — x from primary 1 to primary 2, z along their
        orbital angular momentum — and the angular velocity vector ``(r_12 x v_12) / |r_12|²`` (..., 3),
        which is the mean motion n ẑ when the primaries are on a circular orbit
        (:func:`~mech_envs.systems.gravitation_formulas.primaries_frame`).
        """
        f = self._frame(state)
        return (
            _stacked(f.ox, f.oy, f.oz),
            _stacked(f.ux, f.uy, f.uz),
            np.stack(
                [
                    _stacked(f.xx, f.xy, f.xz),
                    _stacked(f.yx, f.yy, f.yz),
                    _stacked(f.zx, f.zy, f.zz),
                ],
                axis=-2,
            ),
            _stacked(f.wx, f.wy, f.wz),
        )

    #: :meth:`synodic_frame` (once the numpy reference of a compiled copy, which the formula replaced)
    synodic_frame_reference = synodic_frame

    def _frame(self, state: np.ndarray) -> formulas.SynodicFrame:
        return formulas.primaries_frame(
            _record(state), self.n_bodies, self._mass_tuple[0], self._mass_tuple[1]
        )

    def to_synodic(self, state: np.ndarray, body: int = -1) -> np.ndarray:
        """Position and velocity (..., 6) of ``body`` in the synodic frame (barycentric, co-rotating)."""
        s = _record(state)
        return _stacked(
            *formulas.synodic_coordinates(
                s, body % self.n_bodies, self.n_bodies, self._frame(state)
            )
        )

    def from_synodic(self, state: np.ndarray, synodic: np.ndarray, body: int = -1) -> np.ndarray:
        """``state`` with ``body`` moved to the synodic position and velocity ``synodic`` (..., 6)."""
        state, synodic = np.asarray(state, dtype=np.float64), np.asarray(synodic, dtype=np.float64)
        lead = np.broadcast_shapes(state.shape[:-1], synodic.shape[:-1])
        out = np.array(np.broadcast_to(state, lead + state.shape[-1:]))
        moved = formulas.inertial_coordinates(self._frame(out), *_record(synodic))
        body, n = body % self.n_bodies, self.n_bodies
        out[..., 3 * body : 3 * body + 3] = _stacked(*moved[:3])
        out[..., 3 * (n + body) : 3 * (n + body) + 3] = _stacked(*moved[3:])
        return out

    def jacobi_constant(self, state: np.ndarray) -> np.ndarray:
        """Jacobi constant of body 3 about primaries on a circular orbit (dimensional form):

            C = 2 (G m_1 / r_13 + G m_2 / r_23) + 2 ω·(ρ x v) - |v|²,

        with ρ, v the craft's position and velocity relative to the primaries' barycentre (inertial)
        and ω the frame's rotation; equal to the textbook ``2Ω(x, y) - |ẋ|²`` in the rotating frame,
        ``Ω = ½ n² (x² + y²) + G m_1 / r_13 + G m_2 / r_23`` (Szebehely 1967 §1.6; ``-2 ×`` the
        energy in the rotating frame).  Conserved only while the primaries move on a circle
        (:func:`~mech_envs.systems.gravitation_formulas.jacobi_integral`).
        """
        return np.asarray(
            formulas.jacobi_integral(_record(state), self._frame(state), self.gm[0], self.gm[1])
        )

    def conic_about(
        self, state: np.ndarray, body: int, primary: int, dt: float
    ) -> dict[str, np.ndarray]:
        """:func:`conic` of ``body`` relative to ``primary`` about the latter's mass (``G m_primary``)."""
        body, primary = body % self.n_bodies, primary % self.n_bodies
        r, v = self.positions(state), self.velocities(state)
        return conic(
            r[..., body, :] - r[..., primary, :],
            v[..., body, :] - v[..., primary, :],
            self.gm[primary],
            dt,
        )

    def circular_primaries(self, separation: float = 1.0, phase=0.0) -> np.ndarray:
        """Positions and velocities (..., 2, 3), (..., 2, 3) of primaries 1 and 2 on their circular
        orbit in the xy plane (barycentre at rest at the origin), the line 1 -> 2 at angle ``phase``
        (:func:`~mech_envs.systems.gravitation_formulas.primaries_on_circle`)."""
        phase = np.asarray(phase, dtype=np.float64)
        c = formulas.primaries_on_circle(
            phase, self.masses[0], self.masses[1], self.gravitational_constant, separation
        )
        c = np.broadcast_arrays(phase, *c)[1:]
        r = np.stack([_stacked(*c[0:3]), _stacked(*c[3:6])], axis=-2)
        v = np.stack([_stacked(*c[6:9]), _stacked(*c[9:12])], axis=-2)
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
    return np.array(
        [bisect(-mu + eps, 1 - mu - eps), bisect(1 - mu + eps, 3.0), bisect(-3.0, -mu - eps)]
    )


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
    """Relative two-body motion ``r'' = -γ r / |r|³ + a_thrust`` (Kepler's problem, with a thruster).

    Args:
        gamma: ``γ = G (m_1 + m_2) > 0``; default ``4π²`` AU³/yr² (the Sun: lengths in AU, time in yr).

    Control: thrust acceleration ``(a_x, a_y, a_z)`` in length/time² (AU/yr² by default).
    """

    state_labels = ("x", "y", "z", "vx", "vy", "vz")
    control_labels = ("thrust_x", "thrust_y", "thrust_z")

    def __init__(self, gamma: float = GAMMA_SUN_AU_YR):
        self.gamma = validation.positive("gamma", gamma)

    def derivative(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """``(v, -γ r / |r|³ + u)``: the kernel's own acceleration
        (:func:`~mech_envs.systems.gravitation_fast.kepler_acceleration`) on numpy arrays."""
        x, y, z, vx, vy, vz = np.moveaxis(np.asarray(state, dtype=np.float64), -1, 0)
        ux, uy, uz = np.moveaxis(np.asarray(control, dtype=np.float64), -1, 0)
        rates = (vx, vy, vz, *gravitation_fast.kepler_acceleration(x, y, z, ux, uy, uz, self.gamma))
        return np.stack(np.broadcast_arrays(*rates), axis=-1)

    def _integrate_fast(self, state, control, dt, substeps):
        rows, controls, lead = fast_path.as_rows(state, control, 3)
        return gravitation_fast.integrate_two_body(
            rows, controls, self.gamma, float(dt), int(substeps)
        ).reshape(lead + (6,))

    def _conic(self, state: np.ndarray) -> formulas.Conic:
        return _conic_of(
            np.asarray(state, dtype=np.float64), self.gamma, 0.0
        )  # dt: the look-ahead, unused here

    def energy(self, state: np.ndarray) -> np.ndarray:
        """Specific orbital energy ``ε = |v|²/2 - γ/|r|`` (per unit reduced mass)."""
        return np.asarray(self._conic(state).energy)

    def angular_momentum(self, state: np.ndarray) -> np.ndarray:
        """Specific angular momentum ``h = r x v``; twice the areal velocity (Kepler's second law)."""
        c = self._conic(state)
        return _stacked(c.hx, c.hy, c.hz)

    def eccentricity_vector(self, state: np.ndarray) -> np.ndarray:
        """Laplace-Runge-Lenz vector / γ: ``e = v x h / γ - r / |r|``, pointing to periapsis."""
        c = self._conic(state)
        return _stacked(c.ex, c.ey, c.ez)

    def invariants(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Energy, angular momentum and eccentricity vector, from the state's conic
        (:func:`~mech_envs.systems.gravitation_formulas.conic_elements`)."""
        c = self._conic(state)
        return {
            "energy": np.asarray(c.energy),
            "angular_momentum": _stacked(c.hx, c.hy, c.hz),
            "eccentricity_vector": _stacked(c.ex, c.ey, c.ez),
        }

    def validate_state(self, state) -> np.ndarray:
        s = super().validate_state(state)
        if not np.linalg.norm(s[:3]) > 0:
            raise ValueError("state: the relative position (x, y, z) must be nonzero (a collision)")
        return s

    def elements(self, state: np.ndarray) -> dict[str, np.ndarray]:
        return elements_from_state(state, self.gamma)

    def state_from_elements(self, **elements) -> np.ndarray:
        return state_from_elements(gamma=self.gamma, **elements)


def _conic_of(state: np.ndarray, gm, dt: float) -> formulas.Conic:
    """:func:`~mech_envs.systems.gravitation_formulas.conic_elements` of relative state(s) (..., 6)."""
    with np.errstate(
        divide="ignore", invalid="ignore"
    ):  # a parabola's a = inf, a circle's e = 0 direction
        return formulas.conic_elements(*_record(state), gm, dt)


def _relative(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    r, v = np.broadcast_arrays(np.asarray(r, dtype=np.float64), np.asarray(v, dtype=np.float64))
    return np.concatenate([r, v], axis=-1)


def eccentricity_vector(r: np.ndarray, v: np.ndarray, gamma) -> np.ndarray:
    """``e = v x (r x v) / γ - r / |r|`` (..., 3) of the conic through relative position r and velocity v."""
    c = _conic_of(_relative(r, v), gamma, 0.0)
    return _stacked(c.ex, c.ey, c.ez)


def semi_major_axis(r: np.ndarray, v: np.ndarray, gamma) -> np.ndarray:
    """``a = -γ / 2ε``, ``ε = |v|²/2 - γ/|r|`` (negative for hyperbolae, inf for a parabola), batched."""
    return np.asarray(_conic_of(_relative(r, v), gamma, 0.0).a)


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
    h_hat = np.where(
        radial[..., None], np.array([0.0, 0.0, 1.0]), h / np.where(radial, 1.0, h_norm)[..., None]
    )
    inclination = np.arctan2(np.hypot(h[..., 0], h[..., 1]), h[..., 2])
    node = np.stack([-h[..., 1], h[..., 0], np.zeros_like(h_norm)], axis=-1)
    node_norm = _norm(node)
    equatorial = node_norm <= 1e-12 * h_norm
    node_hat = np.where(
        equatorial[..., None],
        np.array([1.0, 0.0, 0.0]),
        node / np.where(equatorial, 1.0, node_norm)[..., None],
    )
    ascending_node = np.where(equatorial, 0.0, np.arctan2(node_hat[..., 1], node_hat[..., 0]))
    circular = e <= 1e-12
    p_hat = np.where(
        circular[..., None], node_hat, e_vec / np.where(circular, 1.0, e)[..., None]
    )  # toward periapsis
    node_normal = cross(h_hat, node_hat)
    periapsis_argument = np.where(
        circular, 0.0, np.arctan2(arrays.dot(p_hat, node_normal), arrays.dot(p_hat, node_hat))
    )
    q_hat = cross(h_hat, p_hat)
    true_anomaly = np.arctan2(arrays.dot(r, q_hat), arrays.dot(r, p_hat))
    return {
        "a": a,
        "e": e,
        "inclination": inclination,
        "ascending_node": ascending_node,
        "periapsis_argument": periapsis_argument,
        "true_anomaly": true_anomaly,
    }


def state_from_elements(
    a,
    e,
    inclination=0.0,
    ascending_node=0.0,
    periapsis_argument=0.0,
    true_anomaly=0.0,
    gamma: float = GAMMA_SUN_AU_YR,
) -> np.ndarray:
    """Relative state (..., 6) of an elliptic orbit (``a > 0``, ``0 <= e < 1``), broadcast over inputs.

    Perifocal position ``p / (1 + e cos ν) (cos ν, sin ν, 0)`` and velocity ``sqrt(γ/p) (-sin ν,
    e + cos ν, 0)``, ``p = a (1 - e²)``, rotated by ``R_z(Ω) R_x(i) R_z(ω)`` (Danby §6.3; Vallado §2.6).
    """
    a, e, i, big_omega, omega, nu = np.broadcast_arrays(
        *(
            np.asarray(x, dtype=np.float64)
            for x in (a, e, inclination, ascending_node, periapsis_argument, true_anomaly)
        )
    )
    if np.any(~np.isfinite(a) | (a <= 0)):
        raise ValueError(f"a must be finite and > 0 (an ellipse), got {a}")
    if np.any(~np.isfinite(e) | (e < 0) | (e >= 1)):
        raise ValueError(f"e must lie in [0, 1) (an ellipse), got {e}")
    return _stacked(*formulas.elliptic_state(a, e, i, big_omega, omega, nu, gamma))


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


def step_too_coarse(
    separation: np.ndarray, gm: np.ndarray, h: float, limit: float = 1.0
) -> np.ndarray:
    """A fixed-step close-encounter test: True where an RK4 step ``h`` spans more than ``limit`` rad of
    the local circular-orbit angle, ``h sqrt(G m / r³) > limit`` (RK4 then loses its accuracy; raise
    ``substeps``).  Batched over the leading axes of ``separation`` and ``gm``
    (:func:`~mech_envs.systems.gravitation_formulas.too_coarse`)."""
    with np.errstate(divide="ignore"):
        return np.asarray(formulas.too_coarse(separation, gm, h, limit))


def periapsis_distance(rel_r: np.ndarray, rel_v: np.ndarray, gm) -> np.ndarray:
    """Periapsis ``q = p / (1 + e)`` of the two-body conic about a mass ``gm`` through the relative
    position and velocity (..., 3): ``p = |r x v|² / gm``, e from the eccentricity vector."""
    return np.asarray(_conic_of(_relative(rel_r, rel_v), gm, 0.0).periapsis)


def conic(rel_r: np.ndarray, rel_v: np.ndarray, gm, dt: float) -> dict[str, np.ndarray]:
    """The two-body conic about a mass ``gm`` through relative position(s) and velocity(ies) (..., 3),
    what the tasks read from it: ``r`` = |rel_r|, ``a`` (:func:`semi_major_axis`), ``e_vec``
    (:func:`eccentricity_vector`, (..., 3)), ``e`` = |e_vec| and ``closest`` (the smallest
    distance expected within ``dt``): :func:`~mech_envs.systems.gravitation_formulas.conic_elements` on arrays.
    """
    c = _conic_of(_relative(rel_r, rel_v), gm, dt)
    return {
        "r": np.asarray(c.r),
        "a": np.asarray(c.a),
        "e_vec": _stacked(c.ex, c.ey, c.ez),
        "e": np.asarray(c.e),
        "closest": np.asarray(c.closest),
    }


#: :func:`conic` (once the numpy reference of a compiled copy, which the formula replaced)
conic_reference = conic


# ----- Lagrange's equilateral solution of the general three-body problem ----------------------------
def lagrange_triangle(masses, gravitational_constant: float = 1.0, side: float = 1.0):
    """Lagrange's (1772) equilateral solution of three bodies of any masses: positions ``(..., 3, 2)``
    of the bodies relative to their centre of mass in the plane of motion, vertices counterclockwise
    (body 1 -> 2 along +x, body 3 above), and the angular rate ``Ω = sqrt(G M / a³)`` (``M`` the total
    mass, ``a`` the side) at which the rigid triangle rotates about the centre of mass, counterclockwise
    (Danby, *Fundamentals of Celestial Mechanics* §8.5; Szebehely 1967 §1.9).  Batched over the leading
    axes of ``masses`` (..., 3)."""
    m = np.asarray(masses, dtype=np.float64)
    total = m.sum(axis=-1)
    side = np.asarray(side, dtype=np.float64)
    unit = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.5 * np.sqrt(3.0)]])
    vertices = side[..., None, None] * unit
    centre = np.einsum("...i,...ij->...j", m, vertices) / total[..., None]
    rate = np.sqrt(gravitational_constant * total / side**3)
    return vertices - centre[..., None, :], rate


def routh_value(masses) -> np.ndarray:
    """``27 (m1 m2 + m2 m3 + m3 m1) / (m1 + m2 + m3)²``: Routh's criterion (1875) says the Lagrange
    triangle is linearly stable when this is below 1 (a dominant mass, as the Sun-Jupiter Trojans) and
    unstable above (9 for equal masses)."""
    m = np.asarray(masses, dtype=np.float64)
    m1, m2, m3 = m[..., 0], m[..., 1], m[..., 2]
    return 27.0 * (m1 * m2 + m2 * m3 + m3 * m1) / (m1 + m2 + m3) ** 2


def planar_rotating_rates(system: NBody, rate: float, rho: np.ndarray, u: np.ndarray, thrust):
    """The planar N-body equations in a frame rotating at ``rate`` about the origin (ẑ):
    ``ρ_i' = u_i``, ``u_i' = g_i(ρ) + Ω² ρ_i - 2 Ω ẑ x u_i`` (+ ``thrust`` on body N), with ``g`` the
    inertial gravitational accelerations of ``system`` (:meth:`NBody.accelerations`: the equations
    written once) and the centrifugal and Coriolis terms of the rotating frame (Goldstein §4.10).
    ``rho``, ``u`` (N, 2); returns ``(ρ', u')``, each (N, 2)."""
    n = system.n_bodies
    state = np.zeros(6 * n)
    state[: 3 * n] = np.concatenate([rho, np.zeros((n, 1))], axis=1).ravel()
    acceleration = system.accelerations(state)[:, :2] + rate**2 * rho
    acceleration += 2.0 * rate * np.stack([u[:, 1], -u[:, 0]], axis=1)
    acceleration[-1] += np.asarray(thrust, dtype=np.float64)
    return u.copy(), acceleration


def triangle_linearisation(
    masses, gravitational_constant: float = 1.0, side: float = 1.0, step: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``δz' = A δz + B a`` about :func:`lagrange_triangle` in the frame co-rotating with
    it: ``z = (ρ_1, ρ_2, ρ_3, u_1, u_2, u_3)`` (planar positions and velocities, each (x, y), 12
    components) and ``a`` the thrust acceleration on body 3 in the frame's axes (2).  Central
    differences of :func:`planar_rotating_rates` (error ~1e-10).  Its nontrivial eigenvalues are the
    roots of Routh's quartic ``λ⁴ + Ω² λ² + (27/4) β Ω⁴ = 0``, ``β = Σ m_i m_j / M²``
    (tests/test_lagrange_triangle.py): ``λ = Ω (±1/√2 ± i)`` for equal masses."""
    system = NBody(masses, gravitational_constant)
    positions, rate = lagrange_triangle(system.masses, gravitational_constant, side)

    def rates(z, thrust):
        rho_dot, u_dot = planar_rotating_rates(
            system, float(rate), z[:6].reshape(3, 2), z[6:].reshape(3, 2), thrust
        )
        return np.concatenate([rho_dot.ravel(), u_dot.ravel()])

    z0 = np.concatenate([positions.ravel(), np.zeros(6)])
    a = np.zeros((12, 12))
    b = np.zeros((12, 2))
    h = step * side
    for i in range(12):
        e = np.zeros(12)
        e[i] = h
        a[:, i] = (rates(z0 + e, np.zeros(2)) - rates(z0 - e, np.zeros(2))) / (2 * h)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        b[:, j] = (rates(z0, e) - rates(z0, -e)) / (2 * h)
    return a, b


def triangle_reduction(masses, positions: np.ndarray) -> np.ndarray:
    """The 12 x 12 projection ``Π`` (rank 7) of a co-rotating offset ``δz`` (as
    :func:`triangle_linearisation`'s) onto its shape and rotation rate: the centre of mass's offset
    and velocity removed, and the rigid rotation ``α ẑ x c_i`` with ``α = Σ m_i c_i x δρ_i / Σ m_i
    |c_i|²`` removed from the positions — to first order, what the frame of best mass-weighted fit
    (Eckart's conditions, Eckart 1935) reads from a state: LagrangeTriangle-v0's observation.
    ``positions``: the reference vertices ``c_i`` (3, 2) about the centre of mass.  The dynamics
    does not feel what Π removes (``Π A = Π A Π``), so ``(Π A, Π B)`` on Π's range is the reduced
    system an LQR acts on."""
    m = np.asarray(masses, dtype=np.float64)
    weights = m / m.sum()
    centre = np.kron(np.tile(weights, (3, 1)), np.eye(2))  # δR of each body's slot
    normal = np.stack([-positions[:, 1], positions[:, 0]], axis=1).ravel()  # ẑ x c_i
    inertia = float(np.sum(m * np.sum(positions**2, axis=1)))
    rotation = np.outer(normal, normal * np.repeat(m, 2)) / inertia
    out = np.zeros((12, 12))
    out[:6, :6] = np.eye(6) - centre - rotation
    out[6:, 6:] = np.eye(6) - centre
    return out
