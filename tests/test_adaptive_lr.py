"""The KL-adapted learning rate (training.adaptive_lr) on real PPO updates, and its YAML form."""

import json

import pytest
import yaml
from stable_baselines3 import PPO

import mech_envs
from training import adaptive_lr, hyperparams, train

ENV = "mech_envs/IntermediateAxis-v0"


def test_the_rule_grows_shrinks_holds_and_clamps():
    args = dict(target_kl=0.01, factor=1.5, lr_min=1e-5, lr_max=1e-2)
    assert adaptive_lr.adapt(1e-3, 0.001, **args) == pytest.approx(1.5e-3)  # below target / 2
    assert adaptive_lr.adapt(1e-3, 0.05, **args) == pytest.approx(1e-3 / 1.5)  # above 2 x target
    assert adaptive_lr.adapt(1e-3, 0.01, **args) == 1e-3  # in the band
    assert adaptive_lr.adapt(9e-3, 0.0, **args) == 1e-2
    assert adaptive_lr.adapt(1.2e-5, 1.0, **args) == 1e-5
    with pytest.raises(ValueError):
        adaptive_lr.AdaptiveKL(factor=1.0)


def ppo(learning_rate=1e-3):
    venv = mech_envs.make_sb3_vec_env(ENV, 4, seed=0)
    return PPO(
        "MlpPolicy",
        venv,
        n_steps=32,
        batch_size=64,
        n_epochs=2,
        learning_rate=learning_rate,
        seed=0,
        device="cpu",
    )


@pytest.mark.parametrize(
    "target_kl, expected_scale",
    [(1e-12, 1.5**-3), (1e12, 1.5**3)],  # every update's KL is above 2 x target / below target / 2
)
def test_each_update_scales_the_rate_the_next_update_uses(target_kl, expected_scale):
    model = ppo()
    callback = adaptive_lr.AdaptiveKL(target_kl=target_kl, factor=1.5, lr_min=1e-6, lr_max=1e-1)
    model.learn(4 * 32 * 4, callback=callback)  # 4 updates: the 2nd, 3rd and 4th adapted
    assert isinstance(model.lr_schedule, adaptive_lr.AdaptedSchedule)
    assert callback.schedule.scale == pytest.approx(expected_scale)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * expected_scale)


def test_the_bounds_hold_the_undecayed_rate_of_a_linear_schedule():
    model = ppo(hyperparams.linear_schedule(1e-3))
    callback = adaptive_lr.AdaptiveKL(target_kl=1e12, factor=1.5, lr_min=1e-5, lr_max=2e-3)
    model.learn(6 * 32 * 4, callback=callback)
    assert callback.schedule.scale == pytest.approx(2.0)  # 1.5, 2.25 -> clamped to 2e-3 / 1e-3
    progress = model._current_progress_remaining
    assert model.lr_schedule(progress) == pytest.approx(2e-3 * progress)


def test_the_yaml_callback_key_reaches_training_and_the_saved_model(tmp_path):
    entry = {
        "n_envs": 4,
        "normalize": True,
        "n_steps": 32,
        "batch_size": 64,
        "n_epochs": 2,
        "learning_rate": 1e-3,
        "callback": [{"training.adaptive_lr.AdaptiveKL": {"target_kl": 1e12, "lr_max": 1e-1}}],
    }
    conf = tmp_path / "ppo.yml"
    conf.write_text(yaml.safe_dump({ENV: entry}))
    (made,) = hyperparams.callbacks(hyperparams.load("ppo", ENV, conf))
    assert isinstance(made, adaptive_lr.AdaptiveKL) and made.target_kl == 1e12
    assert "callback" not in hyperparams.to_model_kwargs(entry)
    out = tmp_path / "run"
    train.train(ENV, "ppo", 3 * 32 * 4, conf_file=conf, out=out, progress_bar=False)
    saved = PPO.load(out / "model.zip")
    lr = saved.policy.optimizer.param_groups[0]["lr"]  # the last update's, in the optimizer's state
    assert lr == pytest.approx(1e-3 * 1.5**2)  # 3 updates, the 2nd and 3rd adapted
    assert (
        json.loads((out / "run.json").read_text())["hyperparams"]["callback"] == entry["callback"]
    )
    with pytest.raises(ValueError):
        hyperparams.callbacks({"callback": "AdaptiveKL"})
