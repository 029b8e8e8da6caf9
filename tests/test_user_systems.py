"""A user's own system from T and V: generated formulas against Gymnasium's own code, registration
through every entry point, the task builder, the cache, and bad input."""

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
import sympy as sp
from gymnasium.envs.classic_control.acrobot import AcrobotEnv
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

import mech_envs
from examples import acrobot, cartpole, double_pendulum_on_cart
from mech_envs import codegen, fast
from mech_envs.envs.lagrangian_env import LagrangianEnv
from mech_envs.lagrangian import LagrangianModel, register


def generated_rates(module, states, controls, parameters):
    dx = np.empty((states.shape[1], states.shape[0]))
    x = np.vstack([states.T, np.zeros(states.shape[0])])  # the time slot (unused)
    module.rates(x, controls.T, parameters, dx)
    return dx.T


def test_cartpole_from_t_and_v_is_gymnasiums_cartpole():
    """Gymnasium's CartPole-v1 step (Euler, tau 0.02) gives x'' and θ'' as its velocity change / tau."""
    model = cartpole.model()
    module = model.generated(actuated=[cartpole.x])
    p = np.array(
        [cartpole.PARAMETERS[sp.Symbol(name, positive=True)] for name in model.parameter_names()]
    )
    rng = np.random.default_rng(0)
    env = CartPoleEnv()
    for _ in range(20):
        state = rng.uniform([-2, -2, -0.5, -2], [2, 2, 0.5, 2])  # Gymnasium's order: x, x', θ, θ'
        action = int(rng.integers(2))
        env.state, env.steps_beyond_terminated = state.copy(), None
        env.step(action)
        after = np.asarray(
            env.state, dtype=np.float64
        )  # the float64 state, not the float32 observation
        gym_acc = (np.array([after[1], after[3]]) - state[[1, 3]]) / env.tau
        force = env.force_mag if action == 1 else -env.force_mag
        ours = generated_rates(module, state[[0, 2, 1, 3]][None], np.array([[force]]), p)[
            0
        ]  # ours: x, θ, x', θ'
        np.testing.assert_allclose(ours[2:], gym_acc, rtol=1e-9, atol=1e-9)


def test_acrobot_from_t_and_v_is_gymnasiums_acrobot():
    """Gymnasium's Acrobot-v1 ``_dsdt`` (its "book" dynamics) at random states and torques."""
    model = acrobot.model()
    module = model.generated(actuated=[acrobot.theta2])
    p = np.array(
        [acrobot.PARAMETERS[sp.Symbol(name, positive=True)] for name in model.parameter_names()]
    )
    rng = np.random.default_rng(1)
    env = AcrobotEnv()
    for _ in range(20):
        state = rng.uniform(
            [-np.pi, -np.pi, -4 * np.pi, -9 * np.pi], [np.pi, np.pi, 4 * np.pi, 9 * np.pi]
        )
        torque = rng.uniform(-1, 1)
        expected = np.array(env._dsdt(np.r_[state, torque])[:4])
        ours = generated_rates(module, state[None], np.array([[torque]]), p)[0]
        np.testing.assert_allclose(ours, expected, rtol=1e-9, atol=1e-9)


def test_generated_rates_agree_with_the_lambdified_system():
    """Two independent paths from the same model: the printed elimination and lambdify + np.linalg.solve."""
    model = double_pendulum_on_cart.model()
    module = model.generated(actuated=[double_pendulum_on_cart.x])
    values = {s: double_pendulum_on_cart.PARAMETERS[s] for s in double_pendulum_on_cart.PARAMETERS}
    system = model.to_system(values, actuated=[double_pendulum_on_cart.x])
    p = np.array([values[sp.Symbol(name, positive=True)] for name in model.parameter_names()])
    rng = np.random.default_rng(2)
    states, controls = rng.normal(size=(50, 6)), rng.normal(0, 5, (50, 1))
    np.testing.assert_allclose(
        generated_rates(module, states, controls, p),
        system.derivative(states, controls),
        rtol=1e-10,
        atol=1e-10,
    )
    energy = np.array([module.energy(np.r_[s, 0.0], p) for s in states])
    np.testing.assert_allclose(energy, system.energy(states), rtol=1e-12)


def test_the_double_pendulum_examples_step_is_accurate_at_its_substeps():
    """The example's ``substeps=5`` (RK4 at h = 0.01 s) against SciPy DOP853 over 1 s of free
    swinging, and RK4's 4th order: twice the substeps, ~16 x smaller error."""
    from scipy.integrate import solve_ivp

    from examples import double_pendulum
    from mech_envs.envs.task import pack_record

    errors = {}
    for substeps in (5, 10):
        env = gym.make(double_pendulum.ENV_ID, substeps=substeps).unwrapped
        env.reset(seed=3)
        start = env.state.copy()
        for _ in range(20):  # 20 steps of 0.05 s
            env.step(np.zeros(1))
        p = pack_record(env)

        def rates(_, x, env=env, p=p):
            dx = np.empty(len(x))
            type(env).rates(x, np.zeros(1), p, dx)
            return dx

        reference = solve_ivp(rates, (0.0, 1.0), start, method="DOP853", rtol=1e-12, atol=1e-12)
        errors[substeps] = np.abs(env.state[:4] - reference.y[:4, -1]).max()
    assert gym.spec(double_pendulum.ENV_ID).kwargs["substeps"] == 5
    assert errors[5] < 2e-6
    assert 8 < errors[5] / errors[10] < 32


# ----- registration: every entry point ------------------------------------------------------------------
def test_a_registered_system_is_reached_through_every_entry_point():
    env = gym.make(cartpole.ENV_ID)
    assert env.spec.max_episode_steps == 500 and isinstance(env.unwrapped, LagrangianEnv)
    obs, _ = env.reset(seed=0)
    if fast.ENABLED:
        assert hasattr(env.unwrapped._compiled.step, "py_func")  # compiled, as the built-ins
    envs = gym.make_vec(cartpole.ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    vector_obs, _ = envs.reset(seed=0)
    np.testing.assert_array_equal(vector_obs[0], obs)  # sub-env 0 replays reset(seed=0)
    venv = mech_envs.make_sb3_vec_env(cartpole.ENV_ID, 4, seed=0)
    assert venv.reset().shape == (4, 5)


def test_a_registered_system_varies_its_symbols_through_every_entry_point():
    """randomize of the model's symbols, given to gym.make, gym.make_vec and make_sb3_vec_env, or
    registered with the id: each episode (row) runs with its own drawn values in its record."""
    from mech_envs.envs.task import pack_record

    ranges = {"m": (0.05, 0.2), "l": (0.4, 0.6)}
    env = gym.make(cartpole.ENV_ID, randomize=ranges)
    _, info = env.reset(seed=0)
    record, fields = pack_record(env.unwrapped), env.unwrapped.layout.record
    assert record[fields.param_m] == info["parameters"]["m"] != cartpole.PARAMETERS[cartpole.m]
    assert record[fields.param_l] == info["parameters"]["l"] and record[fields.param_M] == 1.0
    envs = gym.make_vec(
        cartpole.ENV_ID, 4, vectorization_mode="vector_entry_point", randomize=ranges
    )
    _, info = envs.reset(seed=0)
    rows = envs.unwrapped.episodes.parameters
    np.testing.assert_array_equal(rows[fields.param_m], info["parameters"]["m"])
    np.testing.assert_array_equal(rows[fields.param_l], info["parameters"]["l"])
    assert len(set(info["parameters"]["m"].tolist())) == 4
    venv = mech_envs.make_sb3_vec_env(cartpole.ENV_ID, 4, seed=0, randomize=ranges)
    assert venv.reset().shape == (4, 5)
    kwargs = cartpole.arguments()
    model = kwargs.pop("model")
    register("tests/RandomCartPole-v0", model, max_episode_steps=500, randomize=ranges, **kwargs)
    first = gym.make("tests/RandomCartPole-v0").reset(seed=0)[1]["parameters"]
    assert first == gym.make(cartpole.ENV_ID, randomize=ranges).reset(seed=0)[1]["parameters"]


@pytest.mark.slow  # a training in a subprocess on a user's system it compiles: ~15-28 s, in make test-slow
def test_training_train_takes_a_users_module(tmp_path):
    out = tmp_path / "run"
    command = [
        sys.executable,
        "-m",
        "training.train",
        "--env",
        cartpole.ENV_ID,
        "--gym-packages",
        "examples.cartpole",
        "--timesteps",
        "256",
        "--n-envs",
        "2",
        "--out",
        str(out),
        "--no-progress",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert (out / "model.zip").exists() and '"gym_packages": [\n    "examples.cartpole"' in (
        out / "run.json"
    ).read_text()
    evaluation = subprocess.run(
        [sys.executable, "-m", "training.evaluate", str(out), "--episodes", "2", "--no-video"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert evaluation.returncode == 0, evaluation.stderr[-2000:]
    assert (
        "trained" in evaluation.stdout and "classical" not in evaluation.stdout
    )  # no classical baseline for a user's system


@pytest.mark.slow  # ~30-80 s: rl-zoo3's imports; tests/test_training.py runs zoo on a built-in id by default
def test_rl_zoo3_trains_on_a_users_id(tmp_path):
    """rl-zoo3's own train script: the user's module through ``--gym-packages``, a zoo config."""
    pytest.importorskip("rl_zoo3")
    config = tmp_path / "ppo.yml"
    config.write_text(
        f"{cartpole.ENV_ID}:\n  n_envs: 2\n  n_timesteps: 256\n  policy: 'MlpPolicy'\n  n_steps: 64\n"
    )
    command = [sys.executable, "-m", "rl_zoo3.train", "--gym-packages", "examples.cartpole"]
    command += ["--env", cartpole.ENV_ID, "--algo", "ppo", "--conf-file", str(config)]
    command += ["-f", str(tmp_path / "logs"), "--eval-freq", "-1", "--seed", "0"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert list((tmp_path / "logs" / "ppo").glob("examples-CartPoleFromTV-v0_1/*.zip"))


# ----- the task builder ---------------------------------------------------------------------------------
def test_bounds_and_the_termination_condition_end_an_episode():
    env = gym.make(cartpole.ENV_ID).unwrapped
    env.reset(seed=0, options={"state": [0.0, 0.25, 0.0, 0.0]})  # θ = 0.25 rad > 12°
    _, reward, terminated, _, info = env.step([0.0])
    assert (
        terminated and reward == 1.0 and not info["is_success"]
    )  # CartPole: +1 for the step that fails
    env.reset(seed=0, options={"state": [2.39, 0.0, 5.0, 0.0]})  # the cart runs off the track
    assert env.step([1.0])[2]
    obs, _ = env.reset(seed=0, options={"state": [0.0, 0.0, 0.0, 0.0]})
    _, reward, terminated, _, info = env.step([0.0])
    assert not terminated and reward == 1.0 and info["is_success"]


def test_the_alive_reward_and_the_quadratic_cost():
    t = sp.symbols("t")
    q = sp.Function("q")(t)
    model = LagrangianModel(
        T=q.diff(t) ** 2 / 2, V=q**2 / 2, coordinates=[q], time=t
    )  # a unit oscillator
    alive = LagrangianEnv(
        model, reward="alive", tolerance=2.0, state_cost=[1.0, 0.0], action_cost=0.0
    )
    alive.reset(seed=0, options={"state": [1.0, 0.0]})
    _, reward, *_ = alive.step([0.0])
    assert reward == pytest.approx(1.0 - abs(alive.state[0]) / 2.0, rel=1e-12)
    quadratic = LagrangianEnv(model, state_cost=[1.0, 0.5], action_cost=0.1)
    quadratic.reset(seed=0, options={"state": [1.0, 0.0]})
    _, reward, _, _, info = quadratic.step([0.5])
    x = quadratic.state
    assert reward == pytest.approx(-(x[0] ** 2 + 0.5 * x[1] ** 2) - 0.1 * 0.25, rel=1e-12)
    assert info["energy"] == pytest.approx(0.5 * (x[0] ** 2 + x[1] ** 2), rel=1e-12)


def test_invariants_leave_out_the_momenta_that_forces_change():
    """A free particle in the plane pushed along x: p_x is changed by the force, p_y is conserved."""
    t = sp.symbols("t")
    x, y = sp.Function("x")(t), sp.Function("y")(t)
    model = LagrangianModel(
        T=(x.diff(t) ** 2 + y.diff(t) ** 2) / 2, V=sp.Integer(0), coordinates=[x, y], time=t
    )
    env = LagrangianEnv(model, actuated=[x], initial_noise=1.0)
    env.reset(seed=0)
    info = env.step([1.0])[4]
    assert "p_y" in info and "p_x" not in info and info["p_y_drift"] < 1e-12
    assert "energy_drift" not in info  # a force acts: the energy is reported, not held


def test_the_dials_take_the_users_zero_direction():
    t = sp.symbols("t")
    theta = sp.Function("theta")(t)
    model = LagrangianModel(T=theta.diff(t) ** 2 / 2, V=sp.cos(theta), coordinates=[theta], time=t)
    frames = {}
    for direction in ("up", "down"):
        env = LagrangianEnv(
            model,
            angular=[theta],
            zero_direction=direction,
            render_mode="rgb_array",
            initial_noise=0.0,
        )
        env.reset(seed=0)
        frames[direction] = env.render()
    blue = lambda f: np.argwhere((f[..., 2] > 150) & (f[..., 0] < 90))[:, 0].mean()  # noqa: E731  (rows of the hand)
    assert blue(frames["up"]) < 200 < blue(frames["down"])  # row 0 is the top of the picture


def test_checkers_pickling_and_seeding():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(double_pendulum_on_cart.ENV_ID).unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(double_pendulum_on_cart.ENV_ID), warn=True)
    a = gym.make(double_pendulum_on_cart.ENV_ID)
    a.reset(seed=5)
    a.step([0.3])
    b = pickle.loads(pickle.dumps(a.unwrapped))
    np.testing.assert_array_equal(
        a.unwrapped.step([0.2])[0], b.step([0.2])[0]
    )  # mid-episode, the same next step
    c = gym.make(double_pendulum_on_cart.ENV_ID)
    np.testing.assert_array_equal(
        c.reset(seed=5)[0], gym.make(double_pendulum_on_cart.ENV_ID).reset(seed=5)[0]
    )


# ----- the cache ----------------------------------------------------------------------------------------
def test_generated_formulas_are_cached_by_the_model(tmp_path, monkeypatch):
    monkeypatch.setenv("MECH_ENVS_CACHE", str(tmp_path))
    t = sp.symbols("t")
    q = sp.Function("q")(t)
    k = sp.Symbol("k", positive=True)
    first = LagrangianModel(
        T=q.diff(t) ** 2 / 2, V=k * q**2 / 2, coordinates=[q], time=t
    ).generated()
    files = sorted((tmp_path / "generated").glob("*.py"))
    assert len(files) == 1 and files[0].stem == first.__name__
    written = files[0].stat().st_mtime_ns
    calls = []
    again = codegen.load(
        first.__name__.rsplit("_", 1)[-1], lambda: calls.append(1) or ""
    )  # a second process: no derivation
    assert again is first and not calls and files[0].stat().st_mtime_ns == written
    changed = LagrangianModel(
        T=q.diff(t) ** 2 / 2, V=k * q**4 / 4, coordinates=[q], time=t
    ).generated()
    assert (
        changed.__name__ != first.__name__ and len(list((tmp_path / "generated").glob("*.py"))) == 2
    )


def test_a_second_process_builds_the_env_from_the_cache():
    code = (
        "import time; t = time.perf_counter(); import examples.double_pendulum_on_cart as d, gymnasium as gym\n"
        "e = gym.make(d.ENV_ID); e.reset(seed=0); e.step([0.0]); print(time.perf_counter() - t)"
    )
    subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, timeout=600
    )  # warm: compiles if needed
    seconds = float(
        subprocess.run(
            [sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=600
        ).stdout
    )
    assert (
        seconds < 10
    )  # the README quotes the measured figure; this only catches a cache that never hits


# ----- bad input ----------------------------------------------------------------------------------------
def test_bad_models_and_specs_are_refused_clearly():
    t = sp.symbols("t")
    q = sp.Function("q")(t)
    with pytest.raises(TypeError, match="not a string"):
        LagrangianModel(T="q'**2/2", V=sp.Integer(0), coordinates=[q], time=t)
    with pytest.raises(ValueError, match="function of time"):
        LagrangianModel(
            T=sp.Symbol("v") ** 2, V=sp.Integer(0), coordinates=[sp.Symbol("q")], time=t
        )
    model = LagrangianModel(T=q.diff(t) ** 2 / 2, V=sp.Symbol("k") * q**2, coordinates=[q], time=t)
    with pytest.raises(ValueError, match="do not contain.*kk"):
        LagrangianEnv(model, parameters={sp.Symbol("k"): 1.0, sp.Symbol("kk"): 2.0})
    with pytest.raises(ValueError, match="lacks values"):
        LagrangianEnv(model)
    # the notes' spherical pendulum in (θ, φ): M = diag(1, sin²θ) is singular at the pole θ = 0
    theta, phi = sp.Function("theta")(t), sp.Function("phi")(t)
    polar = LagrangianModel(
        T=(theta.diff(t) ** 2 + sp.sin(theta) ** 2 * phi.diff(t) ** 2) / 2,
        V=sp.cos(theta),
        coordinates=[theta, phi],
        time=t,
    )
    with pytest.raises(ValueError, match="singular at the start state"):
        LagrangianEnv(polar, actuated=[theta])
    with pytest.raises(ValueError, match="namespace/Name-v0"):
        register("NoVersion", model)
    with pytest.raises(TypeError, match="sympy condition"):
        LagrangianEnv(model, parameters={sp.Symbol("k"): 1.0}, terminate="q > 1")
    with pytest.raises(ValueError, match="bounds"):
        LagrangianEnv(model, parameters={sp.Symbol("k"): 1.0}, bounds={q: (1.0, -1.0)})
