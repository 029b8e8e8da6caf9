"""The gravitation systems against references nobody here wrote: REBOUND's IAS15, the figure-eight
choreography, Kepler's laws, conservation laws, the Jacobi constant, the L1 literature values."""

import numpy as np
import pytest

from mech_envs.systems.gravitation import (
    GAMMA_SUN_AU_YR,
    PLANETS,
    NBody,
    TwoBody,
    collinear_lagrange_points,
    collinear_linearisation,
    elements_from_state,
    planet_state,
    state_from_elements,
)

MU_EARTH_MOON = 0.01215

# Chenciner & Montgomery (2000) figure-eight, initial conditions of Simó as quoted by them: G = m = 1.
FIGURE_EIGHT_R1 = np.array([0.97000436, -0.24308753, 0.0])
FIGURE_EIGHT_V3 = np.array([-0.93240737, -0.86473146, 0.0])
FIGURE_EIGHT_PERIOD = 6.32591398


def figure_eight_state(system):
    r = np.array([FIGURE_EIGHT_R1, -FIGURE_EIGHT_R1, np.zeros(3)])
    v = np.array([-0.5 * FIGURE_EIGHT_V3, -0.5 * FIGURE_EIGHT_V3, FIGURE_EIGHT_V3])
    return system.pack(r, v)


def hierarchical_triple():
    """A Sun-Jupiter-like pair with a massless body on a 0.4-unit orbit around the heavy one."""
    system = NBody((1.0, 1e-3, 0.0), gravitational_constant=1.0)
    r = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.05], [0.0, 0.4, 0.0]])
    v = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.5811, 0.0, 0.1]])
    v[0] = -1e-3 * v[1]  # barycentre at rest
    return system, system.pack(r, v)


def rebound_run(system, state, t):
    rebound = pytest.importorskip("rebound")
    sim = rebound.Simulation()
    sim.G = system.gravitational_constant
    sim.integrator = "ias15"
    r, v = system.positions(state), system.velocities(state)
    for m, ri, vi in zip(system.masses, r, v):
        sim.add(m=m, x=ri[0], y=ri[1], z=ri[2], vx=vi[0], vy=vi[1], vz=vi[2])
    sim.integrate(t, exact_finish_time=1)
    rp = np.array([[p.x, p.y, p.z] for p in sim.particles])
    vp = np.array([[p.vx, p.vy, p.vz] for p in sim.particles])
    return system.pack(rp, vp)


# ----- N-body ---------------------------------------------------------------------------------
def test_nbody_matches_rebound_ias15_hierarchical_triple():
    system, x0 = hierarchical_triple()
    t = 2.0  # ~1.2 orbits of the inner body: far from any close encounter, not chaotic
    ours = system.integrate(x0, np.zeros(3), t, 4000)
    ref = rebound_run(system, x0, t)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-9)


def test_nbody_matches_rebound_ias15_unequal_masses():
    system = NBody(
        (3.0, 4.0, 5.0), gravitational_constant=1.0
    )  # Burrau's Pythagorean problem, early part
    x0 = system.pack(
        np.array([[1.0, 3.0, 0.0], [-2.0, -1.0, 0.0], [1.0, -1.0, 0.0]]), np.zeros((3, 3))
    )
    t = 1.0  # before the first close approach (t ≈ 1.9)
    ours = system.integrate(x0, np.zeros(3), t, 2000)
    np.testing.assert_allclose(ours, rebound_run(system, x0, t), rtol=0, atol=1e-9)


def test_figure_eight_returns_after_its_period_and_is_a_choreography():
    system = NBody((1.0, 1.0, 1.0))
    x0 = figure_eight_state(system)
    third = system.integrate(x0, np.zeros(3), FIGURE_EIGHT_PERIOD / 3, 1000)
    r0, r3 = system.positions(x0), system.positions(third)
    # after T/3 each body is where the next one started: r1 -> r3's start, r2 -> r1's, r3 -> r2's
    np.testing.assert_allclose(r3[[1, 2, 0]], r0, atol=2e-6)
    full = system.integrate(third, np.zeros(3), 2 * FIGURE_EIGHT_PERIOD / 3, 2000)
    np.testing.assert_allclose(full, x0, atol=2e-6)
    assert np.linalg.norm(system.linear_momentum(x0)) < 1e-8


def test_nbody_conserves_energy_and_momenta():
    system, x0 = hierarchical_triple()
    x1 = system.integrate(x0, np.zeros(3), 5.0, 5000)
    i0, i1 = system.invariants(x0), system.invariants(x1)
    assert abs(i1["energy"] - i0["energy"]) / abs(i0["energy"]) < 1e-10
    np.testing.assert_allclose(i1["linear_momentum"], i0["linear_momentum"], atol=1e-14)
    np.testing.assert_allclose(i1["angular_momentum"], i0["angular_momentum"], atol=1e-11)


def test_massless_body_feels_gravity_and_thrust_but_exerts_nothing():
    system = NBody((1.0, 0.0))
    x0 = system.pack(
        np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    )
    d = system.derivative(x0, np.array([0.0, 0.0, 0.25]))
    np.testing.assert_array_equal(d[6:9], 0.0)  # the heavy body feels nothing
    np.testing.assert_allclose(d[9:], [-1.0, 0.0, 0.25])
    # a massless body's circular orbit of radius 1 about G M = 1 has period 2π
    x1 = system.integrate(x0, np.zeros(3), 2 * np.pi, 2000)
    np.testing.assert_allclose(x1, x0, atol=1e-9)


def test_nbody_batched_and_equal_to_two_body():
    """Two bodies (eq. 4) reduce to the relative problem (eq. 5) with γ = G (m1 + m2)."""
    nbody, two = NBody((2.0, 0.5), gravitational_constant=1.5), TwoBody(gamma=1.5 * 2.5)
    rel = state_from_elements(1.0, 0.3, 0.2, 0.4, 0.1, 0.0, gamma=two.gamma)
    r = np.array([-0.5 / 2.5 * rel[:3], 2.0 / 2.5 * rel[:3]])
    v = np.array([-0.5 / 2.5 * rel[3:], 2.0 / 2.5 * rel[3:]])
    x0 = nbody.pack(r, v)
    x1 = nbody.integrate(np.stack([x0, x0]), np.zeros((2, 3)), 1.3, 800)[1]
    rel1 = two.integrate(rel, np.zeros(3), 1.3, 800)
    np.testing.assert_allclose(
        np.concatenate([x1[3:6] - x1[:3], x1[9:] - x1[6:9]]), rel1, atol=1e-10
    )


def test_rk4_fourth_order_convergence_nbody():
    system, x0 = hierarchical_triple()
    ref = system.integrate(x0, np.zeros(3), 1.0, 3200)
    errors = [np.max(np.abs(system.integrate(x0, np.zeros(3), 1.0, n) - ref)) for n in (100, 200)]
    assert 13.0 < errors[0] / errors[1] < 19.0


def test_nbody_bad_parameters():
    with pytest.raises(ValueError, match="masses"):
        NBody((1.0,))
    with pytest.raises(ValueError, match="masses"):
        NBody((1.0, -1.0))
    with pytest.raises(ValueError, match="masses"):
        NBody((0.0, 0.0))
    with pytest.raises(ValueError, match="gravitational_constant"):
        NBody((1.0, 1.0), gravitational_constant=0.0)
    with pytest.raises(ValueError, match="state"):
        NBody((1.0, 1.0)).validate_state(np.zeros(12))


# ----- two-body and Kepler ----------------------------------------------------------------------
@pytest.mark.parametrize("planet", sorted(PLANETS))
def test_kepler_third_law_and_equal_areas(planet):
    a, e = PLANETS[planet]
    system = TwoBody()
    x0 = planet_state(planet)  # at perihelion
    period = a**1.5  # P² = a³ in years and AU
    steps = 400
    traj = [x0]
    for _ in range(steps):
        traj.append(system.integrate(traj[-1], np.zeros(3), period / steps, 5))
    traj = np.array(traj)
    np.testing.assert_allclose(traj[-1], x0, atol=1e-7 * a, rtol=0)  # back after one period
    r = np.linalg.norm(traj[:, :3], axis=-1)
    assert abs(r[steps // 2] - a * (1 + e)) < 1e-7 * a  # aphelion at half the period
    # Kepler II: the area swept in each quarter period (sum of thin triangles) is πab / 4
    b = a * np.sqrt(1 - e * e)
    triangles = 0.5 * np.abs(np.cross(traj[:-1, :3], traj[1:, :3])[:, 2])
    quarters = triangles.reshape(4, -1).sum(axis=1)
    np.testing.assert_allclose(
        quarters, np.pi * a * b / 4, rtol=1e-4
    )  # the chord error of the triangles
    h = np.linalg.norm(system.angular_momentum(traj), axis=-1)
    np.testing.assert_allclose(h, 2 * np.pi * a * b / period, rtol=1e-9)


def test_two_body_matches_dop853_under_thrust():
    solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp
    system = TwoBody()
    x0 = state_from_elements(1.2, 0.4, 0.3, 1.0, 2.0, 0.5)
    thrust = np.array([0.3, -0.2, 0.1])
    ref = solve_ivp(
        lambda t, x: system.derivative(x, thrust),
        (0.0, 0.7),
        x0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    ).y[:, -1]
    np.testing.assert_allclose(system.integrate(x0, thrust, 0.7, 700), ref, atol=1e-9)


def test_two_body_invariants_conserved_and_rk4_order():
    system = TwoBody()
    x0 = state_from_elements(1.0, 0.6, 0.5, 0.2, 1.1, 0.0)
    x1 = system.integrate(x0, np.zeros(3), 3.0, 6000)
    for key, v0 in system.invariants(x0).items():
        np.testing.assert_allclose(
            system.invariants(x1)[key], v0, atol=1e-8 * np.max(np.abs(v0)), err_msg=key
        )
    ref = system.integrate(x0, np.zeros(3), 0.5, 4000)
    errors = [np.max(np.abs(system.integrate(x0, np.zeros(3), 0.5, n) - ref)) for n in (200, 400)]
    assert 13.0 < errors[0] / errors[1] < 19.0


def test_elements_round_trip_batched():
    rng = np.random.default_rng(0)
    n = 50
    el = dict(
        a=rng.uniform(0.3, 30, n),
        e=rng.uniform(0.01, 0.9, n),
        inclination=rng.uniform(0.05, 3.0, n),
        ascending_node=rng.uniform(-3, 3, n),
        periapsis_argument=rng.uniform(-3, 3, n),
        true_anomaly=rng.uniform(-3, 3, n),
    )
    states = state_from_elements(**el)
    back = elements_from_state(states, GAMMA_SUN_AU_YR)
    for key, value in el.items():
        np.testing.assert_allclose(back[key], value, rtol=1e-9, atol=1e-9, err_msg=key)
    circular = elements_from_state(
        state_from_elements(1.0, 0.0, 0.0, 0.0, 0.0, 1.0), GAMMA_SUN_AU_YR
    )
    assert abs(circular["e"]) < 1e-12 and abs(circular["true_anomaly"] - 1.0) < 1e-12
    with pytest.raises(ValueError, match="e must"):
        state_from_elements(1.0, 1.2)
    with pytest.raises(ValueError, match="gamma"):
        TwoBody(gamma=-1.0)


# ----- the restricted three-body problem --------------------------------------------------------
def restricted_state(system, synodic, phase=0.3):
    r, v = system.circular_primaries(1.0, phase)
    x = system.pack(np.concatenate([r, np.zeros((1, 3))]), np.concatenate([v, np.zeros((1, 3))]))
    return system.from_synodic(x, synodic)


def test_l1_position_jacobi_constant_and_eigenvalues():
    mu = MU_EARTH_MOON
    l1 = collinear_lagrange_points(mu)[0]
    # Koon, Lo, Marsden & Ross (2011), Earth-Moon: L1 0.1509 from the Moon, C(L1) = 3.1883
    assert abs((1 - mu - l1) - 0.1509) < 1e-4
    system = NBody((1 - mu, mu, 0.0))
    x = restricted_state(system, np.array([l1, 0, 0, 0, 0, 0]))
    assert abs(system.jacobi_constant(x) - 3.1883) < 1e-4
    # an equilibrium of the inertial three-body flow seen in the rotating frame
    # an equilibrium co-rotating at n = 1: gravity supplies exactly the centripetal acceleration -n² ρ
    np.testing.assert_allclose(
        system.derivative(x, np.zeros(3))[15:], -system.positions(x)[2], atol=1e-12
    )
    # the linearisation from the inertial flow: M(t) = exp(A t) by finite differences of the flow map
    t, eps = 0.2, 1e-6
    base = system.to_synodic(system.integrate(x, np.zeros(3), t, 200))
    cols = []
    for k in range(6):
        dx = np.zeros(6)
        dx[k] = eps
        cols.append(
            (
                system.to_synodic(
                    system.integrate(
                        restricted_state(system, np.array([l1, 0, 0, 0, 0, 0]) + dx),
                        np.zeros(3),
                        t,
                        200,
                    )
                )
                - base
            )
            / eps
        )
    rates = np.log(np.linalg.eigvals(np.array(cols).T).astype(complex)) / t
    growth = np.max(rates.real)
    assert abs(growth - 2.932) < 2e-3  # KLMR 2011: λ ≈ 2.932 for Earth-Moon L1
    expected = np.sort_complex(np.linalg.eigvals(collinear_linearisation(mu)))
    np.testing.assert_allclose(
        np.sort(np.abs(rates.imag)), np.sort(np.abs(expected.imag)), atol=1e-4
    )
    assert abs(np.max(expected.real) - growth) < 1e-4


def test_jacobi_constant_conserved_by_the_inertial_integration():
    mu = MU_EARTH_MOON
    system = NBody((1 - mu, mu, 0.0))
    x0 = restricted_state(system, np.array([0.5, 0.3, 0.05, 0.1, 0.2, 0.0]), phase=1.0)
    x1 = system.integrate(
        x0, np.zeros(3), 3.0, 6000
    )  # passes 0.10 from the Earth: h = 5e-4 resolves it
    assert abs(system.jacobi_constant(x1) - system.jacobi_constant(x0)) < 5e-9
    assert "jacobi_constant" in system.invariants(x0) and "jacobi_constant" not in NBody(
        (1.0, 1.0, 1.0)
    ).invariants(figure_eight_state(NBody()))
    # the primaries stay on their unit circle at unit mean motion
    r = system.positions(x1)
    assert abs(np.linalg.norm(r[1] - r[0]) - 1.0) < 1e-12
    np.testing.assert_allclose(system.synodic_frame(x1)[3], [0, 0, 1], atol=1e-12)


def test_synodic_round_trip():
    system = NBody((1 - MU_EARTH_MOON, MU_EARTH_MOON, 0.0))
    s = np.array([0.3, -0.2, 0.1, 0.05, 0.4, -0.3])
    x = restricted_state(system, s, phase=2.0)
    np.testing.assert_allclose(system.to_synodic(x), s, atol=1e-14)
