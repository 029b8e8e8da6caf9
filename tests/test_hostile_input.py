"""Hostile input, drawn by hypothesis, for every id: the single env (through ``gym.make``), the
Gymnasium vector env (``gym.make_vec``) and the SB3 adapter (issue 15, section 3).

Actions, reset options and constructor arguments drawn from what no caller should send — NaN, inf,
huge and subnormal numbers, wrong shapes and dtypes, numpy scalars, lists, ints beyond float64,
strings, None, bools, complex numbers, objects — are each either refused with a ``TypeError`` or
``ValueError`` whose message names what was expected, or handled (a step or reset that returns
finite float32 observations in the observation space and a finite reward).  Either way the env stays
usable: a refused call leaves the state as it was, and a good step afterwards works.

The default run draws ``FAST`` examples per test, derandomized (the same examples every run, so the
suite is reproducible and takes a few seconds per id); ``pytest -m slow`` draws ``SLOW`` examples at
random.  Warnings that mech_envs raises are errors here, as in the whole suite (pyproject.toml).
"""

from __future__ import annotations

import math
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from mech_envs import ENV_IDS, make_sb3_vec_env, validation
from mech_envs.sb3 import MechSB3VecEnv
from mech_envs.vector import MechVectorEnv

FAST = settings(
    max_examples=30,
    deadline=None,  # an example is µs to ms, but the first of a code path may compile for seconds
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
SLOW = settings(FAST, max_examples=500, derandomize=False)
PROFILES = [pytest.param(FAST, id="fast"), pytest.param(SLOW, id="slow", marks=pytest.mark.slow)]

REFUSALS = (TypeError, ValueError)

# ----- the hostile distributions --------------------------------------------------------------
EXTREME_FLOATS = st.sampled_from(
    [math.nan, math.inf, -math.inf, 1.7976931348623157e308, -1e308, 1e300, 1e150, -1e20]
    + [5e-324, -5e-324, 1e-300, -0.0, 0.0]
)
FLOATS = st.one_of(st.floats(), EXTREME_FLOATS)
INTS = st.one_of(
    st.integers(-(2**70), 2**70), st.sampled_from([2**53 + 1, 2**63, -(2**63) - 1, 2**64, 10**400])
)
NUMERIC_DTYPES = [np.float16, np.float32, np.float64, np.longdouble, np.int8, np.int64, np.uint64]
NUMPY_SCALARS = st.one_of(
    *(hnp.from_dtype(np.dtype(t)).map(np.dtype(t).type) for t in NUMERIC_DTYPES),
    st.booleans().map(np.bool_),
    st.complex_numbers().map(np.complex128),
)
NON_NUMBERS = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=4),
    st.sampled_from(["1", "0.5", "nan", "-inf", "1e400"]),
    st.binary(max_size=3),
    st.complex_numbers(),
    st.builds(object),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    st.sets(st.integers(), max_size=2),
)
SCALARS = st.one_of(FLOATS, INTS, NUMPY_SCALARS, NON_NUMBERS)
ODD_DTYPES = [np.bool_, np.complex128, np.dtype("U3"), np.dtype("M8[s]")]


def arrays_near(shape: tuple[int, ...]):
    """Arrays and lists of about ``shape`` (often exactly it): any dtype, hostile entries."""
    shapes = st.one_of(
        st.just(shape), hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4)
    )
    return st.one_of(
        hnp.arrays(np.float64, st.just(shape), elements=FLOATS),  # right shape, hostile numbers
        hnp.arrays(st.sampled_from(NUMERIC_DTYPES), shapes),
        hnp.arrays(st.sampled_from(ODD_DTYPES), shapes),
        hnp.arrays(object, shapes, elements=SCALARS),
        st.lists(SCALARS, min_size=0, max_size=max(shape or (1,)) + 1),
        st.lists(SCALARS, min_size=len(shape) and shape[0], max_size=len(shape) and shape[0]).map(
            tuple
        ),
        st.lists(st.lists(FLOATS, max_size=3), max_size=3),  # nested, often ragged
    )


def hostile(shape: tuple[int, ...]):
    return st.one_of(SCALARS, arrays_near(shape))


def near_state(state: np.ndarray):
    """A good start state spoiled: one entry hostile, all scaled, cut, lengthened or recast."""
    n = state.size
    one_entry = st.tuples(st.integers(0, n - 1), st.one_of(FLOATS, INTS, NON_NUMBERS)).map(
        lambda iv: [*state[: iv[0]], iv[1], *state[iv[0] + 1 :]]
    )

    def scaled(k):
        with np.errstate(over="ignore"):  # a state of inf entries is one more hostile state
            return state * k if math.isfinite(k) else np.full(n, k)

    return st.one_of(
        one_entry,
        FLOATS.map(scaled),
        st.integers(0, n - 1).map(lambda k: state[:k]),
        FLOATS.map(lambda x: np.append(state, x)),
        st.sampled_from(NUMERIC_DTYPES + ODD_DTYPES[:2]).map(lambda t: state.astype(t)),
        st.just(state.tolist()),
        st.just(state[None]),
    )


def run(profile, strategy, check):
    """``check`` on ``profile``'s examples of ``strategy`` (hypothesis inside a parametrized test)."""
    profile(given(strategy)(check))()


# ----- what a handled call returns ----------------------------------------------------------
def assert_observation(space, obs, huge: bool = False):
    """A float32 observation in the space: finite, or with ``huge`` (a start state given beyond
    float32's range, and the numerically bad step that keeps it) inf but never NaN."""
    assert obs.dtype == np.float32 and not np.any(np.isnan(obs)), obs
    assert huge or np.all(np.isfinite(obs)), obs
    assert space.contains(obs), obs


def assert_refusal(error: Exception, *names: str):
    """A refusal names what it refused (and so what was expected of it)."""
    assert isinstance(error, REFUSALS), repr(error)
    message = str(error)
    assert any(name in message for name in names), message


def state_of(env) -> np.ndarray:
    base = env.unwrapped
    return base.state if isinstance(base, gym.Env) else base.episodes.states.copy()


def good_step(env, huge: bool = False):
    """A step with zero actions works and returns what a step returns (``huge``: see
    :func:`assert_observation`)."""
    space = env.single_observation_space if hasattr(env, "single_observation_space") else None
    if isinstance(env.unwrapped, MechSB3VecEnv):
        # SB3's rewards are float32: a float64 one beyond its range is inf, as in DummyVecEnv
        with np.errstate(over="ignore"):
            obs, reward, done, infos = env.step(np.zeros((env.num_envs, *env.action_space.shape)))
        assert not np.any(np.isnan(reward)) and len(infos) == env.num_envs
        space = env.observation_space
    elif space is not None:  # a Gymnasium vector env
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert np.all(np.isfinite(reward)) and terminated.dtype == bool
    else:
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        assert isinstance(reward, float) and math.isfinite(reward)
        if terminated or truncated:
            env.reset(seed=1)
        space = env.observation_space
    for row in np.reshape(obs, (-1, *space.shape)):
        assert_observation(space, row, huge)


# ----- the envs -------------------------------------------------------------------------------
ROWS = 3


def single(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))  # past the passive checker's first-step checks
    return env


def gym_vector(env_id):
    env = gym.make_vec(env_id, num_envs=ROWS)
    env.reset(seed=0)
    return env


def sb3_vector(env_id):
    env = make_sb3_vec_env(env_id, ROWS, seed=0)
    env.reset()
    return env


MAKERS = {"single": single, "make_vec": gym_vector, "sb3": sb3_vector}


@pytest.fixture(autouse=True)
def mech_envs_warnings_are_errors():
    with warnings.catch_warnings():
        warnings.filterwarnings("error", module="mech_envs")
        yield


# ----- actions -------------------------------------------------------------------------------
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("form", MAKERS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_hostile_actions(env_id, form, profile):
    env = MAKERS[form](env_id)
    shape = env.action_space.shape  # (m,) for the single env, (B, m) for both vector envs

    def check(action):
        before = state_of(env)
        try:
            result = env.step(action)
        except np.exceptions.ComplexWarning:  # numpy's, on the single env's hot path (see below)
            assert form == "single"  # complex entries (in an array, a list, an object array)
            np.testing.assert_array_equal(state_of(env), before)
        except Exception as error:  # noqa: BLE001 - the assertion says which
            assert_refusal(error, "action")
            assert any(word in str(error) for word in ("shape", "finite", "numbers")), error
            np.testing.assert_array_equal(state_of(env), before)  # a refused step moves nothing
        else:
            if form == "single":
                obs, reward, terminated, truncated, _ = result
                assert_observation(env.observation_space, obs)
                assert isinstance(reward, float) and math.isfinite(reward)
                if terminated or truncated:
                    env.reset(seed=2)
            else:
                assert np.all(np.isfinite(result[1]))
        good_step(env)

    run(profile, hostile(shape), check)


# ----- reset options -------------------------------------------------------------------------
def option_keys(env):
    known = (
        ["state", "reset_mask", *env.unwrapped.task.episode_parameters]
        if hasattr(env.unwrapped, "task")
        else ["state", *env.unwrapped.episode_parameters]
    )
    return st.one_of(st.sampled_from(known), st.text(max_size=4), st.integers(), st.none())


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("form", MAKERS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_hostile_reset_options(env_id, form, profile):
    env = MAKERS[form](env_id)
    task = env.unwrapped.task if form != "single" else env.unwrapped
    start = state_of(env)
    one = start if form == "single" else start[0]
    parameters = task.episode_parameters
    values = st.one_of(
        hostile(start.shape), near_state(one), near_state(start.reshape(-1)).map(np.asarray)
    )
    options = st.one_of(
        st.none(),
        SCALARS,
        st.lists(st.sampled_from(["state", *parameters])),
        st.dictionaries(option_keys(env), values, max_size=2),
        st.fixed_dictionaries({"state": values}),
        *(st.fixed_dictionaries({name: hostile(())}) for name in parameters),
    )
    if form == "make_vec":
        options = st.one_of(
            options,
            st.fixed_dictionaries({"reset_mask": hostile((ROWS,))}),
            st.fixed_dictionaries(
                {"reset_mask": st.just(np.array([True] + [False] * (ROWS - 1))), "state": values}
            ),
        )

    def check(options):
        before = state_of(env)
        try:
            if form == "sb3":
                env.set_options(options)
                obs = env.reset()
            else:
                obs, _ = env.reset(options=options)
        except Exception as error:  # noqa: BLE001 - the assertion says which
            assert_refusal(error, "options", "state", "reset_mask", *parameters)
            np.testing.assert_array_equal(state_of(env), before)  # a refused reset moves nothing
            if form == "sb3":  # SB3 keeps the options for the next reset: clear them
                env.set_options(None)
        else:
            space = task.observation_space
            for row in np.reshape(obs, (-1, *space.shape)):
                assert_observation(space, row, huge=True)
        good_step(env, huge=True)

    run(profile, options, check)


# ----- constructor arguments ---------------------------------------------------------------------
def argument_values(task_class):
    """(name, value): a declared argument (or render_mode), a hostile value of about its default's shape."""
    names = [a.name for a in task_class.arguments]
    defaults = {a.name: a.default for a in task_class.arguments}

    def values(name):
        shape = np.shape(defaults.get(name)) if defaults.get(name) is not None else ()
        return st.tuples(st.just(name), hostile(shape))

    return st.sampled_from([*names, "render_mode"]).flatmap(values)


def substeps_that_would_hang(name, value) -> bool:
    """``substeps`` in (10**4, 10**6]: accepted (task.MAX_SUBSTEPS, test_substeps_have_a_bound), but
    the construction's trial step and the good step then take up to ~0.1 s each, which made the slow
    profile run for minutes, so such examples are left out here."""
    if name != "substeps":
        return False
    try:  # what the constructor's own check accepts (a 0-d array of 2**40, say)
        return 10**4 < validation.integer_at_least("substeps", value, 1) <= 10**6
    except (TypeError, ValueError):
        return False


@pytest.mark.filterwarnings("ignore:.*render_mode")  # gym.make's warning before the env refuses it
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_hostile_constructor_arguments(env_id, profile):
    task_class = gym.spec(env_id).entry_point
    task_class = gym.envs.registration.load_env_creator(task_class)
    single(env_id)  # the kernels compiled before the examples are timed

    def check(name_value):
        name, value = name_value
        if substeps_that_would_hang(name, value):
            return
        try:  # a render_mode that is not a string breaks gym.make itself (Gymnasium's own code)
            env = (
                task_class(**{name: value})
                if name == "render_mode"
                else gym.make(env_id, **{name: value})
            )
        except Exception as error:  # noqa: BLE001 - the assertion says which
            assert_refusal(error, name)
            return
        obs, _ = env.reset(seed=0)
        assert_observation(env.observation_space, obs)
        good_step(env)
        env.close()

    run(profile, argument_values(task_class), check)


COUNTS = st.one_of(
    st.integers(-3, 8),
    st.sampled_from([2**53 + 1, 2**63, 10**400, 1e300, math.nan, math.inf, -1.0, 0.5, 2.0]),
    NON_NUMBERS,
    NUMPY_SCALARS.filter(
        lambda x: isinstance(x, (np.bool_, np.complexfloating)) or -8 <= float(x) <= 8
    ),
    st.lists(st.integers(0, 3), max_size=2),
)


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_hostile_vector_arguments(env_id, profile):
    """num_envs, max_episode_steps and render_envs (numbers of memory's size are left out: a huge
    num_envs is a MemoryError, as numpy's)."""
    entry_point = gym.spec(env_id).entry_point
    gym_vector(env_id)
    arguments = st.one_of(
        st.tuples(
            st.just(MechVectorEnv),
            st.sampled_from(["num_envs", "max_episode_steps", "render_envs"]),
            COUNTS,
        ),
        st.tuples(st.just(MechVectorEnv), st.just("render_mode"), hostile(())),
        st.tuples(
            st.just(MechSB3VecEnv), st.sampled_from(["num_envs", "max_episode_steps"]), COUNTS
        ),
    )

    def check(argument):
        cls, name, value = argument
        try:
            env = cls(entry_point, **{"num_envs": 2, name: value})
        except Exception as error:  # noqa: BLE001 - the assertion says which
            assert_refusal(error, name)
            return
        if cls is MechVectorEnv:
            env.reset(seed=0)
        else:
            env.reset()
        good_step(env)
        env.close()

    run(profile, arguments, check)


# ----- the refusals by name, and what the distributions above leave out --------------------------
@pytest.mark.parametrize("form", ["make_vec", "sb3"])
def test_wrong_shape_actions_name_the_expected_shape(form):
    env = MAKERS[form]("mech_envs/IntermediateAxis-v0")  # ROWS sub-envs of 3 torques
    for bad in (np.zeros(3), np.zeros((ROWS, 2)), np.zeros(3 * ROWS), np.zeros((ROWS, 1, 3))):
        expected = f"actions must have shape ({ROWS}, 3), got shape {bad.shape}"
        with pytest.raises(ValueError, match=re.escape(expected)):
            env.step(bad)
    with pytest.raises(
        TypeError, match=re.escape(f"actions must be an array of shape ({ROWS}, 3)")
    ):
        env.step([[0.0, 0.0, 0.0]] * (ROWS - 1) + [[0.0, 0.0]])  # ragged


def test_sb3_takes_one_number_per_row_where_the_action_is_one_number():
    """As DummyVecEnv passes each sub-env its row, and the single env takes a scalar for one number."""
    first, second = (sb3_vector("mech_envs/NutationDamping-v0") for _ in range(2))
    actions = np.array([0.5, -1.0, 0.25])
    np.testing.assert_array_equal(first.step(actions)[0], second.step(actions[:, None])[0])


def test_single_env_refusals_name_the_expected_action():
    env = single("mech_envs/HeavyTop-v0")
    with pytest.raises(ValueError, match=re.escape("action must have shape (2,), got shape (3,)")):
        env.step(np.zeros(3))
    for bad in ("0.5", None, [0.5, "x"], [1j, 0], [10**400, 0], object()):
        with pytest.raises(TypeError, match=re.escape("action must be an array of shape (2,)")):
            env.step(bad)
    # the single env's hot path is numpy's conversion alone (no dtype check: BENCHMARKS' ~5 µs step):
    # a complex array of the right shape gets numpy's ComplexWarning (an error in this suite)
    with pytest.raises(np.exceptions.ComplexWarning):
        env.step(np.array([1j, 0.0]))


def test_substeps_have_a_bound():
    with pytest.raises(ValueError, match="substeps"):
        gym.make("mech_envs/SlidingWedge-v0", substeps=10**7)


def test_substeps_beyond_what_the_record_holds_are_refused():
    """10**20 substeps once wrapped around int64 in the kernel: a step that silently did not move."""
    with pytest.raises(ValueError, match="substeps"):
        gym.make("mech_envs/SlidingWedge-v0", substeps=10**20)


@pytest.mark.parametrize(
    "env_id, name, value",
    [  # what the hypothesis runs found: each passed its own check, and the task then gave inf or NaN
        ("mech_envs/NutationDamping-v0", "spin_rate", 5e-324),
        ("mech_envs/HeavyTop-v0", "mass", 5e-324),
        ("mech_envs/SlidingWedge-v0", "incline_length", 5e-324),
        ("mech_envs/SphericalPendulum-v0", "length", 1e300),
        ("mech_envs/SphericalPendulum-v0", "initial_rate", 1.7976931348623157e308),  # OverflowError
        ("mech_envs/KeplerTransfer-v0", "gamma", 1e300),
        ("mech_envs/ThreeBodyStationKeeping-v0", "gravitational_constant", 1e300),
        ("mech_envs/ThreeBodyTransfer-v0", "shaping_scale", 1.7976931348623157e308),
        ("mech_envs/KeplerRendezvous-v0", "specific_impulse_s", 1.833136835578221e307),
        ("mech_envs/KeplerRendezvous-v0", "specific_impulse_s", 5e-324),
        # a derived entry not finite (MechEnv.set_derived): every step was a bad step
        ("mech_envs/KeplerRendezvous-v0", "dt", 1.7976931348623157e308),  # time of flight
        ("mech_envs/SleepingTop-v0", "mass", 1.7976931348623157e308),  # M g R
    ],
)
def test_arguments_the_task_cannot_run_at_are_refused(env_id, name, value):
    with pytest.raises(ValueError, match=name):
        gym.make(env_id, **{name: value})
    with pytest.raises(ValueError, match=name):
        gym.make_vec(env_id, num_envs=2, **{name: value})


def test_an_integer_beyond_a_float_is_refused_by_name():
    """The slow profile's find: HeavyTop's ``variant`` converted it first (OverflowError)."""
    with pytest.raises(TypeError, match="inertia"):
        gym.make("mech_envs/HeavyTop-v0", inertia=10**400)


@pytest.mark.parametrize("name", ["perturbation", "max_torque"])
def test_negative_zero_is_zero(name):
    """-0.0 passed the range checks as itself, and numpy's uniform(-p, p) refused (0.0, -0.0)."""
    env = gym.make("mech_envs/IntermediateAxis-v0", **{name: -0.0})
    assert math.copysign(1.0, getattr(env.unwrapped, name)) == 1.0
    env.reset(seed=0)
    good_step(env)


@pytest.mark.parametrize("form", ["single", "make_vec", "sb3"])
def test_a_start_state_too_large_to_observe_is_refused(form):
    """A finite Kepler state at 1.8e308 AU/yr once reset to a NaN observation."""
    env = MAKERS[form]("mech_envs/KeplerTransfer-v0")
    state = np.array([1e-300, 1.79769313e308, -0.0, -7.46534695e31, 1e-300, 3.56597276e16])
    before = state_of(env)
    with pytest.raises(ValueError, match=re.escape('options["state"]')):
        if form == "sb3":
            env.set_options({"state": state})
            env.reset()
        else:
            env.reset(options={"state": state if form == "single" else np.tile(state, (ROWS, 1))})
    np.testing.assert_array_equal(state_of(env), before)
    if form == "sb3":
        env.set_options(None)
    good_step(env)


def test_masses_of_too_small_a_ratio_are_refused_by_name():
    with pytest.raises(ValueError, match="masses"):
        gym.make("mech_envs/ThreeBodyStationKeeping-v0", masses=(1e12, 1.0, 1e12))


def test_a_small_radius_is_named_beside_the_default_position_noise():
    """The slow profile's find: radius alone, below position_noise's default, was refused naming
    position_noise only, an argument the caller never gave."""
    with pytest.raises(ValueError) as refused:
        gym.make("mech_envs/ThreeBodyStationKeeping-v0", radius=5.5625e-05)
    assert str(refused.value).startswith(
        "position_noise must be at most radius: position_noise 0.001 (its default, if not given) "
        "> radius 5.5625e-05"
    ), refused.value
    env = gym.make("mech_envs/ThreeBodyStationKeeping-v0", radius=5.5625e-05, position_noise=5e-5)
    env.reset(seed=0)


def test_a_complex_inertia_is_refused_by_name():
    """The slow profile's find: HeavyTop's choice of its class cast a complex inertia to float
    (a ComplexWarning, an error here) before the constructor's check could refuse it."""
    with pytest.raises(TypeError, match="inertia"):
        gym.make("mech_envs/HeavyTop-v0", inertia=np.complex128(0j))
