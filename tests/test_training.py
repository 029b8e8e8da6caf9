"""Smoke tests of the training scripts: a few hundred steps each, through the real entry points."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from training import benchmark, evaluate, hyperparams, train

ENV = "mech_envs/IntermediateAxis-v0"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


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
    out = tmp_path / algo
    train.main(
        [
            "--env",
            "mech_envs/NutationDamping-v0",
            "--algo",
            algo,
            "--timesteps",
            "300",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert json.loads((out / "run.json").read_text())["timesteps"] == 300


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
    )

    def episodes_done():  # the Monitor CSV: a JSON header line, the column names, then one line per episode
        return sum(
            len(p.read_text().splitlines()) - 2 for p in (out / "monitor").glob("segment0/*.csv")
        )

    deadline = time.time() + 180  # interrupt once training is under way, however loaded the machine
    while episodes_done() < 1 and time.time() < deadline:
        time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate(timeout=120)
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


def test_every_registered_id_has_hyperparameters():
    import mech_envs

    for env_id in mech_envs.ENV_IDS:
        for algo in ("ppo", "sac", "td3"):
            assert hyperparams.load(algo, env_id)["policy"] == "MlpPolicy"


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
        ]
    )
    text = results_md.read_text()
    assert "mech_envs/IntermediateAxis-v0 | PPO | 256 | 2 |" in text
    benchmark.update_readme(readme, text)
    assert (
        "old" not in readme.read_text()
        and "| PPO | 256 |" in readme.read_text()
        and readme.read_text().endswith("rest\n")
    )


def test_rl_zoo3_trains_on_our_envs_with_our_yaml(tmp_path):
    pytest.importorskip("rl_zoo3")
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--gym-packages",
        "mech_envs",
        "--env",
        ENV,
        "--algo",
        "ppo",
        "--conf-file",
        os.path.join(ROOT, "training", "hyperparams", "ppo.yml"),
        "-n",
        "512",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
    ]
    result = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert list(tmp_path.glob("ppo/mech_envs-IntermediateAxis-v0_1/*.zip"))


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
            "--out",
            str(tmp_path),
        ]
    )
    trials = json.loads((tmp_path / "IntermediateAxis-v0_ppo_trials.json").read_text())
    assert len(trials) == 2 and all("learning_rate" in t["params"] for t in trials)
    best = hyperparams.load("ppo", ENV, tmp_path / "IntermediateAxis-v0_ppo.yml")
    assert best["n_steps"] in (64, 128, 256, 512) and best["policy"] == "MlpPolicy"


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
