"""training.imitation: DAgger toward the classical controller before PPO's first rollout."""

import json

import numpy as np
import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

import mech_envs
from mech_envs.controllers import classical_controller
from training import train
from training.imitation import ImitateReference

ENV = "mech_envs/IntermediateAxis-v0"
N_ENVS, ROUNDS, STEPS, VALUE_STEPS = 8, 2, 150, 200


def model_and_env(seed=0):
    venv = VecNormalize(VecMonitor(mech_envs.make_sb3_vec_env(ENV, N_ENVS, seed=seed)))
    return PPO("MlpPolicy", venv, n_steps=32, batch_size=128, n_epochs=1, seed=seed), venv


def imitation_error(model, venv, seed=123):
    """Mean squared gap between the policy's mean action and the controller's, on fresh states."""
    fresh = mech_envs.make_sb3_vec_env(ENV, 64, seed=seed)
    controller = classical_controller(fresh)
    raw = fresh.reset()
    gaps = []
    for _ in range(50):
        expert = controller.predict(raw)[0]
        mean = model.predict(venv.normalize_obs(raw), deterministic=True)[0]
        gaps.append(np.mean((np.clip(mean, -1, 1) - expert) ** 2))
        raw = fresh.step(expert.astype(np.float32))[0]
    return float(np.mean(gaps))


def test_dagger_fits_the_controller_and_counts_its_steps():
    model, venv = model_and_env()
    untrained = imitation_error(model, venv)
    callback = ImitateReference(
        rounds=ROUNDS, steps=STEPS, epochs=20, value_steps=VALUE_STEPS, batch_size=512
    )
    imitation_steps = ((ROUNDS + 1) * STEPS + VALUE_STEPS) * N_ENVS  # round 0: the controller
    model.learn(imitation_steps + 32 * N_ENVS, callback=callback)
    imitated = imitation_error(model, venv)
    assert imitated < 0.2 * untrained, (untrained, imitated)
    record = callback.record
    assert record["steps"] == imitation_steps
    # the budget includes the imitation's steps: PPO ran one rollout on top of them
    assert model.num_timesteps == record["steps"] + 32 * N_ENVS
    assert len(record["policy_mse_per_fit"]) == ROUNDS == len(record["success_per_round"]) - 1
    assert 1 <= record["kept_round"] <= ROUNDS
    # set after the fit (one PPO update since has moved it a little)
    assert np.allclose(model.policy.log_std.detach().numpy(), callback.log_std, atol=0.02)


def test_a_resumed_run_is_not_imitated_again():
    model, _ = model_and_env()
    first = ImitateReference(rounds=1, steps=20, epochs=1, value_steps=10)
    model.learn(50 * N_ENVS + 32 * N_ENVS, callback=first)
    steps = model.num_timesteps
    again = ImitateReference(rounds=1, steps=20, epochs=1, value_steps=10)
    model.learn(32 * N_ENVS, callback=again, reset_num_timesteps=False)
    assert again.record == {} and model.num_timesteps == steps + 32 * N_ENVS


def test_an_entry_callback_runs_on_the_solve_clock(tmp_path):
    """training.train builds the entry's callback (rl-zoo3's key); its time is on the solve clock."""
    conf = tmp_path / "ppo.yml"
    entry = {
        "n_envs": N_ENVS,
        "policy": "MlpPolicy",
        "normalize": True,
        "n_steps": 32,
        "batch_size": 128,
        "n_epochs": 1,
        "callback": [
            {
                "training.imitation.ImitateReference": {
                    "rounds": 1,
                    "steps": 64,
                    "epochs": 2,
                    "value_steps": 64,
                }
            }
        ],
    }
    conf.write_text(yaml.safe_dump({ENV: entry}))
    out = tmp_path / "run"
    record = train.train(
        ENV,
        timesteps=(2 * 64 + 64) * N_ENVS + 32 * N_ENVS,  # whole rollouts
        out=out,
        conf_file=conf,
        progress_bar=False,
        solve_every=32 * N_ENVS,
        solve_episodes=4,
    )
    assert record["timesteps"] == (2 * 64 + 64) * N_ENVS + 32 * N_ENVS
    saved = json.loads((out / "run.json").read_text())
    first, last = saved["solve"]["history"][0], saved["solve"]["history"][-1]
    # the first evaluation sees the imitated policy, the imitation's wall time on its clock
    assert first["steps"] == (2 * 64 + 64) * N_ENVS and first["wall_s"] > 0
    assert last["steps"] == record["timesteps"] and last["wall_s"] > first["wall_s"]


def test_behaviour_cloning_fits_the_controllers_episodes_alone(monkeypatch):
    """aggregate=False: every fit sees the labels of round 0 (the controller's flight) only;
    DAgger's (the default) sees every round's so far."""
    for aggregate, expected in ((False, [20, 20, 20]), (True, [20, 40, 60])):
        model, _ = model_and_env()
        sizes = []

        def fit(self, obs, labels, sizes=sizes):
            sizes.append(len(obs) // N_ENVS)
            return 0.0

        monkeypatch.setattr(ImitateReference, "_fit_policy", fit)
        callback = ImitateReference(rounds=3, steps=20, value_steps=10, aggregate=aggregate)
        model.learn(100 * N_ENVS, callback=callback)
        assert sizes == expected
