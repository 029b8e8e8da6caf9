"""Tianshou's front door on a rigid-body and a gravitation id: its own vector envs over
``gym.make`` (``DummyVectorEnv`` in this process, ``SubprocVectorEnv`` in forked workers), its
``Collector`` and a short PPO training (``tianshou.algorithm.PPO`` run by its on-policy trainer).
The snippets of docs/libraries.md."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("tianshou")

from tianshou.algorithm import PPO  # noqa: E402
from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy  # noqa: E402
from tianshou.algorithm.optim import AdamOptimizerFactory  # noqa: E402
from tianshou.data import Collector, VectorReplayBuffer  # noqa: E402
from tianshou.env import DummyVectorEnv, SubprocVectorEnv  # noqa: E402
from tianshou.trainer import OnPolicyTrainerParams  # noqa: E402
from tianshou.utils.net.common import Net  # noqa: E402
from tianshou.utils.net.continuous import (  # noqa: E402
    ContinuousActorProbabilistic,
    ContinuousCritic,
)
from torch.distributions import Independent, Normal  # noqa: E402

import mech_envs  # noqa: E402, F401  (registers the ids)

IDS = ["mech_envs/IntermediateAxis-v0", "mech_envs/KeplerTransfer-v0"]


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def ppo(env: gym.Env) -> PPO:
    """Tianshou's continuous PPO (its MuJoCo example, shrunk to one hidden layer of 32)."""
    obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
    actor = ContinuousActorProbabilistic(
        preprocess_net=Net(state_shape=obs_shape, hidden_sizes=[32]),
        action_shape=act_shape,
        unbounded=True,
    )
    critic = ContinuousCritic(preprocess_net=Net(state_shape=obs_shape, hidden_sizes=[32]))
    policy = ProbabilisticActorPolicy(
        actor=actor,
        dist_fn=lambda loc_scale: Independent(Normal(*loc_scale), 1),
        action_space=env.action_space,
        action_scaling=False,  # the action space is already [-1, 1]
        action_bound_method="clip",
    )
    return PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=3e-4))


@pytest.mark.parametrize("env_id", IDS)
def test_collector_over_tianshous_dummy_vector_env(env_id):
    envs = DummyVectorEnv([lambda: gym.make(env_id) for _ in range(2)])
    envs.seed(0)
    algorithm = ppo(gym.make(env_id))
    collector = Collector(algorithm, envs, VectorReplayBuffer(200, 2))
    collector.reset()
    stats = collector.collect(n_step=40)
    assert stats.n_collected_steps == 40
    batch, _ = collector.buffer.sample(0)
    assert batch.obs.shape == (40, gym.spec(env_id).make().observation_space.shape[0])
    assert np.isfinite(batch.rew).all()
    envs.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_ppo_trains_on_tianshous_subprocess_vector_env(env_id):
    torch.manual_seed(0)
    envs = SubprocVectorEnv([lambda: gym.make(env_id) for _ in range(2)], context="fork")
    envs.seed(0)
    algorithm = ppo(gym.make(env_id))
    collector = Collector(algorithm, envs, VectorReplayBuffer(512, 2))
    result = algorithm.run_training(
        OnPolicyTrainerParams(
            training_collector=collector,
            max_epochs=1,
            epoch_num_steps=512,
            collection_step_num_env_steps=256,
            update_step_num_repetitions=2,
            batch_size=64,
            test_in_training=False,
            verbose=False,
            show_progress=False,
        )
    )
    envs.close()
    assert result.train_step == 512 and result.update_step >= 2
    assert np.isfinite(collector.buffer.rew[: len(collector.buffer)]).all()
