"""The benchmark's ladders (mech_envs.ladders): every task's rungs are registered ids that run, every
rung takes ``split="test"``, the test split's physics is disjoint from training's (by construction
and by draws), and scores normalise between zero action and the reference."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mech_envs
from mech_envs import ladders, registration, variation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import ladder_knee  # noqa: E402

RUNG_IDS = [env_id for ladder in mech_envs.LADDERS.values() for env_id in ladder]


def test_every_task_has_a_ladder_of_at_least_three_registered_rungs():
    tasks = {env_id.split("/")[1].rsplit("-", 1)[0] for env_id in mech_envs.ENV_IDS}
    assert set(mech_envs.LADDERS) == tasks
    for task, ladder in mech_envs.LADDERS.items():
        assert len(ladder) >= 3
        assert ladder[0] == f"mech_envs/{task}-v0"
        assert len(set(ladder)) == len(ladder)
        for rank, env_id in enumerate(ladder):
            assert env_id in gym.registry
            assert ladders.rung_of(env_id) == (task, rank)
    with pytest.raises(ValueError, match="no ladder"):
        ladders.rung_of("CartPole-v1")


def test_the_weak_rungs_sit_at_the_measured_knee():
    """Each -Weak-v0's actuator bound is the knee fraction that benchmarks/ladder_knee.py measured
    times the task's nominal bound; a task without one had its knee at the nominal bound or none."""
    record = json.loads((ROOT / "benchmarks" / "ladder_knee.json").read_text())["tasks"]
    assert set(registration.ACTUATORS) == set(mech_envs.LADDERS)
    for task, ladder in mech_envs.LADDERS.items():
        knee = record[task]["knee"]
        if task not in registration.WEAK_BOUNDS:
            assert knee in (None, 1.0), task
            continue
        assert ladder[-1] == f"mech_envs/{task}-Weak-v0"
        bound = gym.spec(ladder[-1]).kwargs[registration.ACTUATORS[task]]
        np.testing.assert_allclose(bound, knee * record[task]["nominal"], rtol=1e-12)
        np.testing.assert_allclose(
            record[task]["nominal"],
            ladder_knee.nominal_bound(ladder[0], registration.ACTUATORS[task]),
            rtol=1e-12,
        )
        below = [r for r in record[task]["rows"] if r["fraction"] < knee]
        assert below and below[0]["success"] < ladder_knee.SOLVED  # the next cut fails the law


@pytest.mark.parametrize("env_id", RUNG_IDS, ids=lambda i: i.split("/")[1])
@pytest.mark.parametrize("split", variation.SPLITS)
def test_every_rung_runs_in_either_split(env_id, split):
    """Gymnasium's checker on the single env, and a seeded vector env row replaying it."""
    env = gym.make(env_id, split=split)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.split == split
    obs, info = env.reset(seed=5)
    envs = gym.make_vec(env_id, num_envs=2, split=split)
    vobs, vinfo = envs.reset(seed=5)
    np.testing.assert_array_equal(vobs[0], obs)
    for name, value in info.get("parameters", {}).items():
        np.testing.assert_array_equal(vinfo["parameters"][name][0], value)
    action = env.action_space.sample()
    single = env.step(action)
    vector = envs.step(np.stack([action, action]))
    np.testing.assert_array_equal(vector[0][0], single[0])
    assert vector[1][0] == single[1]


@pytest.mark.parametrize("env_id", RUNG_IDS, ids=lambda i: i.split("/")[1])
def test_the_test_split_shares_no_physics_with_training(env_id):
    """Every component of every test_widths argument of a test episode lies outside the interval
    training draws it from: checked on the boxes themselves and on 4000 draws, the boxes' extreme
    uniform numbers (0 and the largest below 1) among them."""
    train = gym.make(env_id).unwrapped
    test = gym.make(env_id, split="test").unwrapped
    widths = type(train).test_widths
    assert widths, "every built-in task declares its held-out box"
    drawn = test.randomization
    rng = np.random.default_rng(0)
    units = rng.random((4000, drawn.size))
    units[0], units[1] = 0.0, np.nextafter(1.0, 0.0)
    values = drawn.values_of(units)
    for name in widths:
        if train.randomization is not None and name in train.randomization.low:
            low, high = train.randomization.low[name], train.randomization.high[name]
        else:
            low = high = np.asarray(train.nominal_value(name), dtype=np.float64)
        assert np.all(drawn.low[name] <= low) and np.all(high <= drawn.high[name])
        v = values[name].reshape(len(units), -1)
        inside = (v >= np.ravel(low)) & (v <= np.ravel(high))
        assert not inside.any(), (name, v[inside.any(axis=1)][:3])
        assert np.all(v >= np.ravel(drawn.low[name])) and np.all(v <= np.ravel(drawn.high[name]))
        # the test box is used on both sides of the training interval
        below, above = (v < np.ravel(low)).mean(axis=0), (v > np.ravel(high)).mean(axis=0)
        assert np.all(below > 0.2) and np.all(above > 0.2), (name, below, above)


def test_a_test_episode_draws_what_the_vector_rows_draw():
    """The single env's test draws (one episode at a time) are the vector rows' (all at once)."""
    env_id = "mech_envs/IntermediateAxis-Randomized-v0"
    env = gym.make(env_id, split="test")
    envs = gym.make_vec(env_id, num_envs=4, split="test")
    _, vinfo = envs.reset(seed=11)
    for i in range(4):
        _, info = env.reset(seed=11 + i)
        for name, value in info["parameters"].items():
            np.testing.assert_array_equal(vinfo["parameters"][name][i], value)


def test_the_train_split_is_the_default_and_changes_nothing():
    a = gym.make("mech_envs/SlidingWedge-Randomized-v0")
    b = gym.make("mech_envs/SlidingWedge-Randomized-v0", split="train")
    oa, ia = a.reset(seed=3)
    ob, ib = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob)
    assert ia["parameters"] == ib["parameters"]


@pytest.mark.parametrize("bad", ["validation", "", None, 1])
def test_a_bad_split_is_refused_by_name(bad):
    with pytest.raises((ValueError, TypeError), match="split"):
        gym.make("mech_envs/HeavyTop-v0", split=bad)


def test_a_training_range_beyond_the_test_box_is_refused_for_the_test_split():
    wide = {"max_torque": (0.001, 0.02)}  # beyond IntermediateAxis' 0.005 (1 ± 0.4)
    gym.make("mech_envs/IntermediateAxis-v0", randomize=wide)  # fine for training
    with pytest.raises(ValueError, match="test box"):
        gym.make("mech_envs/IntermediateAxis-v0", randomize=wide, split="test")


def test_a_task_without_a_test_distribution_says_so():
    """A user's system declares no held-out box: its test split is refused, naming what is missing."""
    sp = pytest.importorskip("sympy")
    from mech_envs.envs.lagrangian_env import LagrangianEnv
    from mech_envs.lagrangian import LagrangianModel

    t = sp.symbols("t")
    x = sp.Function("x")(t)
    model = LagrangianModel(T=x.diff(t) ** 2 / 2, V=x**2 / 2, coordinates=[x], time=t)
    LagrangianEnv(model)
    with pytest.raises(ValueError, match="test_widths"):
        LagrangianEnv(model, split="test")


def test_scores_run_from_zero_action_to_the_reference():
    np.testing.assert_allclose(ladders.score([2.0, 10.0, 6.0], 2.0, 10.0), [0.0, 1.0, 0.5])
    np.testing.assert_allclose(ladders.score([-5.0], -10.0, -1.0), [5 / 9])
    with pytest.raises(ValueError, match="no score"):
        ladders.score([1.0], 3.0, 3.0)


def test_references_beat_zero_action_on_a_rung():
    result = ladders.references("mech_envs/IntermediateAxis-Noisy-v0", "test", episodes=6)
    zero, reference = result["zero"], result["reference"]
    assert len(zero["returns"]) == len(reference["returns"]) == 6
    assert np.mean(reference["returns"]) > np.mean(zero["returns"]) + 100
    assert sum(reference["success"]) >= 5 and sum(zero["success"]) == 0


def test_the_noisy_rung_names_every_knob_of_the_easy_challenge():
    """Its description names the easy preset's two knobs, with their values; a knob added to the
    preset later would make the description wrong, and this fail."""
    import dataclasses

    from mech_envs import challenges

    easy = challenges.PRESETS["easy"]
    quiet = dataclasses.replace(easy, observation_noise=0.0, action_noise=0.0)
    assert quiet == challenges.Challenge(), (
        "the easy preset has a knob the Noisy rung does not name"
    )
    text = mech_envs.RUNGS["Noisy"][1]
    assert f"σ {easy.observation_noise:.2%}" in text and f"σ {easy.action_noise:g}" in text
