"""A new task end to end in well under 100 lines (docs/adding-a-task.md walks through it): a cart
on a frictionless track, pushed back to x = 0.  No kernel of its own: its ``rates`` formula is
integrated by the driver's RK4, compiled; it runs in the single env, the native vector env and the
SB3 adapter with no further code."""

import gymnasium as gym
import numpy as np
import pytest

from mech_envs import fast, validation
from mech_envs.envs.base import MechEnv
from mech_envs.envs.task import Argument, TaskLayout, fields, state_fields
from mech_envs.formula import formula
from mech_envs.systems.base import System


class Track(System):
    state_labels = ("x", "v")
    control_labels = ("force",)


X, U = state_fields(Track), fields("force", name="Control")
A = fields("push", name="Action")
P = fields("dt", "substeps", "mass", "max_force", name="Record")
M, V = fields(name="Memory"), fields("momentum", name="Invariants")
T, I = fields("distance", name="Terms"), fields("is_success", name="Info")  # noqa: E741
O = fields("x", "v", name="Observation")


class CartEnv(MechEnv):
    """Push a cart back to the origin.

    ## Arguments
    {arguments}
    """

    arguments = (
        Argument("mass", 1.0, "kg", validation.greater_than_zero),
        Argument("max_force", 1.0, "N at ``|action| = 1``", validation.at_least_zero),
        Argument("dt", 0.1, "s", validation.greater_than_zero),
        Argument("substeps", 4, "RK4 steps per step", validation.integer(1)),
    )
    layout = TaskLayout(
        state=X,
        record=P,
        memory=M,
        invariants=V,
        terms=T,
        info=I,
        observation=O,
        booleans=("is_success",),
    )

    def setup(self, render_mode):
        self.start_env(Track(), render_mode)
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (O._size,), dtype=np.float32)

    def draw(self, rng):
        return (rng.uniform(-1.0, 1.0), 0.0)

    @staticmethod
    @formula
    def control(x, a, p, u):
        u[U.force] = a[A.push] * p[P.max_force]

    @staticmethod
    @formula
    def rates(x, u, p, dx):
        dx[X.x], dx[X.v] = x[X.v], u[U.force] / p[P.mass]

    @staticmethod
    @formula
    def reward(x0, x, a, m, p, terms):
        terms[T.distance] = -np.abs(x[X.x])

    @staticmethod
    @formula
    def invariants(x, p, v):
        v[V.momentum] = p[P.mass] * x[X.v]

    @staticmethod
    @formula
    def info(x, m, terminated, p, i):
        i[I.is_success] = np.logical_and(np.abs(x[X.x]) < 0.05, np.abs(x[X.v]) < 0.05)

    @staticmethod
    @formula
    def observe(x, m, p, o):
        o[O.x], o[O.v] = x[X.x], x[X.v]


# ----- what it gets for free -----------------------------------------------------------------------
def test_the_toy_task_runs_compiled_and_matches_the_closed_form():
    env = CartEnv(mass=2.0)
    obs, info = env.reset(seed=0)
    x0 = env.state[0]
    if fast.ENABLED:
        assert hasattr(env._compiled.step, "py_func")  # the compiled driver, not the numpy one
    for _ in range(10):  # constant force 1 N on 2 kg for 1 s: x = x0 + t²/4 (RK4 is exact on it)
        obs, reward, terminated, truncated, info = env.step([1.0])
    assert env.state[0] == pytest.approx(x0 + 0.25, abs=1e-12) and env.state[1] == pytest.approx(
        0.5, abs=1e-12
    )
    assert reward == pytest.approx(-abs(env.state[0])) and info["momentum"] == pytest.approx(1.0)
    assert "mass" in CartEnv.__doc__ and CartEnv().mass == 1.0
    with pytest.raises(ValueError, match="mass"):
        CartEnv(mass=-1.0)


def test_the_toy_task_runs_in_the_vector_env_and_the_sb3_adapter():
    from mech_envs.sb3 import MechSB3VecEnv
    from mech_envs.vector import MechVectorEnv

    envs = MechVectorEnv(CartEnv, num_envs=3, max_episode_steps=5)
    obs, _ = envs.reset(seed=0)
    single = CartEnv()
    for i in range(3):  # sub-env i replays the single env's reset(seed=i)
        np.testing.assert_array_equal(obs[i], single.reset(seed=i)[0])
    for _ in range(6):
        obs, reward, terminated, truncated, info = envs.step(np.ones((3, 1)))
    assert obs.shape == (3, 2) and info["momentum"].shape == (3,)
    if fast.ENABLED:
        assert hasattr(envs.episodes.compiled.step, "py_func")
    venv = MechSB3VecEnv(CartEnv, num_envs=4)
    venv.seed(0)
    obs = venv.reset()
    obs, reward, done, infos = venv.step(np.zeros((4, 1)))
    assert obs.shape == (4, 2) and reward.shape == (4,) and "is_success" in infos[0]


def test_the_toy_task_passes_the_env_checkers():
    from gymnasium.utils.env_checker import check_env

    check_env(CartEnv(), skip_render_check=True)
