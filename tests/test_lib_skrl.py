"""skrl's front door on a rigid-body and a gravitation id: ``wrap_env`` over the native vector env
made with ``autoreset_mode="SameStep"`` (skrl's trainer assumes same-step autoreset: it stores the
step's observation as the next one and never asks for a reset), then skrl's PPO with its
``SequentialTrainer`` for a few rollouts.  The snippets of docs/libraries.md."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("skrl")

from skrl.agents.torch.ppo import PPO, PPO_CFG  # noqa: E402
from skrl.envs.wrappers.torch import wrap_env  # noqa: E402
from skrl.memories.torch import RandomMemory  # noqa: E402
from skrl.models.torch import DeterministicMixin, GaussianMixin, Model  # noqa: E402
from skrl.trainers.torch import SequentialTrainer  # noqa: E402

import mech_envs  # noqa: E402, F401  (registers the ids)

IDS = ["mech_envs/IntermediateAxis-v0", "mech_envs/KeplerTransfer-v0"]


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


class Policy(GaussianMixin, Model):
    def __init__(self, observation_space, action_space, device):
        Model.__init__(
            self, observation_space=observation_space, action_space=action_space, device=device
        )
        GaussianMixin.__init__(self, clip_actions=True)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(self.num_observations, 32),
            torch.nn.Tanh(),
            torch.nn.Linear(32, self.num_actions),
        )
        self.log_std = torch.nn.Parameter(torch.zeros(self.num_actions))

    def compute(self, inputs, role=""):
        return self.net(inputs["observations"]), {"log_std": self.log_std}


class Value(DeterministicMixin, Model):
    def __init__(self, observation_space, action_space, device):
        Model.__init__(
            self, observation_space=observation_space, action_space=action_space, device=device
        )
        DeterministicMixin.__init__(self)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(self.num_observations, 32), torch.nn.Tanh(), torch.nn.Linear(32, 1)
        )

    def compute(self, inputs, role=""):
        return self.net(inputs["observations"]), {}


@pytest.mark.parametrize("env_id", IDS)
def test_wrap_env_takes_the_native_vector_env(env_id):
    env = wrap_env(gym.make_vec(env_id, num_envs=4, autoreset_mode="SameStep"))
    assert env.num_envs == 4
    assert env.observation_space == gym.spec(env_id).make().observation_space
    obs, _ = env.reset()
    assert obs.shape == (4, env.observation_space.shape[0])
    obs, reward, terminated, truncated, _ = env.step(torch.zeros(4, 3))
    assert obs.shape == (4, env.observation_space.shape[0])
    assert reward.shape == terminated.shape == truncated.shape == (4, 1)
    assert torch.isfinite(reward).all()
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_ppo_trains_through_wrap_env_in_same_step_autoreset(env_id):
    torch.manual_seed(0)
    n, rollouts = 8, 32
    env = wrap_env(
        gym.make_vec(env_id, num_envs=n, autoreset_mode="SameStep", max_episode_steps=20)
    )
    models = {
        "policy": Policy(env.observation_space, env.action_space, env.device),
        "value": Value(env.observation_space, env.action_space, env.device),
    }
    cfg = PPO_CFG(rollouts=rollouts, learning_epochs=2, mini_batches=2)
    cfg.experiment.write_interval = 0  # no TensorBoard files; keep the tracked losses in memory
    cfg.experiment.checkpoint_interval = 0
    memory = RandomMemory(memory_size=rollouts, num_envs=n, device=env.device)
    agent = PPO(
        models=models,
        memory=memory,
        observation_space=env.observation_space,
        action_space=env.action_space,
        device=env.device,
        cfg=cfg,
    )
    trainer = SequentialTrainer(
        env=env,
        agents=agent,
        cfg={
            "timesteps": 2 * rollouts,
            "headless": True,
            "disable_progressbar": True,
            "close_environment_at_exit": False,
        },
    )
    trainer.train()
    env.close()
    losses = agent.tracking_data["Loss / Policy loss"] + agent.tracking_data["Loss / Value loss"]
    assert len(losses) == 2 * 2 and np.isfinite(losses).all()  # two updates, two losses each
    rewards = memory.get_tensor_by_name("rewards")
    ended = memory.get_tensor_by_name("terminated") | memory.get_tensor_by_name("truncated")
    assert rewards.shape == (rollouts, n, 1) and torch.isfinite(rewards).all()
    # episodes of 20 steps ended inside the last rollout of 32 steps, and no stored transition is
    # NEXT_STEP's autoreset step (reward exactly 0, neither flag set), which skrl cannot tell apart
    assert ended.any(dim=0).all()
    assert (rewards != 0.0).all()
