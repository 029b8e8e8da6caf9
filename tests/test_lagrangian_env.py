"""LagrangianEnv: a model plus a task spec is a Gymnasium env that passes both checkers."""

import importlib.util
import pathlib
import pickle
import warnings

import numpy as np
import pytest
import sympy as sp
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from mech_envs import fast
from mech_envs.envs.lagrangian_env import LagrangianEnv
from mech_envs.lagrangian import LagrangianModel

t = sp.symbols("t")
m, l, g = sp.symbols("m l g", positive=True)


def pendulum_env(**kwargs):
    theta = sp.Function("theta")(t)
    model = LagrangianModel(
        T=m * l**2 * theta.diff(t) ** 2 / 2,
        V=-m * g * l * sp.cos(theta),
        coordinates=[theta],
        time=t,
    )
    spec = dict(
        parameters={m: 1.0, l: 1.0, g: 9.81},
        max_force=2.0,
        angular=[theta],
        target=[np.pi, 0.0],
        initial_noise=[np.pi, 1.0],
        max_episode_steps=50,
    )
    spec.update(kwargs)
    return LagrangianEnv(model, **spec), theta


def test_both_env_checkers_pass_without_warnings():
    env, _ = pendulum_env()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(pendulum_env()[0], warn=True)


def test_reward_truncation_determinism_and_pickle():
    env, _ = pendulum_env()
    obs, _ = env.reset(seed=0, options={"state": [np.pi - 0.2, 0.5]})
    np.testing.assert_allclose(obs, [np.cos(np.pi - 0.2), np.sin(np.pi - 0.2), 0.5], rtol=1e-6)
    obs, reward, terminated, truncated, info = env.step([0.5])
    e = env.error(env.unwrapped.state)
    assert reward == pytest.approx(-(e[0] ** 2 + 0.1 * e[1] ** 2) - 0.01 * 0.25)
    # the error of an angle is wrapped: π - 0.2 and -π - 0.2 are the same distance from π
    np.testing.assert_allclose(env.error(np.array([-np.pi - 0.2, 0.0])), [-0.2, 0.0], atol=1e-12)
    steps = 1
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert not terminated
    assert steps == 50
    a, b = pendulum_env()[0], pickle.loads(pickle.dumps(env))
    a.reset(seed=3), b.reset(seed=3)
    for _ in range(5):
        np.testing.assert_array_equal(a.step([0.3])[0], b.step([0.3])[0])


def test_time_dependent_model_and_render():
    """A pendulum whose pivot is shaken vertically on a schedule, y_p = A cos(w t): t joins the state."""
    A, w = sp.symbols("A w", positive=True)
    theta = sp.Function("theta")(t)
    x, y = l * sp.sin(theta), A * sp.cos(w * t) - l * sp.cos(theta)
    model = LagrangianModel(
        T=m * (x.diff(t) ** 2 + y.diff(t) ** 2) / 2, V=m * g * y, coordinates=[theta], time=t
    )
    env = LagrangianEnv(
        model,
        parameters={m: 1.0, l: 1.0, g: 9.81, A: 0.1, w: 30.0},
        angular=[theta],
        render_mode="rgb_array",
    )
    env.reset(seed=0)
    assert env.unwrapped.state.shape == (3,) and env.unwrapped.state[2] == 0.0
    env.step([0.0])
    assert env.unwrapped.state[2] == pytest.approx(0.05)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and len(np.unique(frame.reshape(-1, 3), axis=0)) > 3


def test_bad_specs_raise():
    with pytest.raises(ValueError, match="target"):
        pendulum_env(target=[0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="state_cost"):
        pendulum_env(state_cost=[-1.0, 0.0])
    with pytest.raises(ValueError, match="actuated"):
        pendulum_env(actuated=[])
    with pytest.raises(ValueError, match="max_episode_steps"):
        pendulum_env(max_episode_steps=0)
    with pytest.raises(ValueError, match="control limit"):
        pendulum_env(max_force=-1.0)
    with pytest.raises(ValueError, match="dt"):
        pendulum_env(dt=0.0)


def test_double_pendulum_example_runs_as_written():
    path = pathlib.Path(__file__).parents[1] / "examples" / "double_pendulum.py"
    spec = importlib.util.spec_from_file_location("double_pendulum_example", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    returns = example.main(timesteps=128, episodes=1)
    assert set(returns) == {"PPO", "zero action"} and all(np.isfinite(v) for v in returns.values())


# ----- positional arguments ------------------------------------------------------------------------------
def test_positional_arguments_work_as_keywords(monkeypatch):
    """The task class is chosen from model, actuated, terminate and angular by position or keyword
    alike: a terminate given by position used to be dropped (its episodes never ended)."""
    monkeypatch.setattr(fast, "ENABLED", False)  # the class is the point, not its kernels
    env, theta = pendulum_env()
    model, stop = env.model, sp.Abs(theta) > 0.2
    names = [a.name for a in LagrangianEnv.arguments]
    keywords = dict(parameters={m: 1.0, l: 1.0, g: 9.81}, actuated=[theta], terminate=stop)
    keywords |= dict(angular=[theta], max_episode_steps=50)
    positional = [keywords.get(name, a.default) for name, a in zip(names, LagrangianEnv.arguments)]
    by_position = LagrangianEnv(model, *positional[1:])
    by_keyword = LagrangianEnv(model, **keywords)
    assert type(by_position) is type(by_keyword)
    assert type(by_position) is not type(LagrangianEnv(model, keywords["parameters"]))
    for e in (by_position, by_keyword):
        e.reset(seed=0, options={"state": [0.3, 0.0]})
        assert e.step([0.0])[2]  # |θ| > 0.2: terminated
        obs, _ = e.reset(seed=0)
        assert e.observation_space.shape == (3,)  # angular: (cos θ, sin θ, θ')
    np.testing.assert_array_equal(by_position.reset(seed=1)[0], by_keyword.reset(seed=1)[0])
    with pytest.raises(TypeError, match="multiple values for argument 'terminate'"):
        LagrangianEnv(model, *positional[1:11], terminate=stop)
    with pytest.raises(TypeError, match="at most"):
        LagrangianEnv(model, *positional[1:], *range(len(names)))


# ----- what varies per episode: the model's symbols and the task's numbers ---------------------------------
PERIOD_ID = "tests/PendulumPeriod-v0"


@pytest.fixture(scope="module")
def registered():
    from mech_envs.lagrangian import register

    theta = sp.Function("theta")(t)
    model = LagrangianModel(
        T=m * l**2 * theta.diff(t) ** 2 / 2,
        V=-m * g * l * sp.cos(theta),
        coordinates=[theta],
        time=t,
    )
    register(
        PERIOD_ID,
        model,
        max_episode_steps=1000,
        parameters={m: 1.0, l: 1.0, g: 9.81},
        angular=[theta],
        initial_state=[0.02, 0.0],
        initial_noise=0.0,
        dt=0.01,
        substeps=2,
    )
    return model


def period(env, steps=400, **reset):
    """The mean time between upward zero crossings of θ, unforced, and the reset's info."""
    _, info = env.reset(**reset)
    x = [env.unwrapped.state[0]]
    for _ in range(steps):
        env.step(np.zeros(1))
        x.append(env.unwrapped.state[0])
    x = np.array(x)
    k = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    return np.diff(k + x[k] / (x[k] - x[k + 1])).mean() * env.unwrapped.dt, info


@pytest.mark.parametrize("fast_path", [True, False], ids=["compiled", "reference"])
def test_a_drawn_length_sets_the_pendulums_period(registered, fast_path, monkeypatch):
    """randomize a symbol of the model: each episode swings with its own drawn l, the small-oscillation
    period 2π sqrt(l/g) (1 + θ0²/16) of that l, on both drivers; options["parameters"] gives one exactly."""
    from mech_envs import fast

    monkeypatch.setattr(fast, "ENABLED", fast_path)
    import gymnasium as gym

    env = gym.make(PERIOD_ID, randomize={"l": (0.3, 0.7)})

    def closed_form(length):
        return 2 * np.pi * np.sqrt(length / 9.81) * (1 + 0.02**2 / 16)

    drawn = []
    for seed in range(3):
        measured, info = period(env, seed=seed)
        length = info["parameters"]["l"]
        assert 0.3 <= length <= 0.7 and env.unwrapped.param_l == length
        assert env.unwrapped.system.parameters[l] == length
        assert measured == pytest.approx(closed_form(length), rel=2e-6)
        drawn.append(length)
    assert np.ptp(drawn) > 0.05  # the draws differ: the periods follow them, not the nominal l = 1
    measured, info = period(env, options={"parameters": {"l": 0.45}})
    assert info["parameters"] == {"l": 0.45}
    assert measured == pytest.approx(closed_form(0.45), rel=2e-6)
    assert hasattr(env.unwrapped._compiled.step, "py_func") == (
        fast_path and fast.numba is not None
    )


RANGES = {
    "m": (0.5, 2.0),
    "l": (0.4, 0.6),
    "action_cost": (0.0, 0.1),
    "target": ((2.5, -0.5), (3.5, 0.5)),
}


#: beside RANGES, a name a row's record cannot take by itself: each row's values are set up on a copy
SET_UP = RANGES | {"initial_noise": ((0.5, 0.5), (1.5, 1.5))}


def rollout_vector(num_envs, steps, seed, actions, ranges=RANGES):
    """The vector env's observations, rewards, flags, parameters and states over ``steps``."""
    import gymnasium as gym

    kwargs = dict(initial_noise=[1.0, 1.0], max_episode_steps=7, randomize=ranges)
    venv = gym.make_vec(PERIOD_ID, num_envs, vectorization_mode="vector_entry_point", **kwargs)
    # the symbols and the task's numbers are the record's own slots, written per row; initial_noise
    # is not in the record
    assert venv.unwrapped.task.randomization.direct == (ranges is RANGES)
    obs, info = venv.reset(seed=seed)
    out = [(obs, None, None, None, info["parameters"], venv.unwrapped.episodes.states.copy())]
    for k in range(steps):
        obs, reward, terminated, truncated, info = venv.step(actions[k])
        out.append(
            (
                obs,
                reward,
                terminated,
                truncated,
                info["parameters"],
                venv.unwrapped.episodes.states.copy(),
            )
        )
    return out


@pytest.mark.parametrize("ranges", [RANGES, SET_UP], ids=["slots", "set-up"])
@pytest.mark.parametrize("fast_path", [True, False], ids=["compiled", "reference"])
def test_each_row_replays_the_single_env_with_its_own_draws(
    registered, fast_path, ranges, monkeypatch
):
    """gym.make_vec with randomize: sub-env i of reset(seed=s) replays gym.make(id).reset(seed=s + i) bit
    for bit, its drawn values included, through next-step autoresets (episodes of 7 steps)."""
    import gymnasium as gym

    from mech_envs import fast

    monkeypatch.setattr(fast, "ENABLED", fast_path)
    num_envs, steps, seed = 3, 17, 11
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, num_envs, 1))
    vector = rollout_vector(num_envs, steps, seed, actions, ranges)
    assert len({float(v) for v in vector[0][4]["m"]}) == num_envs  # each row its own mass
    kwargs = dict(initial_noise=[1.0, 1.0], max_episode_steps=7, randomize=ranges)
    for i in range(num_envs):
        env = gym.make(PERIOD_ID, **kwargs)
        obs, info = env.reset(seed=seed + i)
        done = False
        for k, (v_obs, v_reward, v_term, v_trunc, v_params, v_states) in enumerate(vector):
            if k and done:  # the vector env's next-step autoreset: the single env's reset()
                obs, info = env.reset()
                assert v_reward[i] == 0.0 and not v_term[i] and not v_trunc[i]
                done = False
            elif k:
                obs, reward, terminated, truncated, info = env.step(actions[k - 1][i])
                assert (reward, terminated, truncated) == (v_reward[i], v_term[i], v_trunc[i])
                done = terminated or truncated
            np.testing.assert_array_equal(obs, v_obs[i])
            np.testing.assert_array_equal(env.unwrapped.state, v_states[i])
            for name, value in info["parameters"].items():
                np.testing.assert_array_equal(value, v_params[name][i])
    assert sum(bool(np.any(row[3])) for row in vector[1:]) >= 2  # autoresets happened


def test_the_compiled_driver_is_the_reference_with_randomize(registered, monkeypatch):
    """Both drivers, the same draws and actions: the vector env's states and rewards agree to 1e-12."""
    from mech_envs import fast

    steps = 17
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, 4, 1))
    compiled = rollout_vector(4, steps, 3, actions)
    monkeypatch.setattr(fast, "ENABLED", False)
    reference = rollout_vector(4, steps, 3, actions)
    for c, r in zip(compiled, reference):
        np.testing.assert_allclose(c[5], r[5], rtol=1e-12, atol=1e-12)
        if c[1] is not None:
            np.testing.assert_allclose(c[1], r[1], rtol=1e-12, atol=1e-12)
        for name in RANGES:
            np.testing.assert_array_equal(c[4][name], r[4][name])


def test_ranges_a_symbols_assumptions_or_the_set_up_refuse():
    """A positive symbol refuses a range reaching 0 or below, with a line naming it; so do options; a
    symbol with no assumption refuses a range where the mass matrix is singular; unknown names."""
    env, theta = pendulum_env()
    for ranges, says in (
        ({"m": (0.0, 2.0)}, "{'m': 0.0} .* parameter m is declared positive"),
        ({"l": (-0.5, 0.5)}, "parameter l is declared positive.*got -0.5"),
        ({"m": (1.0, 2.0), "g": (-1.0, 9.81)}, "parameter g is declared positive"),
        ({"mass": (1.0, 2.0)}, "'mass' is not a numeric argument.*'l', 'm'"),
        ({"max_episode_steps": (10, 20)}, "'max_episode_steps' is not a numeric argument"),
    ):
        with pytest.raises(ValueError, match=says) as refused:
            pendulum_env(randomize=ranges)
        assert "\n" not in str(refused.value)
    with pytest.raises(ValueError, match="parameter m is declared positive.*got -1.0"):
        env.reset(options={"parameters": {"m": -1.0}})
    with pytest.raises(TypeError, match="must be a number"):
        env.reset(options={"parameters": {"m": "heavy"}})
    k = sp.Symbol("k")  # no assumption: k = 0 leaves T = 0 and the mass matrix singular
    q = sp.Function("q")(t)
    spring = LagrangianModel(T=k * q.diff(t) ** 2 / 2, V=q**2 / 2, coordinates=[q], time=t)
    LagrangianEnv(spring, parameters={k: 1.0}, randomize={"k": (0.5, 2.0)})
    with pytest.raises(ValueError, match=r"\{'k': 0.0\} .* mass matrix .* is singular"):
        LagrangianEnv(spring, parameters={k: 1.0}, randomize={"k": (0.0, 1.0)})


def test_an_episodes_copy_reuses_the_models_task_class(monkeypatch):
    """Setting up an episode's values derives nothing of the model anew: no key, no generated module,
    the same class (copy.copy is a shallow copy, not the pickle rebuild); the record follows the values."""
    from mech_envs import variation
    from mech_envs.envs.task import pack_record

    env, _ = pendulum_env(randomize={"m": (0.8, 1.2), "action_cost": (0.0, 0.1)})

    def refused(*args, **kwargs):
        raise AssertionError("the model was derived again")

    monkeypatch.setattr(LagrangianModel, "generated", refused)
    monkeypatch.setattr(LagrangianModel, "_formula_source", refused)
    episode = variation.episode_env(env, {"m": 1.1, "l": 0.7, "action_cost": 0.05})
    assert type(episode) is type(env) and episode.model is env.model
    record, layout = pack_record(episode), env.layout.record
    assert (record[layout.param_m], record[layout.param_l], record[layout.param_g]) == (
        1.1,
        0.7,
        9.81,
    )
    assert record[layout.action_cost] == 0.05
    assert (
        env.parameters == {m: 1.0, l: 1.0, g: 9.81} and env.param_m == 1.0
    )  # the env is untouched
    _, info = env.reset(seed=0)
    assert env.param_m == info["parameters"]["m"] != 1.0
    assert env.parameters == {m: info["parameters"]["m"], l: 1.0, g: 9.81} == env.system.parameters
    assert env.nominal_value("m") == 1.0 and env.variable_arguments()["target"] == 2
    monkeypatch.undo()  # pickling rebuilds the env (in another process, the model's class too)
    again = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(again.step([0.3])[0], env.step([0.3])[0])


def test_a_symbol_named_like_an_attribute_is_drawn_per_row():
    """A symbol ``n`` (the env's attribute ``n`` is its number of coordinates): a vector env writes it
    into each row's record and still draws each start as the single env does."""
    import gymnasium as gym

    from mech_envs.lagrangian import register

    n, q = sp.Symbol("n", positive=True), sp.Function("q")(t)
    model = LagrangianModel(T=q.diff(t) ** 2 / 2, V=n * q**2 / 2, coordinates=[q], time=t)
    register(
        "tests/SpringN-v0", model, max_episode_steps=20, parameters={n: 4.0}, initial_noise=1.0
    )
    ranges = {"n": (1.0, 9.0)}
    venv = gym.make_vec(
        "tests/SpringN-v0", 3, vectorization_mode="vector_entry_point", randomize=ranges
    )
    assert venv.unwrapped.task.randomization.direct
    obs, info = venv.reset(seed=5)
    after = venv.step(np.zeros((3, 1)))[0]
    for i in range(3):
        env = gym.make("tests/SpringN-v0", randomize=ranges)
        single, single_info = env.reset(seed=5 + i)
        np.testing.assert_array_equal(single, obs[i])
        assert single_info["parameters"]["n"] == info["parameters"]["n"][i] == env.unwrapped.param_n
        np.testing.assert_array_equal(env.step(np.zeros(1))[0], after[i])


def draw_pendulum(canvas, q, parameters):
    """The docstring's drawing hook: the rod and the bob at angle theta from hanging down."""
    bob = parameters["l"] * np.array([np.sin(q["theta"]), -np.cos(q["theta"])])
    canvas.line((0.0, 0.0), bob, (60, 60, 60), 3)
    canvas.disc(bob, 10, (200, 70, 50))


BOB_COLOR = np.array([200, 70, 50])


def bob_centre(frame: np.ndarray) -> np.ndarray:
    """(column, row) of the bob's pixels in a frame."""
    rows, columns = np.nonzero(np.all(frame == BOB_COLOR, axis=-1))
    return np.array([columns.mean(), rows.mean()])


@pytest.mark.parametrize("drawing", [draw_pendulum, f"{__name__}:draw_pendulum"])
def test_a_drawing_hook_draws_the_system_where_its_state_puts_it(drawing):
    """``drawing=`` replaces the dials by the user's picture, fed the coordinates and parameters
    by name: the bob of length l = 1.5 at theta = π/2 lies l · scale pixels right of the pivot (the
    centre); given as 'module:attr', the env still pickles and its frame is the same."""
    env, theta = pendulum_env(
        parameters={m: 1.0, l: 1.5, g: 9.81},
        initial_noise=[0.0, 0.0],
        target=[np.pi / 2, 0.0],
        drawing=drawing,
        drawing_extent=2.0,
        render_mode="rgb_array",
    )
    env.reset(seed=0)
    frame = env.render()
    scale = 0.5 * 400 / 2.0  # pixels per world unit
    assert np.allclose(bob_centre(frame), [200 + 1.5 * scale, 200], atol=1.0)
    again = pickle.loads(pickle.dumps(env))
    assert np.array_equal(again.render(), frame)


def test_a_drawing_that_is_no_function_is_refused_by_name():
    with pytest.raises(TypeError, match="drawing must be None, a function"):
        pendulum_env(drawing=3)
    with pytest.raises(TypeError, match="drawing must be None, a function"):
        pendulum_env(drawing="no reference")
    env, _ = pendulum_env(drawing="tests.nowhere:draw", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="drawing: cannot import 'tests.nowhere:draw'"):
        env.render()
