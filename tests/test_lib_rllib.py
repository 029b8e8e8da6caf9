"""Ray RLlib's PPO on a rigid-body and a gravitation id, through RLlib's own env runners: the
``"mech_envs:<id>"`` form with a remote env runner (a Ray worker process that never imported
mech_envs), and a creator registered with ``register_env`` sampling in the driver.  The code is
examples/rllib_ppo.py's (``--address`` for a cluster); the snippets of docs/libraries.md.

RLlib pins ``gymnasium==1.2.2``: ``.ci/run`` runs this file in a venv of its own (``.venv-rllib``,
``pip install -e .[rllib]``) so that the main venv keeps its newer Gymnasium."""

from __future__ import annotations

import math
import pathlib
import re
import subprocess
import sys

import pytest

pytest.importorskip("ray.rllib", exc_type=ImportError)
import ray  # noqa: E402

from examples import rllib_ppo  # noqa: E402

IDS = ["mech_envs/IntermediateAxis-v0", "mech_envs/KeplerTransfer-v0"]


ROOT = pathlib.Path(__file__).parents[1]


@pytest.mark.slow  # first in the file: its own local Ray, before the other tests' one starts
def test_the_example_script_trains_on_its_own_local_ray():
    command = [sys.executable, "examples/rllib_ppo.py", "--env", "mech_envs/KeplerTransfer-v0"]
    command += ["--iterations", "1", "--env-runners", "0", "--num-cpus", "1"]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    steps, loss = re.search(r"steps\s+(\d+)\s+return\s+\S+\s+loss\s+(\S+)", done.stdout).groups()
    assert int(steps) >= 256 and math.isfinite(float(loss))


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def train_once(config) -> dict:
    algo = config.build_algo()
    try:
        return algo.train()
    finally:
        algo.stop()


@pytest.mark.slow  # the rigid body on a remote runner, the gravitation id through a creator (and
@pytest.mark.parametrize("env_id", IDS[:1])  # the script): each ~10 s of a Ray already running
def test_ppo_with_the_module_prefix_on_a_remote_env_runner(env_id, local_ray):
    result = train_once(rllib_ppo.config(env_id, env_runners=1))
    assert result["num_env_steps_sampled_lifetime"] >= 256  # one batch, from the remote runner
    assert math.isfinite(result["learners"]["default_policy"]["total_loss"])


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS[1:])
def test_ppo_with_a_registered_creator_in_the_driver(env_id, local_ray):
    config = rllib_ppo.config(env_id, env_runners=0, use_creator=True, max_episode_steps=50)
    result = train_once(config)
    assert result["num_env_steps_sampled_lifetime"] >= 256
    assert math.isfinite(result["learners"]["default_policy"]["total_loss"])
    # episodes of 50 steps (the creator's env_config reaches gym.make) ended in the batch
    assert result["env_runners"]["episode_len_max"] <= 50
    assert math.isfinite(result["env_runners"]["episode_return_mean"])


@pytest.mark.slow
def test_the_native_vector_env_in_rllib_trains_as_gymnasiums_sync_vector_env(local_ray):
    """``gym_env_vectorize_mode="vector_entry_point"`` (RLlib's runner makes mech_envs' batched
    env) samples the very episodes of RLlib's default SyncVectorEnv: the same loss."""
    env_id = "mech_envs/KeplerTransfer-Randomized-v0"  # randomised physics: info["parameters"]
    native, sync = (
        train_once(rllib_ppo.config(env_id, env_runners=0, vectorize_mode=mode))
        for mode in ("vector_entry_point", "sync")
    )
    assert native["num_env_steps_sampled_lifetime"] == sync["num_env_steps_sampled_lifetime"]
    loss = native["learners"]["default_policy"]["total_loss"]
    assert math.isfinite(loss) and loss == pytest.approx(
        sync["learners"]["default_policy"]["total_loss"], rel=1e-6
    )
