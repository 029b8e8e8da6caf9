"""A first use on a cold machine (mech_envs.background): the env steps at once on the numpy driver
while a process of its own compiles the kernels, and the compiled driver takes over when they are
cached.  The suite itself runs with MECH_ENVS_COMPILE=wait (conftest.py): these tests set the
default in fresh processes with an empty numba cache of their own."""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from mech_envs import background, fast
from mech_envs.envs import task as task_layer
from mech_envs.envs.sliding_wedge import SlidingWedgeEnv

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


@pytest.mark.slow  # a cold compile of ~15 s: in make test-slow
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
    assert repr(compilation) == "<Compilation of a folder: done>"
    failing = background.Compilation("pathlib:Path.mkdir", (made,), "the same folder")
    failing.wait()
    assert failing.done() and "FileExistsError" in failing.failure()
    assert repr(failing) == "<Compilation of the same folder: failed>"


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


@pytest.mark.slow  # a cold compile and a derivation: in make test-slow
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


class _EndsAfter:
    """A background compilation that ends after ``looks`` looks (the kernels being cached already:
    the take-over loads them)."""

    def __init__(self, looks):
        self.looks = looks

    def done(self):
        self.looks -= 1
        return self.looks < 0

    def failure(self):
        return None


def _rollout(env, steps=160):
    """Observations, rewards and the drifts' info of ``steps`` steps of seeded random actions, and
    the step at which the driver stopped standing in (None: it never stood in)."""
    driver = (
        (lambda: env.unwrapped.episodes.compiled)
        if hasattr(env, "num_envs")
        else (lambda: env.unwrapped._compiled)
    )
    rng = np.random.default_rng(5)
    observations, rewards, infos, standing_in = [env.reset(seed=11)[0]], [], [], []
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape)
        observation, reward, terminated, truncated, info = env.step(action)
        observations.append(observation)
        rewards.append(reward)
        infos.append([v for key, v in sorted(info.items()) if key.startswith("drift")])
        if not hasattr(env, "num_envs") and (terminated or truncated):
            observations.append(env.reset()[0])
        standing_in.append(driver().stands_in_for is not None)
    taken_over = standing_in.index(False) if standing_in[0] and not standing_in[-1] else None
    return observations, rewards, infos, taken_over


@needs_numba
@pytest.mark.parametrize("vector", [False, True], ids=["single", "vector"])
def test_the_compiled_driver_takes_over_mid_episode_where_the_stand_in_left_off(
    monkeypatch, vector
):
    """Randomized physics and the hard challenge (its parameter drift lives in the driver's
    parameter column): a run whose first 40 steps stand in, then hand over, matches the run
    compiled throughout to the numpy driver's 1e-12 per step — values carried across, not
    restarted (a take-over that dropped the drifted parameters differed by 5e-5)."""
    kwargs = {"randomize": "medium", "challenge": "hard"}
    if vector:
        make = lambda: gym.make_vec("mech_envs/SlidingWedge-v0", num_envs=3, **kwargs)  # noqa: E731
    else:
        make = lambda: gym.make("mech_envs/SlidingWedge-v0", **kwargs)  # noqa: E731
    compiled = _rollout(make())
    assert compiled[3] is None
    env = make()  # its construction tries the randomization's box on the compiled driver
    f = task_layer._formulas(SlidingWedgeEnv)
    monkeypatch.setattr(f, "kernels", None)
    monkeypatch.setattr(f, "compilation", _EndsAfter(40))
    handed_over = _rollout(env)
    assert handed_over[3] is not None and 30 < handed_over[3] < 60
    for a, b in zip(compiled[:3], handed_over[:3]):
        np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-9, atol=1e-9)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no os.fork")
def test_a_process_forked_during_a_compilation_waits_for_it_too():
    """A forked process cannot wait for its parent's child (its poll() would say it has ended at
    once): it reads the status file the compiling process writes when it ends."""
    compilation = background.Compilation("time:sleep", (2.0,), "a nap")
    pid = os.fork()
    if pid == 0:  # the forked process: not done at once, done once the nap is over
        import time

        started = time.monotonic()
        early = compilation.done()
        while not compilation.done():
            time.sleep(0.05)
        os._exit(0 if not early and time.monotonic() - started > 1.0 else 1)
    _, status = os.waitpid(pid, 0)
    compilation.wait()
    assert os.waitstatus_to_exitcode(status) == 0
    assert compilation.done() and compilation.failure() is None
