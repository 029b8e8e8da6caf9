"""Smoke tests of the training scripts: a few hundred steps each, through the real entry points."""

import argparse
import json
import os
import signal
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
import pytest

from training import benchmark, evaluate, hyperparams, train

ENV = "mech_envs/IntermediateAxis-v0"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.slow  # three trainings and an evaluation (~15-19 s): in make test-slow
def test_ppo_trains_resumes_and_evaluates(tmp_path):
    out = tmp_path / "ppo"
    train.main(
        [
            "--env",
            ENV,
            "--algo",
            "ppo",
            "--timesteps",
            "512",
            "--n-envs",
            "2",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    for name in ("model.zip", "vecnormalize.pkl", "run.json"):
        assert (out / name).exists(), name
    train.main(
        [
            "--env",
            ENV,
            "--algo",
            "ppo",
            "--timesteps",
            "1024",
            "--n-envs",
            "2",
            "--out",
            str(out),
            "--no-progress",
            "--resume",
        ]
    )
    record = json.loads((out / "run.json").read_text())
    assert record["timesteps"] == 1024 and len(record["segments"]) == 2
    steps, returns = evaluate.learning_curve(out)
    assert len(returns) > 0 and steps[-1] <= 1024 and (out / "tb").exists()
    evaluate.main([str(out), "--episodes", "2"])
    summary = json.loads((out / "eval.json").read_text())
    assert set(summary["results"]) == {"trained", "zero", "random", "classical"}
    assert summary["results"]["classical"]["success_rate"] == 1.0
    for name in ("report.md", "learning_curve.png", "trajectories.png", "episode.gif"):
        assert (out / name).stat().st_size > 0, name
    # the same --out again: refused, unless --overwrite, which starts over (no old episodes in the curve)
    again = [
        "--env",
        ENV,
        "--algo",
        "ppo",
        "--timesteps",
        "512",
        "--n-envs",
        "2",
        "--out",
        str(out),
        "--no-progress",
    ]
    with pytest.raises(SystemExit):
        train.main(again)
    train.main([*again, "--overwrite"])
    record = json.loads((out / "run.json").read_text())
    assert (
        record["timesteps"] == 512
        and len(record["segments"]) == 1
        and not (out / "eval.json").exists()
    )
    assert evaluate.learning_curve(out)[0][-1] <= 512
    other = tmp_path / "mine"  # a folder of the user's: never deleted
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    with pytest.raises(SystemExit):
        train.main(
            [
                "--env",
                ENV,
                "--timesteps",
                "512",
                "--out",
                str(other),
                "--no-progress",
                "--overwrite",
            ]
        )
    assert (other / "notes.txt").read_text() == "keep"


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_train(tmp_path, algo):
    """The repository's entry, with updates from the 64th step (its own start after thousands)."""
    import yaml
    from stable_baselines3 import SAC, TD3

    env_id = "mech_envs/NutationDamping-v0"
    conf = tmp_path / f"{algo}.yml"
    entry = {**hyperparams.load(algo, env_id), "learning_starts": 64, "n_envs": 4}
    conf.write_text(yaml.safe_dump({env_id: entry}))
    out = tmp_path / algo
    train.main(
        ["--env", env_id, "--algo", algo, "--timesteps", "300", "--conf-file", str(conf)]
        + ["--out", str(out), "--no-progress"]
    )
    assert json.loads((out / "run.json").read_text())["timesteps"] == 300
    model = {"sac": SAC, "td3": TD3}[algo].load(out / "model.zip", device="cpu")
    assert model._n_updates > 0
    if algo == "td3":  # the entry's Gaussian exploration noise reached the model
        assert model.action_noise is not None


def test_evaluate_takes_several_baselines_and_refuses_a_missing_run(tmp_path, capsys):
    evaluate.main(
        [
            "--baseline",
            "classical",
            "zero",
            "--env",
            "mech_envs/NutationDamping-v0",
            "--episodes",
            "1",
            "--no-video",
            "--out",
            str(tmp_path),
        ]
    )
    assert set(json.loads((tmp_path / "eval.json").read_text())["results"]) == {"classical", "zero"}
    assert f"wrote {tmp_path}/report.md" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        evaluate.main([str(tmp_path / "missing")])
    evaluate.main(
        [
            "--baseline",
            "random",
            "--env",
            "mech_envs/NutationDamping-v0",
            "--episodes",
            "1",
            "--out",
            str(tmp_path / "random"),
        ]
    )
    assert (
        tmp_path / "random" / "episode.gif"
    ).stat().st_size > 0  # a lone baseline is pictured too


def test_env_kwargs_reach_the_env(tmp_path):
    assert train.parse_env_kwargs(
        ["max_torque=0.01", "inertia=(0.5, 0.3, 0.25)", "render_mode=rgb_array"]
    ) == {"max_torque": 0.01, "inertia": (0.5, 0.3, 0.25), "render_mode": "rgb_array"}
    out = tmp_path / "kw"
    train.main(
        [
            "--env",
            ENV,
            "--timesteps",
            "256",
            "--n-envs",
            "1",
            "--out",
            str(out),
            "--no-progress",
            "--env-kwargs",
            "max_torque=0.02",
        ]
    )
    assert json.loads((out / "run.json").read_text())["env_kwargs"] == {"max_torque": 0.02}
    with pytest.raises(ValueError, match="key=value"):
        train.parse_env_kwargs(["max_torque"])


def test_sigint_saves_the_model(tmp_path):
    out = tmp_path / "interrupted"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "training.train",
            "--env",
            ENV,
            "--timesteps",
            "1000000",
            "--n-envs",
            "2",
            "--out",
            str(out),
            "--no-progress",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        # unbuffered, and a SIGABRT dumps every thread's stack (below: a run that outlives its SIGINT)
        env={**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONFAULTHANDLER": "1"},
    )

    def episodes_done():  # the Monitor CSV: a JSON header line, the column names, then one line per episode
        return sum(
            len(p.read_text().splitlines()) - 2 for p in (out / "monitor").glob("segment0/*.csv")
        )

    deadline = time.time() + 180  # interrupt once training is under way, however loaded the machine
    while episodes_done() < 1 and time.time() < deadline:
        time.sleep(0.5)
    interrupted_after = time.time() - deadline + 180
    proc.send_signal(signal.SIGINT)
    try:
        output, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # seen once in a loaded suite run: say where it was
        proc.send_signal(signal.SIGABRT)
        output, _ = proc.communicate()
        pytest.fail(
            f"the run went on for 120 s after a SIGINT sent {interrupted_after:.1f} s after its "
            f"start; its output and stacks:\n{output[-6000:]}"
        )
    assert proc.returncode == 0, output
    record = json.loads((out / "run.json").read_text())
    assert record["segments"][-1]["interrupted"] and 0 < record["timesteps"] < 1_000_000
    assert (out / "model.zip").exists() and "--resume" in output


def test_policy_kwargs_are_parsed_not_evaluated():
    import torch.nn as nn

    assert hyperparams.parse_policy_kwargs("dict(net_arch=[64, 64], activation_fn=nn.Tanh)") == {
        "net_arch": [64, 64],
        "activation_fn": nn.Tanh,
    }
    with pytest.raises(ValueError):
        hyperparams.parse_policy_kwargs("__import__('os').system('true')")
    schedule = hyperparams.to_model_kwargs({"learning_rate": "lin_1e-3"})["learning_rate"]
    assert schedule(1.0) == pytest.approx(1e-3) and schedule(0.5) == pytest.approx(5e-4)


def test_off_policy_noise_is_read_in_rl_zoo3s_keys():
    from stable_baselines3.common.noise import NormalActionNoise

    entry = {"noise_type": "normal", "noise_std": 0.2, "learning_rate": 1e-3}
    noise = hyperparams.action_noise(entry, 3)
    assert isinstance(noise, NormalActionNoise) and noise().shape == (3,)
    assert "noise_type" not in hyperparams.to_model_kwargs(entry)
    assert hyperparams.action_noise({}, 3) is None
    with pytest.raises(ValueError, match="noise_type"):
        hyperparams.action_noise({"noise_type": "pink"}, 3)
    with pytest.raises(ValueError, match="noise_std"):
        hyperparams.action_noise({"noise_type": "normal", "noise_std": 0}, 3)


def test_every_registered_id_has_hyperparameters():
    import mech_envs

    for env_id in mech_envs.ENV_IDS:
        for algo in hyperparams.ALGOS:  # each has its file
            assert (hyperparams.HYPERPARAMS_DIR / f"{algo}.yml").exists()
            assert hyperparams.load(algo, env_id)["policy"] == "MlpPolicy"


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_every_task_has_its_own_off_policy_entry(algo):
    """The tuned entries (issue 25): each task's -v0 is keyed in the file, not left to ``default``."""
    import yaml

    import mech_envs

    table = yaml.safe_load((hyperparams.HYPERPARAMS_DIR / f"{algo}.yml").read_text())
    missing = [ids[0] for ids in mech_envs.LADDERS.values() if ids[0] not in table]
    assert not missing
    for ids in mech_envs.LADDERS.values():
        entry = table[ids[0]]
        assert entry["policy"] == "MlpPolicy" and entry["n_timesteps"] > 0
        hyperparams.to_model_kwargs(entry)  # its schedules and policy_kwargs parse


@pytest.mark.slow  # a local Ray and two trainings: ~13-21 s, in make test-slow
def test_benchmark_dispatches_through_a_local_ray(tmp_path):
    results_md = tmp_path / "RESULTS.md"
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{benchmark.README_START}\nold\n{benchmark.README_END}\nrest\n")
    benchmark.main(
        [
            "--envs",
            ENV,
            "--seeds",
            "0",
            "1",
            "--timesteps",
            "256",
            "--n-envs",
            "1",
            "--episodes",
            "1",
            "--num-cpus",
            "2",
            "--out",
            str(tmp_path / "bench"),
            "--results",
            str(results_md),
            "--record",
            str(tmp_path / "record.json"),
        ]
    )
    text = results_md.read_text()
    assert "mech_envs/IntermediateAxis-v0 | PPO | 256 | 2 |" in text
    # the wall-to-solve column: 256 steps are far from the classical controller's 100 %
    assert "| wall to solve per seed (s) |" in text and "| not solved, not solved |" in text
    rows = json.loads((tmp_path / "bench" / "results.json").read_text())
    assert [r["seed"] for r in rows] == [0, 1] and all(r["solve_target"] == 1.0 for r in rows)
    assert all(set(r["results"]) == {"trained", "zero", "random", "classical"} for r in rows)
    assert json.loads((tmp_path / "record.json").read_text()) == rows  # the repository's record
    benchmark.update_readme(readme, text)
    assert (
        "old" not in readme.read_text()
        and "| PPO | 256 |" in readme.read_text()
        and readme.read_text().endswith("rest\n")
    )


def zoo_trains_and_saves(module: str, folder, *options: str) -> None:
    """``python -m <module>`` (rl-zoo3's train, or ours over it) trains 512 PPO steps of ``ENV`` from
    our YAML into ``folder`` and saves the model."""
    cmd = [sys.executable, "-m", module, *options, "--env", ENV, "--algo", "ppo"]
    cmd += ["--conf-file", os.path.join(ROOT, "training", "hyperparams", "ppo.yml")]
    cmd += ["-n", "512", "-f", str(folder), "--seed", "0"]
    result = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert list(folder.glob("ppo/mech_envs-IntermediateAxis-v0_1/*.zip"))


def test_rl_zoo3_trains_on_our_envs_with_our_yaml(tmp_path):
    pytest.importorskip("rl_zoo3")
    zoo_trains_and_saves("rl_zoo3.train", tmp_path, "--gym-packages", "mech_envs")


@pytest.mark.slow  # a local Ray and optuna's trials: ~20-35 s, in make test-slow
def test_optuna_sweep_dispatches_trials_through_a_local_ray(tmp_path):
    from training import sweep

    sweep.main(
        [
            "--env",
            ENV,
            "--algo",
            "ppo",
            "--trials",
            "2",
            "--parallel",
            "2",
            "--timesteps",
            "256",
            "--episodes",
            "1",
            "--num-cpus",
            "2",
            "--enqueue",
            '{"n_steps": 128}',
            "--out",
            str(tmp_path),
        ]
    )
    trials = json.loads((tmp_path / "IntermediateAxis-v0_ppo_trials.json").read_text())
    assert len(trials) == 2 and all("learning_rate" in t["params"] for t in trials)
    assert trials[0]["params"]["n_steps"] == 128  # the enqueued trial ran first
    assert all(0 <= t["success_rate"] <= 1 and t["wall_s"] > 0 for t in trials)
    best = hyperparams.load("ppo", ENV, tmp_path / "IntermediateAxis-v0_ppo.yml")
    assert best["n_steps"] in (64, 128, 256, 512) and best["policy"] == "MlpPolicy"


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_the_off_policy_search_space_is_written_as_entries_train_reads(algo):
    import optuna

    from training import sweep

    trial = optuna.trial.FixedTrial(
        {"learning_rate": 1e-3, "batch_size": 256, "gamma": 0.99, "tau": 0.01}
        | {"gradient_steps": 4, "net_arch": "small", "noise_std": 0.2}
    )
    entry = hyperparams.load(algo, ENV) | sweep.sample(trial, algo)
    assert entry["gradient_steps"] == 4 and ("noise_std" in entry) == (algo == "td3")
    kwargs = hyperparams.parse_policy_kwargs(entry["policy_kwargs"])
    assert kwargs == {"net_arch": [64, 64]}


def test_sweep_enqueue_takes_only_a_json_object():
    from training import sweep

    assert sweep.json_object('{"gamma": 0.98}') == {"gamma": 0.98}
    for bad in ("gamma=0.98", "[0.98]"):
        with pytest.raises(argparse.ArgumentTypeError):
            sweep.json_object(bad)


@pytest.mark.slow  # make demo's whole job (~16-19 s): in make test-slow
def test_demo_writes_its_report_and_pictures(tmp_path):
    from training import demo

    demo.main(
        ["--timesteps", "0", "--episodes", "1", "--out", str(tmp_path)]
    )  # baselines only: training is tested above
    for name in (
        "report.md",
        "eval.json",
        "spin.png",
        "tumble.gif",
        "trajectories.png",
        "summary.json",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (
        summary["results"]["classical"]["success_rate"] == 1.0
        and summary["results"]["zero"]["success_rate"] == 0.0
    )


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--env", "IntermediateAxis-v0"], "did you mean 'mech_envs/IntermediateAxis-v0'?"),
        (["--env", ENV, "--env-kwargs", "torque=0.01"], "unexpected keyword argument 'torque'"),
        (["--env", ENV, "--env-kwargs", "max_torque=-1"], "max_torque must be"),
    ],
)
def test_a_bad_env_or_env_kwargs_is_one_line_and_creates_nothing(tmp_path, capsys, argv, expected):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        train.main([*argv, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and expected in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    with pytest.raises(SystemExit) as exit_:  # the same for the baselines of training.evaluate
        evaluate.main(["--baseline", "zero", *argv, "--out", str(tmp_path / "eval")])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and expected in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "eval").exists()


def test_the_progress_bar_counts_the_steps_that_really_run(tmp_path, monkeypatch):
    from stable_baselines3.common import callbacks

    bars = []

    class Bar:  # records what SB3's progress bar is told: its total and every update
        def __init__(self, total):
            self.total, self.n = total, 0
            bars.append(self)

        def update(self, n):
            self.n += n

        def refresh(self):
            pass

        def close(self):
            pass

    monkeypatch.setattr(callbacks, "tqdm", Bar)
    monkeypatch.setattr("sys.stdout.isatty", lambda: True)  # the bar is a terminal's, not a log's
    record = train.train(ENV, timesteps=500, n_envs=2, out=tmp_path / "run", progress_bar=True)
    rollout = 2 * hyperparams.load("ppo", ENV)["n_steps"]
    planned = -(-500 // rollout) * rollout  # whole rollouts: 500 asked, more run
    assert planned != 500 and record["timesteps"] == planned
    assert len(bars) == 1 and bars[0].total == planned == bars[0].n


def test_native_vec_env_by_default_dummy_on_request(tmp_path):
    import numpy as np

    native = train.make_vec_env(ENV, 3, 7, {}, "native")
    dummy = train.make_vec_env(ENV, 3, 7, {}, "dummy")
    np.testing.assert_array_equal(native.reset(), dummy.reset())  # the same seeded episodes
    assert type(native).__name__ == "MechSB3VecEnv" and type(dummy).__name__ == "DummyVecEnv"
    args = ["--env", ENV, "--timesteps", "64", "--n-envs", "2", "--no-progress"]
    train.main([*args, "--out", str(tmp_path / "native")])
    train.main([*args, "--out", str(tmp_path / "dummy"), "--vec-env", "dummy"])
    assert json.loads((tmp_path / "native" / "run.json").read_text())["vec_env"] == "native"
    assert json.loads((tmp_path / "dummy" / "run.json").read_text())["vec_env"] == "dummy"


def test_batched_evaluation_replays_the_single_env_episodes():
    import gymnasium as gym

    from mech_envs.controllers import classical_controller
    from training import solve

    env = gym.make("mech_envs/SlidingWedge-v0")
    controller = classical_controller(env)
    single = evaluate.evaluate_policy(
        "mech_envs/SlidingWedge-v0", lambda obs: controller.predict(obs)[0], 4
    )
    batched = solve.play_batch(
        "mech_envs/SlidingWedge-v0",
        lambda obs: controller.predict(obs)[0],
        4,
        seed=evaluate.EVAL_SEED,
    )
    assert batched["success_rate"] == single["success_rate"] == 1.0
    assert batched["return_mean"] == pytest.approx(single["return_mean"], rel=1e-5)
    zero = solve.play_batch(ENV, lambda obs: np.zeros((len(obs), 3), np.float32), 3)
    assert zero["success_rate"] == 0.0  # no torque: the spin tumbles, no episode succeeds


def test_solve_clock_records_and_stops_at_the_first_solving_evaluation(tmp_path):
    from stable_baselines3 import PPO

    from training import solve

    venv = train.make_env(ENV, 2, 0, {}, None)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0)
    clock = solve.SolveClock(ENV, every=64, episodes=2, target=0.0, stop=True)
    model.learn(10_000, callback=clock)
    assert clock.solved == clock.history[0] and clock.solved["steps"] == 64
    assert model.num_timesteps < 10_000  # stopped there
    # through training.train: the classical controller's rate as the target, a history of
    # evaluations every 256 steps, their own time kept out of the training wall
    conf = tmp_path / "ppo.yml"  # rollouts of 2 envs x 64 steps: boundaries every 128 steps
    conf.write_text(
        f"{ENV}:\n  policy: MlpPolicy\n  normalize: true\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 1\n"
    )
    record = train.train(
        ENV,
        timesteps=1024,
        n_envs=2,
        out=tmp_path / "run",
        progress_bar=False,
        conf_file=conf,
        solve_every=256,
        keep_best=True,
    )
    s = record["solve"]
    assert s["target_success_rate"] == 1.0 and s["seeds"] == [
        solve.SOLVE_SEED,
        solve.SOLVE_SEED + 19,
    ]
    assert [h["steps"] for h in s["history"]] == [256, 512, 768, 1024] and s["solved"] is None
    walls = [h["wall_s"] for h in s["history"]]
    assert walls == sorted(walls) and walls[-1] <= record["wall_s"] + 0.1
    # keep_best: the best evaluation's model, a run of its own that training.evaluate takes
    key = max((h["success_rate"], h["return_mean"]) for h in s["history"])
    assert (s["best"]["success_rate"], s["best"]["return_mean"]) == key
    best = json.loads((tmp_path / "run" / "best" / "run.json").read_text())
    assert best["timesteps"] == s["best"]["steps"]
    summary = evaluate.evaluate_run(tmp_path / "run" / "best", None, 2, baselines=(), video=False)
    assert summary["run"]["timesteps"] == s["best"]["steps"]


def test_rl_zoo3_gets_the_native_vec_env_through_training_zoo(tmp_path):
    pytest.importorskip("rl_zoo3")
    import gymnasium as gym
    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env

    from training import zoo

    # what rl-zoo3 does (its make_vec_env with a vec_env_cls), given ours
    venv = make_vec_env(lambda: gym.make(ENV), n_envs=4, seed=3, vec_env_cls=zoo.native_vec_env)
    reference = make_vec_env(lambda: gym.make(ENV), n_envs=4, seed=3)
    assert type(venv.venv).__name__ == "MechSB3VecEnv"
    np.testing.assert_array_equal(venv.reset(), reference.reset())
    zoo_trains_and_saves("training.zoo", tmp_path)


def test_training_throughput_benchmark_runs():
    sys.path.insert(0, ROOT)
    from benchmarks import training_throughput

    assert training_throughput.main(["--rounds", "1", "--steps", "2048"]) == 0


def test_delta_v_in_km_s_where_a_task_thrusts():
    """``evaluate`` reports a thrusting task's Δv in km/s (the env's ``info['delta_v']`` times its
    velocity unit), a dash in the table for the others."""
    from mech_envs.envs.gravitation_common import AU_PER_YEAR_KM_S
    from training.benchmark import figure_cell
    from training.evaluate import evaluate_policy, run_episode

    env = gym.make("mech_envs/KeplerTransfer-v0")
    episode = run_episode(env, lambda obs: np.array([1.0, 0.0, 0.0]), seed=0)
    assert episode["delta_v_km_s"] == pytest.approx(
        episode["final_info"]["delta_v"] * AU_PER_YEAR_KM_S, rel=1e-12
    )
    assert episode["delta_v_km_s"] > 0
    zero = evaluate_policy("mech_envs/IntermediateAxis-v0", lambda obs: np.zeros(3), episodes=1)
    assert zero["delta_v_km_s"] is None
    row = {"results": {"trained": zero, "classical": zero}}
    assert figure_cell([row]) == "–"
    row = {"results": {"trained": {"delta_v_km_s": 1.25}, "classical": {"delta_v_km_s": 1.5}}}
    assert figure_cell([row]) == "1.250 / 1.500 km/s"


def test_final_mass_in_kg_where_a_task_flies_the_craft_mass():
    """KeplerRendezvous' figure is its final mass (``info['mass_kg']`` at the episode's end), not
    its Δv; a task without a mass has none."""
    from training.benchmark import figure_cell
    from training.evaluate import run_episode

    env = gym.make("mech_envs/KeplerRendezvous-v0")
    episode = run_episode(env, lambda obs: np.ones(env.action_space.shape), seed=0)
    assert episode["final_mass_kg"] == episode["final_info"]["mass_kg"]
    assert 0 < episode["final_mass_kg"] < 1000.0  # thrust burnt mass
    plain = run_episode(gym.make("mech_envs/IntermediateAxis-v0"), lambda obs: np.zeros(3), seed=0)
    assert plain["final_mass_kg"] is None
    row = {
        "results": {
            "trained": {"final_mass_kg": 480.31, "delta_v_km_s": 9.0},
            "classical": {"final_mass_kg": 603.4},
        }
    }
    assert figure_cell([row]) == "480.3 / 603.4 kg"


def test_trajectory_plots_name_the_observation_and_a_best_run_has_its_parents_curve(tmp_path):
    labels = evaluate.observation_labels(gym.make("mech_envs/ThreeBodyTransfer-v0"), 8)
    assert labels[:3] == ["position[0]", "position[1]", "position[2]"]
    assert labels[6:] == ["jacobi_constant", "moon_energy"]
    assert evaluate.observation_labels(gym.make("CartPole-v1"), 4) == [
        f"obs[{i}]" for i in range(4)
    ]
    parent = tmp_path / "run"
    (parent / "monitor" / "segment0").mkdir(parents=True)
    (parent / "monitor" / "segment0" / "vec.monitor.csv").write_text(
        '#{"t_start": 0}\nr,l,t\n1.5,10,0.1\n2.5,20,0.2\n'
    )
    (parent / "best").mkdir()
    (parent / "best" / "run.json").write_text(json.dumps({"best_of": str(parent)}))
    steps, returns = evaluate.learning_curve(parent / "best")
    assert steps.tolist() == [10, 30] and returns.tolist() == [1.5, 2.5]


def test_results_table_has_a_row_per_env_and_algorithm():
    def row(algo, seed, ret):
        stats = {"return_mean": ret, "success_rate": 1.0}
        policies = ("trained", "classical", "zero", "random")
        return {
            "env": ENV,
            "algo": algo,
            "seed": seed,
            "timesteps": 1000,
            "wall_s": 1.0,
            "commit": "abc",
            "results": {policy: dict(stats) for policy in policies},
        }

    rows = [row("ppo", 0, 1.0), row("sac", 0, 5.0), row("ppo", 1, 3.0)]
    lines = benchmark.table(rows).splitlines()[2:]
    assert [line.split(" | ")[1] for line in lines] == ["PPO", "SAC"]
    assert "2.00 ± 1.00" in lines[0] and "5.00 ± 0.00" in lines[1]
