"""The compiled fast path (mech_envs.fast plug-ins) against the pure-numpy reference path, to 1e-12."""

import gymnasium as gym
import numpy as np
import pytest

import mech_envs
from mech_envs import fast, rotations
from mech_envs.systems.rigid_body import RigidBody

pytestmark = pytest.mark.skipif(fast.numba is None, reason="numba is not installed")

RIGID_BODIES = {
    "free triaxial, body torque": (RigidBody((0.5, 1 / 3, 0.25)), 0.1),
    "heavy symmetric top, inertial torque": (
        RigidBody((5.5625e-5, 5.5625e-5, 3.125e-5), 0.1, 0.02, 9.81, "inertial"),
        0.005,
    ),
    "heavy asymmetric body, body torque": (RigidBody((0.3, 0.4, 0.5), 2.0, -0.1, 9.81), 0.01),
}


def random_rigid_states(rng, count, rate):
    return np.concatenate(
        [rotations.random(rng, count), rng.normal(0.0, rate, (count, 3))], axis=-1
    )


@pytest.mark.parametrize("name", RIGID_BODIES)
def test_rigid_body_kernel_matches_reference(name):
    system, dt = RIGID_BODIES[name]
    rng = np.random.default_rng(0)
    rate = 200.0 if system.mgR and system.symmetric else 3.0
    states = random_rigid_states(rng, 256, rate)
    controls = rng.normal(0.0, 0.05, (256, 3))
    assert system.fast_integrator() is not None
    for substeps in (1, 10):
        fast_out = system.integrate(states, controls, dt, substeps)
        reference = system.integrate_reference(states, controls, dt, substeps)
        np.testing.assert_allclose(fast_out, reference, rtol=1e-12, atol=1e-12 * rate)
    # one state, and one control broadcast over a batch, through the same kernel
    np.testing.assert_allclose(
        system.integrate(states[3], controls[3], dt, 10),
        system.integrate_reference(states[3], controls[3], dt, 10),
        rtol=1e-12,
        atol=1e-12 * rate,
    )
    np.testing.assert_allclose(
        system.integrate(states[:5], controls[0], dt, 10),
        system.integrate_reference(states[:5], controls[0], dt, 10),
        rtol=1e-12,
        atol=1e-12 * rate,
    )


@pytest.mark.parametrize("env_id", mech_envs.ENV_IDS)
def test_every_fast_system_matches_reference_on_its_task(env_id):
    """Generic over ids: wherever a system has a kernel, a rollout of its task agrees with the reference."""
    env = gym.make(env_id).unwrapped
    system = env.system
    if system.fast_integrator() is None:
        pytest.skip(f"{type(system).__name__} has no fast path")
    states = np.stack([env.reset(seed=s)[0] is not None and env.state for s in range(8)])
    rng = np.random.default_rng(1)
    scale = max(float(np.abs(states).max()), 1.0)
    a = b = states
    for _ in range(20):
        actions = rng.uniform(-1, 1, (8, env.action_dim))
        controls = env.physical_control(actions, a)
        a = system.integrate(a, controls, env.dt, env.substeps)
        b = system.integrate_reference(b, controls, env.dt, env.substeps)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale)


def test_disabling_the_fast_path_uses_the_reference(monkeypatch):
    system, dt = RIGID_BODIES["free triaxial, body torque"]
    monkeypatch.setattr(system, "integrate_reference", lambda *args: "reference")
    assert isinstance(
        system.integrate(np.r_[1.0, 0, 0, 0, 0, 1, 0], np.zeros(3), dt, 10), np.ndarray
    )  # the kernel, not the reference
    monkeypatch.setattr(fast, "ENABLED", False)
    assert system.integrate(np.r_[1.0, 0, 0, 0, 0, 1, 0], np.zeros(3), dt, 10) == "reference"


@pytest.mark.parametrize("name", RIGID_BODIES)
def test_integrate_leaves_its_input_alone(name):
    """The kernels work in place on a private copy: a caller's state (one row or many) is untouched."""
    system, dt = RIGID_BODIES[name]
    rng = np.random.default_rng(2)
    for states in (
        random_rigid_states(rng, 1, 1.0)[0],
        random_rigid_states(rng, 5, 1.0),
        random_rigid_states(rng, 1, 1.0),
    ):
        before = states.copy()
        system.integrate(states, np.zeros(3), dt, 10)
        np.testing.assert_array_equal(states, before)


@pytest.mark.parametrize("shape", [(3,), (7,), (50, 3), (40, 4), (6, 5, 7)])
def test_array_helpers_have_numpys_bits(shape):
    from mech_envs import arrays

    rng = np.random.default_rng(3)
    a, b = rng.normal(size=shape) * 10 ** rng.uniform(-8, 8, shape), rng.normal(size=shape)
    np.testing.assert_array_equal(arrays.sum_last(a), np.sum(a, axis=-1))
    np.testing.assert_array_equal(arrays.dot(a, b), np.sum(a * b, axis=-1))
    np.testing.assert_array_equal(arrays.norm(a), np.linalg.norm(a, axis=-1))
    bad = a.copy()
    bad.reshape(-1)[::5] = np.nan
    bad.reshape(-1)[::7] = -np.inf
    np.testing.assert_array_equal(arrays.all_finite(bad), np.all(np.isfinite(bad), axis=-1))
    np.testing.assert_array_equal(arrays.all_finite(a), np.all(np.isfinite(a), axis=-1))
    if shape[-1] == 3:
        np.testing.assert_array_equal(arrays.cross(a, b), np.cross(a, b))
        np.testing.assert_array_equal(
            arrays.cross(a, b[..., :1, :] if b.ndim > 1 else b),
            np.cross(a, b[..., :1, :] if b.ndim > 1 else b),
        )


# ----- the Lagrangian family (systems/lagrangian_family_fast.py) -------------------------------
from mech_envs.systems.sliding_wedge import SlidingWedge  # noqa: E402
from mech_envs.systems.spherical_pendulum import SphericalPendulum  # noqa: E402


def random_wedge_states(rng, count):
    return np.stack(
        [
            rng.uniform(-1.0, 3.0, count),
            rng.normal(0.0, 2.0, count),
            rng.normal(0.0, 5.0, count),
            rng.normal(0.0, 3.0, count),
        ],
        -1,
    )


def random_bob_states(rng, count, length=0.8):
    """Near the sphere, not on it: the Baumgarte terms and the projection both act."""
    return np.concatenate(
        [
            length * rotations.random(rng, count)[:, 1:] * rng.uniform(0.9, 1.1, (count, 1)),
            rng.normal(0.0, 3.0, (count, 3)),
        ],
        axis=-1,
    )


LAGRANGIAN_FAMILY = {
    "sliding wedge, 30°": (
        SlidingWedge(),
        lambda rng, n: (random_wedge_states(rng, n), rng.uniform(-10.0, 10.0, (n, 1))),
        0.05,
    ),
    "sliding wedge, steep, low g": (
        SlidingWedge(angle=1.3, incline_length=0.7, gravity=1.6),
        lambda rng, n: (random_wedge_states(rng, n), rng.normal(0.0, 3.0, (n, 1))),
        0.2,
    ),
    "spherical pendulum": (
        SphericalPendulum(mass=1.3, length=0.8),
        lambda rng, n: (random_bob_states(rng, n), rng.uniform(-2.0, 2.0, (n, 2))),
        0.05,
    ),
    "spherical pendulum, no stabilisation": (
        SphericalPendulum(mass=0.4, length=2.0, gravity=3.0, stabilization=0.0),
        lambda rng, n: (random_bob_states(rng, n, 2.0), rng.uniform(-1.0, 1.0, (n, 2))),
        0.1,
    ),
}


@pytest.mark.parametrize("name", LAGRANGIAN_FAMILY)
def test_lagrangian_family_kernel_matches_reference(name):
    system, sample, dt = LAGRANGIAN_FAMILY[name]
    states, controls = sample(np.random.default_rng(4), 257)
    scale = float(np.abs(states).max())
    assert system.fast_integrator() is not None
    for substeps in (1, 10):
        np.testing.assert_allclose(
            system.integrate(states, controls, dt, substeps),
            system.integrate_reference(states, controls, dt, substeps),
            rtol=1e-12,
            atol=1e-12 * scale,
        )
    # one state; one control broadcast over a batch; a (2, 3, n) batch
    for s, c in (
        (states[3], controls[3]),
        (states[:5], controls[0]),
        (states[:6].reshape(2, 3, -1), controls[:6].reshape(2, 3, -1)),
    ):
        out = system.integrate(s, c, dt, 10)
        assert out.shape == s.shape
        np.testing.assert_allclose(
            out, system.integrate_reference(s, c, dt, 10), rtol=1e-12, atol=1e-12 * scale
        )
    before = states.copy()
    system.integrate(states, controls, dt, 10)
    np.testing.assert_array_equal(states, before)  # the kernel works on a private copy


def _cells(kernel):
    return [c.cell_contents for c in kernel.py_func.__closure__ if isinstance(c.cell_contents, int)]


def test_lagrangian_family_kernels_are_keyed_on_the_physics():
    """The kernels inline the systems' component functions from other files, which numba's cache does
    not track: each kernel closes over a hash of those functions' code, and numba keys its cache on it."""
    from mech_envs import integrators
    from mech_envs.systems import lagrangian_family_fast as lff
    from mech_envs.systems import sliding_wedge, spherical_pendulum

    assert _cells(lff._rk4_wedge) == [fast.stamp(sliding_wedge.rates, integrators)]
    assert _cells(lff._rk4_pendulum) == [
        fast.stamp(spherical_pendulum.acceleration, spherical_pendulum.onto_sphere, integrators)
    ]
    assert fast.stamp(sliding_wedge.rates) != fast.stamp(spherical_pendulum.acceleration)


# ----- gravitation: TwoBody and NBody (mech_envs.systems.gravitation_fast) -----------------------
def _gravitation_systems():
    from mech_envs.systems.gravitation import NBody, TwoBody

    return {
        "two-body (Sun, AU/yr)": TwoBody(),
        "restricted three-body (Earth-Moon, massless craft)": NBody((1 - 0.01215, 0.01215, 0.0)),
        "three massive bodies": NBody((1.0, 0.5, 0.25), 2.0),
        "two bodies as NBody (the any-N kernel)": NBody((1.0, 1e-3)),
        "four bodies (the any-N kernel)": NBody((1.0, 0.3, 0.2, 0.0)),
    }


def random_gravitation_states(system, rng, count):
    """Bodies spread over ~unit distances (none closer than ~0.3) with O(1) velocities."""
    n = system.state_dim // 6
    if n == 1:  # TwoBody: ~1 AU, ~2π AU/yr
        return np.concatenate(
            [
                rng.uniform(0.5, 1.5, (count, 1)) * rotations.random(rng, count)[:, 1:],
                rng.normal(0, 6.0, (count, 3)),
            ],
            axis=-1,
        )
    grid = np.arange(n)[:, None] * np.array([1.0, 0.3, 0.0])  # distinct places, then jittered
    positions = grid + rng.uniform(-0.1, 0.1, (count, n, 3))
    return np.concatenate(
        [positions.reshape(count, -1), rng.normal(0, 0.5, (count, 3 * n))], axis=-1
    )


@pytest.mark.parametrize("name", list(_gravitation_systems()))
def test_gravitation_kernels_match_reference(name):
    system = _gravitation_systems()[name]
    rng = np.random.default_rng(4)
    states = random_gravitation_states(
        system, rng, 203
    )  # not a multiple of the kernel's block sizes
    controls = rng.normal(0.0, 0.1, (203, 3))
    assert system.fast_integrator() is not None
    scale = float(np.abs(states).max())
    for substeps in (1, 10):
        np.testing.assert_allclose(
            system.integrate(states, controls, 0.01, substeps),
            system.integrate_reference(states, controls, 0.01, substeps),
            rtol=1e-12,
            atol=1e-12 * scale,
        )
    # one state, and one control broadcast over a batch, through the same kernel
    np.testing.assert_allclose(
        system.integrate(states[3], controls[3], 0.01, 10),
        system.integrate_reference(states[3], controls[3], 0.01, 10),
        rtol=1e-12,
        atol=1e-12 * scale,
    )
    np.testing.assert_allclose(
        system.integrate(states[:5], controls[0], 0.01, 10),
        system.integrate_reference(states[:5], controls[0], 0.01, 10),
        rtol=1e-12,
        atol=1e-12 * scale,
    )
    assert system.integrate(states[3], controls[3], 0.01, 10).shape == states[3].shape
    before = states.copy()
    system.integrate(states, controls, 0.01, 10)
    np.testing.assert_array_equal(states, before)  # the kernels work on private copies


def test_gravitation_kernels_give_inf_not_an_exception_at_a_collision():
    """numpy's error model (mech_envs.fast.njit): a collision gives non-finite numbers, as the
    reference does, which the tasks' numerically_bad then catch."""
    from mech_envs.systems.gravitation import NBody, TwoBody

    with np.errstate(all="ignore"):
        assert not np.all(np.isfinite(TwoBody().integrate(np.zeros(6), np.zeros(3), 0.01, 1)))
        assert not np.all(
            np.isfinite(NBody((1.0, 1.0, 0.0)).integrate(np.zeros(18), np.zeros(3), 0.01, 1))
        )


def test_conic_kernel_matches_reference():
    """gravitation.conic (compiled) against conic_reference (the numpy functions), on bound, unbound,
    plunging and radial conics, batched and for one state."""
    from mech_envs.systems.gravitation import conic, conic_reference

    rng = np.random.default_rng(5)
    r = rng.normal(0.0, 1.0, (500, 3))
    v = rng.normal(0.0, 1.0, (500, 3)) * rng.uniform(0.1, 10.0, (500, 1))
    v[:50] = -r[:50] * rng.uniform(0.1, 5.0, (50, 1))  # radial plunges: the look-ahead branch
    for gm, dt in ((4 * np.pi**2, 0.01), (0.01215, 0.05)):
        fast_out, reference = conic(r, v, gm, dt), conic_reference(r, v, gm, dt)
        assert set(fast_out) == set(reference)
        for key in reference:
            np.testing.assert_allclose(
                fast_out[key], reference[key], rtol=1e-12, atol=1e-12, err_msg=key
            )
            assert np.shape(fast_out[key]) == np.shape(reference[key])
        assert np.any(reference["closest"] < reference["r"])  # the look-ahead was exercised
        one, one_reference = conic(r[7], v[7], gm, dt), conic_reference(r[7], v[7], gm, dt)
        for key in reference:
            np.testing.assert_allclose(
                one[key], one_reference[key], rtol=1e-12, atol=1e-12, err_msg=key
            )
            assert np.shape(one[key]) == np.shape(one_reference[key])


@pytest.mark.parametrize("masses", [(1 - 0.01215, 0.01215, 0.0), (1.0, 0.5, 0.2, 0.1)])
def test_synodic_frame_kernel_matches_reference(masses):
    from mech_envs.systems.gravitation import NBody

    system = NBody(masses)
    states = random_gravitation_states(system, np.random.default_rng(6), 300)
    for s in (states, states[4], states[:6].reshape(2, 3, -1)):
        for fast_part, reference_part in zip(
            system.synodic_frame(s), system.synodic_frame_reference(s)
        ):
            assert fast_part.shape == reference_part.shape
            np.testing.assert_allclose(fast_part, reference_part, rtol=1e-12, atol=1e-12)


def test_conic_about_a_body_matches_reference(monkeypatch):
    """NBody.conic_about reads the relative state inside the kernel; against the numpy path."""
    from mech_envs.systems.gravitation import NBody

    system = NBody((1 - 0.01215, 0.01215, 0.0))
    states = random_gravitation_states(system, np.random.default_rng(7), 300)
    for s in (states, states[5]):
        for primary in (0, 1):
            fast_out = system.conic_about(s, 2, primary, 0.02)
            with monkeypatch.context() as m:
                m.setattr(fast, "ENABLED", False)
                reference = system.conic_about(s, 2, primary, 0.02)
            for key in reference:
                assert np.shape(fast_out[key]) == np.shape(reference[key])
                np.testing.assert_allclose(
                    fast_out[key], reference[key], rtol=1e-12, atol=1e-12, err_msg=key
                )
