"""The challenges (mech_envs/challenges.py): every preset on every id replays the single env in the
vector envs bit for bit, "none" is the v0 task, and each knob does what its name says."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mech_envs
from mech_envs import challenges, fast
from mech_envs.sb3 import make_sb3_vec_env

IDS = mech_envs.ENV_IDS
PRESETS = ("easy", "medium", "hard")


def _actions(space, count, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (count,) + space.shape)


def _single_rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated))
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("env_id", IDS)
def test_vector_rows_replay_the_single_env(env_id, preset):
    """Sub-env i of make_vec(...).reset(seed=s) is gym.make(...).reset(seed=s + i), step for step,
    through the autoresets, with the challenge's noise, delays, failures, pushes and drift on."""
    n, steps, limit = 3, 30, 12
    envs = gym.make_vec(env_id, num_envs=n, challenge=preset, max_episode_steps=limit)
    single = gym.make(env_id, challenge=preset, max_episode_steps=limit)
    actions = _actions(single.action_space, steps)
    obs, _ = envs.reset(seed=7)
    vector = [obs]
    for t in range(steps):
        obs, *_ = envs.step(np.repeat(actions[t][None], n, axis=0))
        vector.append(obs)
    for i in range(n):
        o, _ = single.reset(seed=7 + i)
        np.testing.assert_array_equal(o, vector[0][i])
        t = 0
        while t < steps:
            o, _, terminated, truncated, _ = single.step(actions[t])
            t += 1
            np.testing.assert_array_equal(o, vector[t][i], err_msg=f"row {i} step {t}")
            if (terminated or truncated) and t < steps:
                o, _ = single.reset()  # the vector env's next step is this row's reset
                t += 1
                np.testing.assert_array_equal(o, vector[t][i], err_msg=f"row {i} reset {t}")


@pytest.mark.parametrize("env_id", IDS)
def test_none_is_the_v0_task(env_id):
    plain, none = gym.make(env_id), gym.make(env_id, challenge="none")
    actions = _actions(plain.action_space, 20)
    for a, b in zip(_single_rollout(plain, 3, actions), _single_rollout(none, 3, actions)):
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:] == b[1:]
    assert none.unwrapped.randomization is None


@pytest.mark.parametrize("env_id", IDS)
def test_hard_passes_the_env_checker(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id, challenge="hard").unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ["mech_envs/IntermediateAxis-v0", "mech_envs/HeavyTop-v0"])
def test_compiled_equals_reference_under_the_hard_challenge(env_id, monkeypatch):
    actions = _actions(gym.make(env_id).action_space, 25)
    compiled = _single_rollout(gym.make(env_id, challenge="hard"), 5, actions)
    monkeypatch.setattr(fast, "ENABLED", False)
    reference = _single_rollout(gym.make(env_id, challenge="hard"), 5, actions)
    assert len(compiled) == len(reference)
    for a, b in zip(compiled, reference):
        np.testing.assert_allclose(a[0], b[0], rtol=1e-6, atol=1e-6)  # float32 observations
        np.testing.assert_allclose(a[1], b[1], rtol=1e-12, atol=1e-12)
        assert a[2:] == b[2:]


def _states(env_id, seed, actions, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    states, infos = [env.unwrapped.state], []
    for a in actions:
        _, _, terminated, truncated, info = env.step(a)
        states.append(env.unwrapped.state)
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(states), infos


WEDGE = "mech_envs/SlidingWedge-v0"
AXIS = "mech_envs/IntermediateAxis-v0"


def test_action_delay_shifts_the_actions():
    """With a delay of k the actuator applies the action of k steps before (zeros first)."""
    k = 2
    actions = _actions(gym.make(AXIS).action_space, 12, seed=1) * 0.5
    delayed, _ = _states(AXIS, 0, actions, challenge={"action_delay": k})
    shifted = np.concatenate([np.zeros((k,) + actions.shape[1:]), actions[:-k]])
    expected, _ = _states(AXIS, 0, shifted)
    np.testing.assert_array_equal(delayed, expected)


def test_a_failing_actuator_delivers_nothing():
    actions = _actions(gym.make(AXIS).action_space, 10, seed=2)
    failed, infos = _states(
        AXIS, 0, actions, challenge={"actuator_failure": 1.0, "failure_steps": (50, 50)}
    )
    free, _ = _states(AXIS, 0, np.zeros_like(actions))
    np.testing.assert_array_equal(failed, free)
    assert all(info["reward_action"] == 0.0 for info in infos)  # the cost of what was delivered


def test_failures_last_the_drawn_number_of_steps():
    env = gym.make(AXIS, challenge={"actuator_failure": 1.0, "failure_steps": (3, 3)}).unwrapped
    env.reset(seed=0)
    channel = env._channel
    delivered, left = [], []
    for _ in range(8):
        out, _ = channel.act(np.ones((1, 3)))
        delivered.append(bool(np.any(out != 0.0)))
        left.append(int(channel.failing[0]))
        channel.advance()
    assert not any(delivered)  # certain to fail: a new failure as soon as one ends
    assert left == [2, 1, 0] * 2 + [2, 1]  # each of 3 steps, this one included


def test_the_push_moves_the_body_and_costs_the_agent_nothing():
    actions = np.zeros((10, 3))
    pushed, infos = _states(AXIS, 0, actions, challenge={"disturbance": 0.5})
    free, free_infos = _states(AXIS, 0, actions)
    assert not np.allclose(pushed[1:, 4:], free[1:, 4:])  # the angular velocity follows the push
    assert all(info["reward_action"] == 0.0 for info in infos)  # no commanded torque, no cost


def test_dropped_and_stuck_readings():
    env = gym.make(WEDGE, challenge={"dropped_observations": 1.0})
    obs, info = env.reset(seed=0)
    obs, *_, info = env.step(env.action_space.sample())
    assert np.all(obs == 0.0) and np.any(info["true_observation"] != 0.0)
    env = gym.make(WEDGE, challenge={"stuck_observations": 1.0})
    first, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_, info = env.step(np.array([0.3]))
        np.testing.assert_array_equal(obs, first)
    assert np.any(info["true_observation"] != first)


def test_observation_noise_has_its_scale():
    """(seen − true) / scale has the knob's standard deviation (a normal truncated at 3.67 σ)."""
    sigma = 0.05
    envs = gym.make_vec(AXIS, num_envs=512, challenge={"observation_noise": sigma})
    envs.reset(seed=0)
    errors = []
    for _ in range(10):
        obs, *_, info = envs.step(np.zeros(envs.action_space.shape))
        errors.append((obs - info["true_observation"]) / 2.0)  # the space's bound is the scale
    errors = np.concatenate(errors).ravel()
    assert abs(errors.std() / sigma - 1.0) < 0.03 and abs(errors.mean()) < 0.005
    assert np.abs(errors).max() <= 3.7 * sigma


def test_parameter_drift_walks_the_randomised_slots():
    env = gym.make(
        AXIS, randomize={"max_torque": (0.004, 0.006)}, challenge={"parameter_drift": 0.05}
    ).unwrapped
    env.reset(seed=0)
    slot = env.layout.record.max_torque
    start = env._compiled.parameters[slot, 0]
    seen = []
    for _ in range(20):
        env.step(np.zeros(3))
        seen.append(env._compiled.parameters[slot, 0])
    assert len(set(seen)) == 20 and all(v > 0 for v in seen) and seen[-1] != start
    env.reset(seed=1)
    assert env._compiled.parameters[slot, 0] == env.max_torque  # a new episode starts anew


def test_true_observation_only_when_observations_are_corrupted():
    env = gym.make(AXIS, challenge={"action_noise": 0.1})
    _, info = env.reset(seed=0)
    assert "true_observation" not in info
    _, info = gym.make(AXIS, challenge="easy").reset(seed=0)
    assert info["true_observation"].dtype == np.float32


def test_sb3_adapter_reports_the_true_observation():
    venv = make_sb3_vec_env(AXIS, n_envs=2, seed=0, challenge="hard")
    venv.reset()
    obs, _, _, infos = venv.step(np.zeros((2, 3)))
    assert all("true_observation" in info for info in infos)
    assert not np.array_equal(obs[0], infos[0]["true_observation"])


@pytest.mark.parametrize(
    "challenge, error",
    [
        ("brutal", ValueError),
        ({"no_such_knob": 1.0}, ValueError),
        ({"observation_noise": -0.1}, ValueError),
        ({"dropped_observations": 1.5}, ValueError),
        ({"action_delay": 2.5}, (TypeError, ValueError)),
        ({"failure_steps": (10, 5)}, ValueError),
        ({"preset": "extreme"}, ValueError),
        (3, TypeError),
    ],
)
def test_bad_challenges_are_refused(challenge, error):
    with pytest.raises(error, match="challenge"):
        gym.make(AXIS, challenge=challenge)


def test_presets_grow_harder():
    """Each knob of a harder preset is at least the easier one's."""
    names = [f for f in challenges.Challenge.__dataclass_fields__ if f not in ("failure_steps",)]
    for easier, harder in zip(PRESETS, PRESETS[1:]):
        a, b = challenges.PRESETS[easier], challenges.PRESETS[harder]
        assert all(getattr(b, n) >= getattr(a, n) for n in names if n != "disturbance_steps")


def test_a_variant_is_a_registry_row(monkeypatch):
    """An id with keyword arguments (registration.py's third column) is the task with them, in
    gym.make, gym.make_vec and the SB3 adapter alike."""
    from mech_envs import registration

    entry = "mech_envs.envs.intermediate_axis:IntermediateAxisEnv"
    row = {"test/IntermediateAxis-hard-v0": (entry, 50, {"challenge": "hard", "max_torque": 0.004})}
    monkeypatch.setattr(registration, "_ENVS", row)
    registration.register_envs()
    try:
        single = gym.make("test/IntermediateAxis-hard-v0").unwrapped
        vector = gym.make_vec("test/IntermediateAxis-hard-v0", num_envs=2).unwrapped.task
        sb3 = make_sb3_vec_env("test/IntermediateAxis-hard-v0", n_envs=2).task
        for env in (single, vector, sb3):
            assert env.challenge_name == "hard" and env.nominal["max_torque"] == 0.004
        assert gym.spec("test/IntermediateAxis-hard-v0").max_episode_steps == 50
    finally:
        gym.registry.pop("test/IntermediateAxis-hard-v0")


def test_arguments_that_change_the_layout_choose_the_class_given_by_position_too(monkeypatch):
    from mech_envs.envs.heavy_top import AsymmetricHeavyTopEnv, HeavyTopEnv

    monkeypatch.setattr(fast, "ENABLED", False)  # the class is the point, not its kernels

    asymmetric = (5.0e-5, 6.0e-5, 3.0e-5)
    assert type(HeavyTopEnv(asymmetric)) is AsymmetricHeavyTopEnv
    assert type(HeavyTopEnv(inertia=asymmetric)) is AsymmetricHeavyTopEnv
    assert type(HeavyTopEnv()) is HeavyTopEnv
    assert (
        "angular_momentum_z"
        in gym.make("mech_envs/HeavyTop-v0", inertia=asymmetric).reset(seed=0)[1]
    )
