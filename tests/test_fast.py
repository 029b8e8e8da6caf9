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
    "heavy symmetric top, inertial torque": (RigidBody((5.5625e-5, 5.5625e-5, 3.125e-5), 0.1, 0.02, 9.81, "inertial"), 0.005),
    "heavy asymmetric body, body torque": (RigidBody((0.3, 0.4, 0.5), 2.0, -0.1, 9.81), 0.01),
}


def random_rigid_states(rng, count, rate):
    return np.concatenate([rotations.random(rng, count), rng.normal(0.0, rate, (count, 3))], axis=-1)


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
    np.testing.assert_allclose(system.integrate(states[3], controls[3], dt, 10), system.integrate_reference(states[3], controls[3], dt, 10), rtol=1e-12, atol=1e-12 * rate)
    np.testing.assert_allclose(system.integrate(states[:5], controls[0], dt, 10), system.integrate_reference(states[:5], controls[0], dt, 10), rtol=1e-12, atol=1e-12 * rate)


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
    assert isinstance(system.integrate(np.r_[1.0, 0, 0, 0, 0, 1, 0], np.zeros(3), dt, 10), np.ndarray)  # the kernel, not the reference
    monkeypatch.setattr(fast, "ENABLED", False)
    assert system.integrate(np.r_[1.0, 0, 0, 0, 0, 1, 0], np.zeros(3), dt, 10) == "reference"


@pytest.mark.parametrize("name", RIGID_BODIES)
def test_integrate_leaves_its_input_alone(name):
    """The kernels work in place on a private copy: a caller's state (one row or many) is untouched."""
    system, dt = RIGID_BODIES[name]
    rng = np.random.default_rng(2)
    for states in (random_rigid_states(rng, 1, 1.0)[0], random_rigid_states(rng, 5, 1.0), random_rigid_states(rng, 1, 1.0)):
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
        np.testing.assert_array_equal(arrays.cross(a, b[..., :1, :] if b.ndim > 1 else b), np.cross(a, b[..., :1, :] if b.ndim > 1 else b))


# ----- the Lagrangian family (systems/lagrangian_family_fast.py) -------------------------------
from mech_envs.systems.sliding_wedge import SlidingWedge  # noqa: E402
from mech_envs.systems.spherical_pendulum import SphericalPendulum  # noqa: E402


def random_wedge_states(rng, count):
    return np.stack([rng.uniform(-1.0, 3.0, count), rng.normal(0.0, 2.0, count), rng.normal(0.0, 5.0, count), rng.normal(0.0, 3.0, count)], -1)


def random_bob_states(rng, count, length=0.8):
    """Near the sphere, not on it: the Baumgarte terms and the projection both act."""
    return np.concatenate([length * rotations.random(rng, count)[:, 1:] * rng.uniform(0.9, 1.1, (count, 1)),
                           rng.normal(0.0, 3.0, (count, 3))], axis=-1)


LAGRANGIAN_FAMILY = {
    "sliding wedge, 30°": (SlidingWedge(), lambda rng, n: (random_wedge_states(rng, n), rng.uniform(-10.0, 10.0, (n, 1))), 0.05),
    "sliding wedge, steep, low g": (SlidingWedge(angle=1.3, incline_length=0.7, gravity=1.6), lambda rng, n: (random_wedge_states(rng, n), rng.normal(0.0, 3.0, (n, 1))), 0.2),
    "spherical pendulum": (SphericalPendulum(mass=1.3, length=0.8), lambda rng, n: (random_bob_states(rng, n), rng.uniform(-2.0, 2.0, (n, 2))), 0.05),
    "spherical pendulum, no stabilisation": (SphericalPendulum(mass=0.4, length=2.0, gravity=3.0, stabilization=0.0),
                                             lambda rng, n: (random_bob_states(rng, n, 2.0), rng.uniform(-1.0, 1.0, (n, 2))), 0.1),
}


@pytest.mark.parametrize("name", LAGRANGIAN_FAMILY)
def test_lagrangian_family_kernel_matches_reference(name):
    system, sample, dt = LAGRANGIAN_FAMILY[name]
    states, controls = sample(np.random.default_rng(4), 257)
    scale = float(np.abs(states).max())
    assert system.fast_integrator() is not None
    for substeps in (1, 10):
        np.testing.assert_allclose(system.integrate(states, controls, dt, substeps), system.integrate_reference(states, controls, dt, substeps),
                                   rtol=1e-12, atol=1e-12 * scale)
    # one state; one control broadcast over a batch; a (2, 3, n) batch
    for s, c in ((states[3], controls[3]), (states[:5], controls[0]), (states[:6].reshape(2, 3, -1), controls[:6].reshape(2, 3, -1))):
        out = system.integrate(s, c, dt, 10)
        assert out.shape == s.shape
        np.testing.assert_allclose(out, system.integrate_reference(s, c, dt, 10), rtol=1e-12, atol=1e-12 * scale)
    before = states.copy()
    system.integrate(states, controls, dt, 10)
    np.testing.assert_array_equal(states, before)  # the kernel works on a private copy


def _cells(kernel):
    return [c.cell_contents for c in kernel.py_func.__closure__ if isinstance(c.cell_contents, int)]


def test_lagrangian_family_kernels_are_keyed_on_the_physics():
    """The kernels inline the systems' component functions from other files, which numba's cache does
    not track: each kernel closes over a hash of those functions' code, and numba keys its cache on it."""
    from mech_envs.systems import lagrangian_family_fast as lff, sliding_wedge, spherical_pendulum

    assert _cells(lff._rk4_wedge) == [fast.stamp(sliding_wedge.rates)]
    assert _cells(lff._rk4_pendulum) == [fast.stamp(spherical_pendulum.acceleration, spherical_pendulum.onto_sphere)]
    assert fast.stamp(sliding_wedge.rates) != fast.stamp(spherical_pendulum.acceleration)


def test_task_kernels_are_keyed_on_the_code_they_compile_in():
    """The same for the tasks' compiled steps: keyed on the systems' kernels and the shared pieces."""
    from mech_envs.envs import compiled, rigid_body_fast
    from mech_envs.systems import rigid_body_fast as body

    for kernel in (rigid_body_fast.intermediate_axis_step, rigid_body_fast.nutation_damping_step, rigid_body_fast.heavy_top_step):
        assert _cells(kernel) == [fast.stamp(body, compiled, fast)]
    from mech_envs.envs import lagrangian_family_fast
    from mech_envs.systems import lagrangian_family_fast as physics, sliding_wedge, spherical_pendulum

    for kernel in (lagrangian_family_fast.sliding_wedge_step, lagrangian_family_fast.spherical_pendulum_step):
        assert _cells(kernel) == [fast.stamp(physics, sliding_wedge, spherical_pendulum, compiled, fast)]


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
        return np.concatenate([rng.uniform(0.5, 1.5, (count, 1)) * rotations.random(rng, count)[:, 1:], rng.normal(0, 6.0, (count, 3))], axis=-1)
    grid = np.arange(n)[:, None] * np.array([1.0, 0.3, 0.0])  # distinct places, then jittered
    positions = grid + rng.uniform(-0.1, 0.1, (count, n, 3))
    return np.concatenate([positions.reshape(count, -1), rng.normal(0, 0.5, (count, 3 * n))], axis=-1)


@pytest.mark.parametrize("name", list(_gravitation_systems()))
def test_gravitation_kernels_match_reference(name):
    system = _gravitation_systems()[name]
    rng = np.random.default_rng(4)
    states = random_gravitation_states(system, rng, 203)  # not a multiple of the kernel's block sizes
    controls = rng.normal(0.0, 0.1, (203, 3))
    assert system.fast_integrator() is not None
    scale = float(np.abs(states).max())
    for substeps in (1, 10):
        np.testing.assert_allclose(system.integrate(states, controls, 0.01, substeps), system.integrate_reference(states, controls, 0.01, substeps),
                                   rtol=1e-12, atol=1e-12 * scale)
    # one state, and one control broadcast over a batch, through the same kernel
    np.testing.assert_allclose(system.integrate(states[3], controls[3], 0.01, 10), system.integrate_reference(states[3], controls[3], 0.01, 10),
                               rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(system.integrate(states[:5], controls[0], 0.01, 10), system.integrate_reference(states[:5], controls[0], 0.01, 10),
                               rtol=1e-12, atol=1e-12 * scale)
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
        assert not np.all(np.isfinite(NBody((1.0, 1.0, 0.0)).integrate(np.zeros(18), np.zeros(3), 0.01, 1)))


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
            np.testing.assert_allclose(fast_out[key], reference[key], rtol=1e-12, atol=1e-12, err_msg=key)
            assert np.shape(fast_out[key]) == np.shape(reference[key])
        assert np.any(reference["closest"] < reference["r"])  # the look-ahead was exercised
        one, one_reference = conic(r[7], v[7], gm, dt), conic_reference(r[7], v[7], gm, dt)
        for key in reference:
            np.testing.assert_allclose(one[key], one_reference[key], rtol=1e-12, atol=1e-12, err_msg=key)
            assert np.shape(one[key]) == np.shape(one_reference[key])


@pytest.mark.parametrize("masses", [(1 - 0.01215, 0.01215, 0.0), (1.0, 0.5, 0.2, 0.1)])
def test_synodic_frame_kernel_matches_reference(masses):
    from mech_envs.systems.gravitation import NBody

    system = NBody(masses)
    states = random_gravitation_states(system, np.random.default_rng(6), 300)
    for s in (states, states[4], states[:6].reshape(2, 3, -1)):
        for fast_part, reference_part in zip(system.synodic_frame(s), system.synodic_frame_reference(s)):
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
                np.testing.assert_allclose(fast_out[key], reference[key], rtol=1e-12, atol=1e-12, err_msg=key)


# ----- the tasks' compiled steps (mech_envs/envs/compiled.py) against their hooks ------------------
def _doomed(env, state):
    from mech_envs.systems.gravitation import NBody, TwoBody

    """A state whose next step is numerically bad on both paths (non-finite, or too coarse an RK4 step)."""
    state = state.copy()
    if isinstance(env.system, RigidBody):  # spinning 5 rad a substep, ten times the limit
        state[4:] *= 5.0 / (env.dt / env.substeps) / np.linalg.norm(state[4:])
    elif isinstance(env.system, SlidingWedge):  # the ball's speed overflows in the first substep
        state[1] = 1e308
    elif isinstance(env.system, SphericalPendulum):  # |v|² overflows
        state[3:] *= 1e200 / np.linalg.norm(state[3:])
    elif isinstance(env.system, TwoBody):  # 1e-160 AU from the Sun: |r|³ underflows to 0
        state[:3] *= 1e-160 / np.linalg.norm(state[:3])
    elif isinstance(env.system, NBody):  # the craft's speed overflows in the RK4 sum
        state[-3] = 1.7e308
    else:
        raise NotImplementedError(type(env.system).__name__)
    return state


def _rollout(env_id, seed, path, monkeypatch, start=None, steps=300):
    """An episode through ``path``: "compiled" (the task's compiled step), "hooks" (the task hooks over the
    compiled physics) or "reference" (the hooks over the numpy physics)."""
    with monkeypatch.context() as m:
        m.setattr(fast, "ENABLED", path != "reference")
        env = gym.make(env_id)
        if path == "hooks":
            m.setattr(type(env.unwrapped), "compiled_step", lambda self: None)
        rng = np.random.default_rng(seed)
        obs, info = env.reset(seed=seed, options=None if start is None else {"state": start})
        assert (env.unwrapped._compiled is not None) == (path == "compiled")
        record = [(obs, 0.0, False, info)]
        for _ in range(steps):
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-1.3, 1.3, env.action_space.shape))
            record.append((obs, reward, terminated, info))
            if terminated or truncated:
                break
    return record, env.unwrapped


def _assert_same_steps(fast_record, reference_record):
    assert len(fast_record) == len(reference_record)
    start = reference_record[0][3]
    for (o, r, t, i), (o_ref, r_ref, t_ref, i_ref) in zip(fast_record, reference_record):
        assert o.dtype == o_ref.dtype == np.float32 and t == t_ref and type(r) is type(r_ref)
        np.testing.assert_allclose(o, o_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(r, r_ref, rtol=1e-12, atol=1e-12)
        assert list(i) == list(i_ref)  # the same keys in the same order
        for key in i_ref:
            assert type(i[key]) is type(i_ref[key]), key
            invariant = key[: -len("_drift")]
            if key.endswith("_drift") and np.linalg.norm(start[invariant]) < 1e-9:
                # |x - x0| / max(|x0|, 1e-12) of an invariant that starts at ~0 (a momentum of ~1e-17):
                # last-bit differences of x, divided by the floor; not a meaningful number to compare
                continue
            np.testing.assert_allclose(i[key], i_ref[key], rtol=1e-12, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("env_id", mech_envs.ENV_IDS)
def test_compiled_step_matches_the_hooks(env_id, monkeypatch):
    """Whole episodes (random actions, some outside [-1, 1]) through the compiled step and through the
    hooks over the same compiled physics: observations, rewards, flags and every info value to 1e-12,
    the same info keys in the same order and of the same types.  And the first 30 steps against the
    hooks over the numpy physics (whose last-bit differences grow over an episode: tests above)."""
    if gym.make(env_id).unwrapped.compiled_step() is None:
        pytest.skip("no compiled step")
    for seed in range(3):
        compiled_record, _ = _rollout(env_id, seed, "compiled", monkeypatch)
        _assert_same_steps(compiled_record, _rollout(env_id, seed, "hooks", monkeypatch)[0])
        _assert_same_steps(compiled_record[:31], _rollout(env_id, seed, "reference", monkeypatch, steps=30)[0])


@pytest.mark.filterwarnings("ignore:overflow encountered in dot:RuntimeWarning")  # validate_state's np.linalg.norm
@pytest.mark.parametrize("env_id", mech_envs.ENV_IDS)
def test_compiled_step_keeps_the_last_good_state(env_id, monkeypatch):
    """A numerically bad step on both paths: terminated, numerical_error, reward 0, the state kept."""
    env = gym.make(env_id).unwrapped
    if env.compiled_step() is None:
        pytest.skip("no compiled step")
    env.reset(seed=0)
    start = _doomed(env, env.state)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # the reference's numpy warns of what the step then discards
        fast_record, fast_env = _rollout(env_id, 0, "compiled", monkeypatch, start=start, steps=1)
        reference_record, _ = _rollout(env_id, 0, "reference", monkeypatch, start=start, steps=1)
    _, reward, terminated, info = fast_record[-1]
    assert terminated and info["numerical_error"] is True and reward == 0.0
    np.testing.assert_array_equal(fast_env.state, start)
    np.testing.assert_array_equal(fast_record[-1][0], fast_record[0][0])
    _assert_same_steps(fast_record, reference_record)


def test_compiled_step_refuses_non_finite_actions_without_stepping():
    env = gym.make("mech_envs/IntermediateAxis-v0")
    env.reset(seed=0)
    before = env.unwrapped.state
    with pytest.raises(ValueError, match="finite"):
        env.step([0.0, np.nan, 0.0])
    np.testing.assert_array_equal(env.unwrapped.state, before)


def test_a_subclass_with_its_own_hooks_gets_no_compiled_step():
    from mech_envs.envs.rigid_body import IntermediateAxisEnv

    class Louder(IntermediateAxisEnv):
        def reward(self, previous, state, action):
            reward, terms = super().reward(previous, state, action)
            return 2 * reward, terms

    assert IntermediateAxisEnv().compiled_step() is not None and Louder().compiled_step() is None
    louder = IntermediateAxisEnv()
    louder.reward = lambda previous, state, action: (0.0, {})  # on the instance
    assert louder.compiled_step() is None


def test_a_subclass_with_its_own_task_helper_gets_no_compiled_step():
    """A hook's helper (here the reward's potential) counts as a hook."""
    from mech_envs.envs.gravitation import KeplerTransferEnv

    class Steeper(KeplerTransferEnv):
        def potential(self, state, osculating=None):
            return 2 * super().potential(state, osculating)

    assert KeplerTransferEnv().compiled_step() is not None and Steeper().compiled_step() is None


def _vector_rollout(env_id, path, monkeypatch):
    """A vector env of 5 through ``path`` ("compiled" or "hooks", as in :func:`_rollout`): 30 steps of
    random actions (autoresets among them, and all rows at once), a partial reset, 10 more steps."""
    from mech_envs.vector import MechVectorEnv

    with monkeypatch.context() as m:
        # 12 steps an episode: every row truncates on the same step, too
        envs = MechVectorEnv(gym.spec(env_id).entry_point, num_envs=5, max_episode_steps=12)
        if path == "hooks":
            m.setattr(type(envs.task), "compiled_step", lambda self: None)
        rng = np.random.default_rng(4)
        record = [envs.reset(seed=10)]
        assert (envs.episodes.compiled is not None) == (path == "compiled")
        for t in range(40):
            if t == 30:
                record.append(envs.reset(seed=[None, 20, None, 21, None], options={"reset_mask": np.array([False, True, False, True, False])}))
            actions = rng.uniform(-1.3, 1.3, envs.action_space.shape)
            record.append(envs.step(actions))
    return record


@pytest.mark.parametrize("env_id", mech_envs.ENV_IDS)
def test_compiled_vector_env_matches_the_hooks(env_id, monkeypatch):
    """The vector env's compiled steps and starts (fresh rows among stepped ones, a partial reset)
    against its hooks over the same physics: every array of every step to 1e-12, info keys and masks."""
    compiled_record = _vector_rollout(env_id, "compiled", monkeypatch)
    hooks_record = _vector_rollout(env_id, "hooks", monkeypatch)
    for fast_out, hooks_out in zip(compiled_record, hooks_record):
        *arrays_fast, info_fast = fast_out
        *arrays_hooks, info_hooks = hooks_out
        for a, b in zip(arrays_fast, arrays_hooks):
            assert a.dtype == b.dtype
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        assert list(info_fast) == list(info_hooks)
        for key in info_hooks:
            assert info_fast[key].dtype == info_hooks[key].dtype, key
            if key.startswith("_"):
                np.testing.assert_array_equal(info_fast[key], info_hooks[key], err_msg=key)
            else:  # entries a mask marks absent are 0 on both paths (Gymnasium's convention)
                np.testing.assert_allclose(info_fast[key], info_hooks[key], rtol=1e-12, atol=1e-12, err_msg=key)


def test_the_rigid_body_kernels_use_the_tasks_turn_limit():
    """The kernels keep the limit as their own constant (numba freezes a global at compile time, and
    the cache would not notice an edit in envs/rigid_body.py): the two must agree."""
    from mech_envs.envs import rigid_body, rigid_body_fast

    assert rigid_body_fast.MAX_TURN_PER_SUBSTEP == rigid_body.MAX_TURN_PER_SUBSTEP


def test_a_refused_reset_leaves_the_episode_as_it_was():
    env = gym.make("mech_envs/IntermediateAxis-v0").unwrapped
    env.reset(seed=0)
    env.step(np.zeros(3))
    before, compiled = env.state, env._compiled
    with pytest.raises(ValueError, match="quaternion"):
        env.reset(options={"state": np.r_[2.0, 0, 0, 0, 0, 1, 0]})
    assert env._compiled is compiled
    np.testing.assert_array_equal(env.state, before)
    env.step(np.zeros(3))  # the episode goes on


def test_a_layout_without_info_entries():
    from mech_envs.envs.compiled import Layout

    layout = Layout(memory=(), start=(), terms=("a",), info=(), observation_dim=2)
    observation, reward, terminated, info = layout.single(np.array([[1.5], [0.0], [0.0], [0.25], [3.0], [4.0]]))
    assert reward == 1.5 and not terminated and info == {"numerical_error": False, "reward_a": 0.25}
    assert observation.tolist() == [3.0, 4.0]
