"""TorchRL's front doors on a rigid-body and a gravitation id: ``GymEnv(id)``, ``GymEnv(id,
num_envs=...)`` (Gymnasium's AsyncVectorEnv in spawned workers), ``GymWrapper`` over the native
vector env in SAME_STEP and DISABLED autoreset, ``check_env_specs``, and a short PPO training
(TorchRL's own ``Collector``, ``ClipPPOLoss`` and ``GAE``).  The snippets of docs/libraries.md."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

torch = pytest.importorskip("torch")
torchrl = pytest.importorskip("torchrl")

from tensordict.nn import NormalParamExtractor, TensorDictModule  # noqa: E402
from torchrl.collectors import Collector  # noqa: E402
from torchrl.envs import GymEnv, GymWrapper, check_env_specs  # noqa: E402
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator  # noqa: E402
from torchrl.objectives import ClipPPOLoss  # noqa: E402
from torchrl.objectives.value import GAE  # noqa: E402

import mech_envs  # noqa: E402, F401  (registers the ids in this process)

IDS = ["mech_envs/IntermediateAxis-v0", "mech_envs/KeplerTransfer-v0"]


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.mark.parametrize("env_id", IDS)
def test_gym_env_single_passes_check_env_specs_and_rolls_out(env_id):
    env = GymEnv(
        env_id
    )  # TorchRL retries gym.make without its frameskip= (our TypeError's wording)
    check_env_specs(env)
    env.set_seed(0)
    rollout = env.rollout(20)
    n_obs = gym.spec(env_id).make().observation_space.shape[0]
    assert rollout["next", "observation"].shape[-1] == n_obs
    assert rollout["action"].shape[-1] == 3
    assert torch.isfinite(rollout["next", "reward"]).all()
    env.close()


@pytest.mark.slow  # 2 spawned worker processes, each importing torch, gymnasium and mech_envs
@pytest.mark.parametrize("env_id", IDS)
def test_gym_env_num_envs_in_spawned_workers_with_the_module_prefix(env_id):
    # The workers are new processes that have not imported mech_envs: "mech_envs:" makes
    # gym.make import it there first (a bare id fails with NamespaceNotFound in the workers).
    env = GymEnv(f"mech_envs:{env_id}", num_envs=2)
    assert env.batch_size == torch.Size([2])
    check_env_specs(env)
    rollout = env.rollout(10, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([2, 10])
    assert torch.isfinite(rollout["next", "reward"]).all()
    env.close()


def native(env_id: str, num_envs: int, mode: str, **kwargs) -> GymWrapper:
    """The native vector env (one process, all rows in one batched step), as TorchRL takes it."""
    return GymWrapper(gym.make_vec(env_id, num_envs=num_envs, autoreset_mode=mode, **kwargs))


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", ["SameStep", "Disabled"])
def test_gym_wrapper_over_the_native_vector_env(env_id, mode):
    env = native(env_id, 4, mode, max_episode_steps=15)
    assert env.batch_size == torch.Size([4])
    check_env_specs(env)
    rollout = env.rollout(40, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([4, 40])
    assert torch.isfinite(rollout["next", "reward"]).all()
    # every episode of 15 steps is truncated, and the row starts again at the step after
    assert rollout["next", "truncated"][:, 14].all() and rollout["next", "done"].sum() >= 8
    env.close()


def test_torchrl_refuses_next_step_autoreset():
    """The reason to choose a mode: NextStep (the native vector env's default) is refused."""
    envs = gym.make_vec(IDS[0], num_envs=2)
    with pytest.raises(RuntimeError, match="SAME_STEP or DISABLED"):
        GymWrapper(envs)
    envs.close()


RUNG = "mech_envs/KeplerTransfer-Randomized-v0"  # info["parameters"]: a dict of the drawn values


def test_a_rung_with_randomised_physics_in_disabled_autoreset():
    """TorchRL resets a DISABLED vector env's ended rows itself (``reset_mask``) and reads no info:
    the rungs whose info holds a dict (``info["parameters"]``) go through it."""
    env = native(RUNG, 3, "Disabled", max_episode_steps=10)
    check_env_specs(env)
    rollout = env.rollout(25, break_when_any_done=False)
    assert rollout["next", "done"].sum() == 6 and torch.isfinite(rollout["next", "reward"]).all()
    env.close()


@pytest.mark.parametrize("make", ["native", "SyncVectorEnv"])
def test_torchrls_info_reader_cannot_spec_a_nested_info_dict(make):
    """Not ours: in SAME_STEP TorchRL's info reader fails on ``info["parameters"]`` (a nested dict,
    as Gymnasium batches one) for Gymnasium's own SyncVectorEnv too.  When this starts passing
    through, docs/libraries.md's advice (DISABLED for such ids) can go."""
    if make == "native":
        envs = gym.make_vec(RUNG, num_envs=2, autoreset_mode="SameStep")
    else:
        envs = gym.vector.SyncVectorEnv([lambda: gym.make(RUNG)] * 2, autoreset_mode="SameStep")
    with pytest.raises(RuntimeError, match="expand_specs"):
        GymWrapper(envs)
    envs.close()


def test_same_step_hands_torchrl_the_final_observation_not_the_next_episodes_start():
    """A done row's ``("next", "observation")`` is the last observation of its episode (read
    from ``final_obs``), the single env's own; the row's next ``observation`` is a new start."""
    env_id, limit = "mech_envs/IntermediateAxis-v0", 6
    env = native(env_id, 2, "SameStep", max_episode_steps=limit)
    env.set_seed(7)  # a reset with seed=7: row i is seeded 7 + i; the rollout resets once more
    zero = TensorDictModule(
        lambda obs: torch.zeros(*obs.shape[:-1], 3), ["observation"], ["action"]
    )
    rollout = env.rollout(limit + 2, zero, break_when_any_done=False)
    single = gym.make(env_id, max_episode_steps=limit)
    for row in range(2):
        single.reset(seed=7 + row)
        obs, _ = single.reset()
        np.testing.assert_allclose(rollout["observation"][row, 0].numpy(), obs)
        for _ in range(limit):
            obs, *_ = single.step(np.zeros(3))
        np.testing.assert_allclose(rollout["next", "observation"][row, limit - 1].numpy(), obs)
        # the row's next observation is a new episode's start (when every row ends at once,
        # TorchRL's GymWrapper._reset resets them all once more: a later draw of the same rows)
        assert not np.allclose(rollout["observation"][row, limit].numpy(), obs)
    env.close()


def ppo_parts(env):
    """TorchRL's PPO tutorial, shrunk: a tanh-Gaussian actor, a value MLP, GAE and ClipPPOLoss."""
    n_obs = env.observation_spec["observation"].shape[-1]
    n_act = env.action_spec.shape[-1]
    actor_net = torch.nn.Sequential(
        MLP(in_features=n_obs, out_features=2 * n_act, num_cells=[32]), NormalParamExtractor()
    )
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        spec=env.action_spec,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
    )
    critic = ValueOperator(MLP(in_features=n_obs, out_features=1, num_cells=[32]), ["observation"])
    advantage = GAE(gamma=0.99, lmbda=0.95, value_network=critic, average_gae=True)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=1e-3)
    return actor, advantage, loss


@pytest.mark.slow
@pytest.mark.parametrize(("env_id", "mode"), [(IDS[0], "SameStep"), (IDS[1], "Disabled")])
def test_ppo_trains_on_the_native_vector_env(env_id, mode):
    torch.manual_seed(0)
    env = native(env_id, 8, mode, max_episode_steps=50)
    actor, advantage, loss = ppo_parts(env)
    optimiser = torch.optim.Adam(loss.parameters(), lr=3e-4)
    collector = Collector(
        env, actor, frames_per_batch=256, total_frames=768, auto_register_policy_transforms=False
    )
    frames, episodes_ended, losses = 0, 0, []
    for batch in collector:
        frames += batch.numel()
        episodes_ended += int(batch["next", "done"].sum())
        assert torch.isfinite(batch["next", "reward"]).all()
        with torch.no_grad():
            advantage(batch)
        for minibatch in batch.reshape(-1).split(64):
            terms = loss(minibatch)
            total = terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]
            optimiser.zero_grad()
            total.backward()
            optimiser.step()
            losses.append(total.item())
    collector.shutdown()
    assert frames == 768 and episodes_ended >= 8  # 96 steps a row: every row ended an episode
    assert len(losses) == 3 * 4 and np.isfinite(losses).all()
