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
