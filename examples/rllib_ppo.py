"""RLlib's PPO on a mech_envs id, on this machine or on a Ray cluster.

    python examples/rllib_ppo.py --env mech_envs/KeplerTransfer-v0 --iterations 5
    python examples/rllib_ppo.py --address ray://head-node:10001 --env-runners 16

RLlib builds its envs inside its env runners, which are Ray worker processes that never imported
mech_envs: a bare id fails there with ``NamespaceNotFound: mech_envs``.  Either give the id as
``"mech_envs:<id>"`` (``gym.make`` imports the module first, in whatever process it runs) or
register a creator with ``ray.tune.registry.register_env`` (``--creator``).  ``--address`` joins a
running cluster (``ray start --head`` on one machine, ``ray start --address=...`` on the others;
every node needs mech_envs installed, or ship it with ``runtime_env``); without it a local Ray is
started.  ``--env-runners 0`` samples in the driver's own process.
"""

from __future__ import annotations

import argparse


def creator(env_id: str):
    """An env creator for ``register_env``: ``env_config`` is the id's keyword arguments.  In
    ``gym_env_vectorize_mode="vector_entry_point"`` RLlib asks the creator for the vector env,
    adding ``num_envs`` to ``env_config``: it gets mech_envs' native one."""

    def make(env_config):
        import gymnasium as gym

        import mech_envs  # noqa: F401  (registers the ids in the env runner's process)

        kwargs = dict(env_config)  # RLlib's EnvContext, a dict
        if "num_envs" in kwargs:
            return gym.make_vec(env_id, vectorization_mode="vector_entry_point", **kwargs)
        return gym.make(env_id, **kwargs)

    return make


def config(
    env_id: str,
    env_runners: int = 1,
    use_creator: bool = False,
    vectorize_mode: str = "vector_entry_point",
    **env_kwargs,
):
    """RLlib's PPO for ``env_id`` (small networks and batches: change them for a real run).
    ``vectorize_mode="vector_entry_point"`` steps each runner's envs as mech_envs' native vector
    env (one batched call, NextStep autoreset as RLlib expects); ``"sync"`` is RLlib's default,
    Gymnasium's SyncVectorEnv over ``gym.make``: the same episodes."""
    from ray.rllib.algorithms.ppo import PPOConfig

    if use_creator:
        from ray.tune.registry import register_env

        name = env_id.split("/")[-1]
        register_env(name, creator(env_id))
        env = name
    else:
        env = f"mech_envs:{env_id}"
    return (
        PPOConfig()
        .environment(env, env_config=env_kwargs)
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=2,
            gym_env_vectorize_mode=vectorize_mode,
        )
        .training(train_batch_size_per_learner=256, minibatch_size=64, num_epochs=1)
        .rl_module(model_config={"fcnet_hiddens": [32, 32]})
        .debugging(seed=0)
    )


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="mech_envs/IntermediateAxis-v0")
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--env-runners", type=int, default=1)
    parser.add_argument(
        "--creator", action="store_true", help="register_env instead of 'mech_envs:'"
    )
    parser.add_argument("--address", default=None, help="a Ray cluster (default: a local Ray)")
    parser.add_argument("--num-cpus", type=int, default=None, help="a local Ray's CPUs")
    args = parser.parse_args(argv)

    import ray

    ray.init(
        address=args.address,
        num_cpus=None if args.address else args.num_cpus,
        include_dashboard=False,
        log_to_driver=False,
    )
    algo = config(args.env, args.env_runners, args.creator).build_algo()
    results = []
    for _ in range(args.iterations):
        result = algo.train()
        results.append(result)
        print(
            f"steps {result['num_env_steps_sampled_lifetime']:>6.0f}  "
            f"return {result['env_runners'].get('episode_return_mean', float('nan')):8.3f}  "
            f"loss {result['learners']['default_policy']['total_loss']:.4f}"
        )
    algo.stop()
    ray.shutdown()
    return results


if __name__ == "__main__":
    main()
