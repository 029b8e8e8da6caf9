"""A first use on a cold machine (mech_envs.background): the env steps at once on the numpy driver
while a process of its own compiles the kernels, and the compiled driver takes over when they are
cached.  The suite itself runs with MECH_ENVS_COMPILE=wait (conftest.py): these tests set the
default in fresh processes with an empty numba cache of their own."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mech_envs import background, fast

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from first_use import run_probe  # noqa: E402  (benchmarks/first_use.py: one fresh process's figures)

needs_numba = pytest.mark.skipif(
    not fast.ENABLED, reason="no compiled kernels: numba missing or MECH_ENVS_FAST=0"
)


@needs_numba
def test_a_cold_first_use_steps_at_once_and_the_compiled_driver_takes_over(tmp_path):
    """SlidingWedge, empty cache: the first reset and step within the issue's 10 s (they take
    ~0.7 s; a cold compile in the caller ~15 s), on the numpy stand-in in the single env and in a
    vector env beside it, whose steps are those of the numpy driver exactly; the compiled driver
    takes over in both, mid-episode, and the process that steps compiles nothing itself (the
    background process compiled what it needs, a partial reset's report included)."""
    cold = run_probe("mech_envs/SlidingWedge-v0", tmp_path / "cache")
    assert cold["first_use_s"] < 10.0
    assert cold["stood_in"] and cold["vector_stood_in"] and cold["compiled"]
    assert cold["stand_in_steps"] > 0 and cold["compiled_here"] == []
    numpy_driver = run_probe("mech_envs/SlidingWedge-v0", tmp_path / "unused", fast="0")
    assert cold["observations"] == numpy_driver["observations"]
    assert cold["vector_observations"] == numpy_driver["vector_observations"]
    # now cached: the next process loads the kernels at its first use and never stands in
    warm = run_probe("mech_envs/SlidingWedge-v0", tmp_path / "cache")
    assert not warm["stood_in"] and warm["stand_in_steps"] == 0 and warm["compiled_here"] == []


@needs_numba
def test_wait_mode_compiles_in_the_caller(tmp_path):
    """The kernels compile before the first reset returns; nothing is left to compile after."""
    waited = run_probe("mech_envs/SlidingWedge-v0", tmp_path / "cache", mode="wait")
    assert not waited["stood_in"] and waited["compiled"] and waited["stand_in_steps"] == 0
    assert waited["compiled_here"] == []


def test_a_compilation_runs_an_importable_function_in_its_own_process(tmp_path):
    made = tmp_path / "made"
    compilation = background.Compilation("pathlib:Path.mkdir", (made,), "a folder")
    compilation.wait()
    assert compilation.done() and compilation.failure() is None and made.is_dir()
    failing = background.Compilation("pathlib:Path.mkdir", (made,), "the same folder")
    failing.wait()
    assert failing.done() and "FileExistsError" in failing.failure()


def test_an_unknown_mode_is_refused_in_one_line():
    result = subprocess.run(
        [sys.executable, "-c", "import mech_envs"],
        capture_output=True,
        text=True,
        env={**os.environ, "MECH_ENVS_COMPILE": "later"},
        cwd=ROOT,
    )
    assert result.returncode != 0
    assert "MECH_ENVS_COMPILE must be one of ('background', 'wait'), got 'later'" in result.stderr


@needs_numba
def test_a_users_system_compiles_in_the_background_too(tmp_path):
    """A user's system (examples/double_pendulum.py, from T and V) is a class made at run time:
    the compiling process makes it again from the model's pickle and the generated formulas
    (``compile_recipe``), and the process that steps it compiles nothing itself."""
    cold = run_probe("examples/DoublePendulum-v0", tmp_path / "cache")
    assert cold["first_use_s"] < 10.0
    assert cold["stood_in"] and cold["compiled"] and cold["compiled_here"] == []
    numpy_driver = run_probe("examples/DoublePendulum-v0", tmp_path / "unused", fast="0")
    assert cold["observations"] == numpy_driver["observations"]
