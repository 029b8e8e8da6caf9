"""``python -m mech_envs.warm``: after it, a fresh process's first use of the id compiles nothing."""

import os
import subprocess
import sys

import pytest

from mech_envs import warm

FIRST_USE = """
import gymnasium as gym, mech_envs
from numba.core import event
with event.install_recorder("numba:compile") as recorder:  # fires only on a compile, not a load
    env = gym.make("mech_envs/SlidingWedge-v0"); env.reset(seed=0); env.step(env.action_space.sample())
    envs = gym.make_vec("mech_envs/SlidingWedge-v0", num_envs=3); envs.reset(seed=1); envs.step(envs.action_space.sample())
names = sorted({e.data["dispatcher"].py_func.__qualname__ for _, e in recorder.buffer})
print(len(names), *names)
"""


def test_a_warmed_id_loads_its_kernels_in_a_fresh_process(tmp_path):
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}  # empty: a fresh machine's
    run = subprocess.run(
        [sys.executable, "-m", "mech_envs.warm", "mech_envs/SlidingWedge-v0", "--jobs", "1"],
        capture_output=True, text=True, env=environment, check=True, timeout=600,
    )  # fmt: skip
    assert "SlidingWedge: 1 id(s)" in run.stdout and "1 id(s) in" in run.stdout
    assert any(tmp_path.rglob("*.nbi")), "nothing was written to numba's cache"
    first_use = subprocess.run(
        [sys.executable, "-c", FIRST_USE],
        capture_output=True, text=True, env=environment, check=True, timeout=600,
    )  # fmt: skip
    assert first_use.stdout.split()[0] == "0", f"compiled again: {first_use.stdout}"


def test_ids_are_grouped_by_the_ladder_they_stand_on():
    groups = warm.by_task(
        ["mech_envs/HeavyTop-v0", "mech_envs/KeplerTransfer-v0", "mech_envs/HeavyTop-Weak-v0"]
    )
    assert groups == {
        "HeavyTop": ["mech_envs/HeavyTop-v0", "mech_envs/HeavyTop-Weak-v0"],
        "KeplerTransfer": ["mech_envs/KeplerTransfer-v0"],
    }


def test_unregistered_ids_and_bad_job_counts_are_refused():
    with pytest.raises(ValueError, match="not registered: \\['mech_envs/Nope-v0'\\]"):
        warm.warm(["mech_envs/Nope-v0"])
    with pytest.raises(SystemExit):
        warm.main(["--jobs", "0"])
