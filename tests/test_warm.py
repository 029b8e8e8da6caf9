"""``python -m mech_envs.warm``: after it, a fresh process's first use of the id compiles nothing."""

import os
import subprocess
import sys

import gymnasium as gym
import pytest

from mech_envs import fast, warm

FIRST_USE = """
import gymnasium as gym, numpy as np, mech_envs
from numba.core import event
with event.install_recorder("numba:compile") as recorder:  # fires only on a compile, not a load
    env = gym.make("mech_envs/SlidingWedge-v0"); env.reset(seed=0); env.step(env.action_space.sample())
    envs = gym.make_vec("mech_envs/SlidingWedge-v0", num_envs=3); envs.reset(seed=1); envs.step(envs.action_space.sample())
    envs.reset(options={"reset_mask": np.array([True, False, True])})
names = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in recorder.buffer})
print(len(names), *names)
"""


@pytest.mark.skipif(
    not fast.ENABLED, reason="no compiled kernels: numba missing or MECH_ENVS_FAST=0"
)
def test_a_warmed_id_loads_its_kernels_in_a_fresh_process(tmp_path):
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}  # empty: a fresh machine's
    run = subprocess.run(
        [sys.executable, "-m", "mech_envs.warm", "mech_envs/SlidingWedge-v0", "--jobs", "1"],
        capture_output=True, text=True, env=environment, check=True, timeout=600,
    )  # fmt: skip
    assert "[1/1] mech_envs/SlidingWedge-v0: " in run.stdout and "1 id(s) in" in run.stdout
    assert any(tmp_path.rglob("*.nbi")), "nothing was written to numba's cache"
    first_use = subprocess.run(
        [sys.executable, "-c", FIRST_USE],
        capture_output=True, text=True, env=environment, check=True, timeout=600,
    )  # fmt: skip
    assert first_use.stdout.split()[0] == "0", f"compiled again: {first_use.stdout}"


def test_ids_are_grouped_by_the_physics_they_step():
    """The rigid-body tasks together, the gravitation ones (KeplerRendezvous's rocket too: its task
    names the two-body system), the wedge apart."""
    groups = warm.by_system(
        [
            "mech_envs/HeavyTop-v0",
            "mech_envs/KeplerTransfer-v0",
            "mech_envs/SlidingWedge-v0",
            "mech_envs/IntermediateAxis-Weak-v0",
            "mech_envs/KeplerRendezvous-v0",
            "mech_envs/ThreeBodyTransfer-v0",
        ]
    )
    assert groups == [
        [
            "mech_envs/KeplerTransfer-v0",
            "mech_envs/KeplerRendezvous-v0",
            "mech_envs/ThreeBodyTransfer-v0",
        ],
        ["mech_envs/HeavyTop-v0", "mech_envs/IntermediateAxis-Weak-v0"],
        ["mech_envs/SlidingWedge-v0"],
    ]


def test_unregistered_ids_and_bad_job_counts_are_refused(capsys):
    with pytest.raises(ValueError, match="not registered: \\['mech_envs/Nope-v0'\\]"):
        warm.warm(["mech_envs/Nope-v0"])
    with pytest.raises(ValueError, match="no ids"):
        warm.warm([])
    for jobs in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="jobs must be an integer >= 1"):
            warm.warm(["mech_envs/SlidingWedge-v0"], jobs=jobs)
    for argv in (["--jobs", "0"], ["mech_envs/Nope-v0"]):
        with pytest.raises(SystemExit):
            warm.main(argv)
    assert "not registered" in capsys.readouterr().err


def test_a_workers_error_reaches_the_caller():
    """An id registered here but not in the spawned workers (as a user's id without --import):
    the worker's error is raised by warm itself, not lost."""
    gym.register("mech_envs_test/Ghost-v0", entry_point="no_such_module:Env")
    try:
        with pytest.raises(gym.error.Error, match="mech_envs_test not found"):
            warm.warm(["mech_envs_test/Ghost-v0"], jobs=1, report=lambda line: None)
    finally:
        del gym.registry["mech_envs_test/Ghost-v0"]
