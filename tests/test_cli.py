"""The command lines take what a user types: bad counts and seeds are the parser's one-line errors
before anything is written, a killed run's folder is recognised, and a run says how far it got
when its output goes to a file."""

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from training import evaluate, train

ENV = "mech_envs/IntermediateAxis-v0"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def parser_error(main, argv, capsys) -> str:
    """The last line argparse writes for ``argv`` (its error), checked to be a clean exit 2."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "Traceback" not in err, err
    return err.strip().splitlines()[-1]


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--timesteps", "0"], "argument --timesteps: must be a positive integer, got '0'"),
        (["--timesteps", "-5"], "argument --timesteps: must be a positive integer, got '-5'"),
        (["--timesteps", "1.5e3x"], "argument --timesteps: must be an integer"),
        (["--seed", "-1"], "argument --seed: must be a non-negative integer, got '-1'"),
        (["--n-envs", "0"], "argument --n-envs: must be a positive integer"),
        (["--solve-episodes", "0"], "argument --solve-episodes: must be a positive integer"),
        (["--checkpoint-every", "0"], "argument --checkpoint-every: must be a positive integer"),
        (["--solve-every", "-5"], "argument --solve-every: must be a non-negative integer"),
        (["--torch-threads", "0"], "argument --torch-threads: must be a positive integer"),
    ],
)
def test_train_refuses_bad_counts_in_the_parser(tmp_path, capsys, argv, expected):
    out = tmp_path / "run"
    line = parser_error(train.main, ["--env", ENV, *argv, "--out", str(out)], capsys)
    assert expected in line, line
    assert not out.exists()


def test_counts_take_the_yaml_files_float_notation():
    args = train.build_parser().parse_args(["--timesteps", "1e5", "--checkpoint-every", "2_000"])
    assert args.timesteps == 100_000 and isinstance(args.timesteps, int)
    assert args.checkpoint_every == 2000 and args.torch_threads == 1 and args.seed == 0


def test_evaluate_refuses_zero_episodes_and_env_kwargs_beside_a_run(tmp_path, capsys):
    line = parser_error(
        evaluate.main, ["--baseline", "zero", "--env", ENV, "--episodes", "0"], capsys
    )
    assert "argument --episodes: must be a positive integer" in line
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"env": ENV, "env_kwargs": {"max_torque": 0.02}}))
    line = parser_error(evaluate.main, [str(run), "--env-kwargs", "max_torque=0.01"], capsys)
    assert "--env-kwargs" in line and "run.json" in line, line
    assert sorted(p.name for p in run.iterdir()) == ["run.json"]  # nothing written


def test_solve_every_on_an_id_without_a_classical_controller_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--env", "examples/CartPoleFromTV-v0", "--gym-packages", "examples.cartpole"]
    line = parser_error(
        train.main, [*argv, "--timesteps", "64", "--solve-every", "32", "--out", str(out)], capsys
    )
    assert "--solve-every" in line and "no classical controller" in line and "None" not in line
    assert not out.exists()


def test_the_solve_line_of_a_run_stopped_before_its_target_was_measured():
    """A run stopped while the clock measured the classical controller has no target: its last
    line says so (it raised a TypeError formatting None)."""
    line = train.solve_line({"solved": None, "target_success_rate": None, "episodes": 20})
    assert "stopped before" in line and "None" not in line
    assert "(90%) was not reached" in train.solve_line(
        {"solved": None, "target_success_rate": 0.9, "episodes": 20}
    )


def test_train_pins_torch_threads(tmp_path):
    import torch

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        train.train(ENV, timesteps=64, n_envs=1, out=tmp_path / "one", progress_bar=False)
        assert torch.get_num_threads() == 1
        train.main(
            ["--env", ENV, "--timesteps", "64", "--n-envs", "1", "--torch-threads", "2"]
            + ["--out", str(tmp_path / "two"), "--no-progress"]
        )
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def start_run(out, *extra):
    """A long training run in a subprocess, its output to a pipe (not a terminal)."""
    return subprocess.Popen(
        [sys.executable, "-m", "training.train", "--env", ENV, "--timesteps", "1000000"]
        + ["--n-envs", "2", "--out", str(out), *extra],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )


def wait_for_episodes(out, proc, deadline_s=180):
    """Until the run's Monitor CSV holds an episode (training is under way)."""
    deadline = time.time() + deadline_s
    while time.time() < deadline and proc.poll() is None:
        done = sum(
            len(p.read_text().splitlines()) - 2 for p in (out / "monitor").glob("segment0/*.csv")
        )
        if done >= 1:
            return
        time.sleep(0.5)


@pytest.mark.slow  # a training in a subprocess: ~7-20 s, in make test-slow
def test_sigterm_saves_like_ctrl_c_and_progress_is_printed_without_a_terminal(tmp_path):
    out = tmp_path / "terminated"
    proc = start_run(out, "--progress-every", "0.5")
    wait_for_episodes(out, proc)
    time.sleep(1.5)  # at least one progress line
    proc.send_signal(signal.SIGTERM)
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 0, output
    record = json.loads((out / "run.json").read_text())
    assert record["segments"][-1]["interrupted"] and 0 < record["timesteps"] < 1_000_000
    assert (out / "model.zip").exists() and "--resume" in output
    progress = [line for line in output.splitlines() if line.startswith("progress:")]
    assert progress and re.match(r"progress: [\d,]+ / 1,000,\d{3} steps", progress[0]), output


def test_a_killed_runs_folder_is_recognised_and_overwrite_clears_it(tmp_path, capsys):
    out = tmp_path / "killed"
    proc = start_run(out, "--no-progress")
    wait_for_episodes(out, proc)
    proc.kill()  # SIGKILL: nothing is saved, no run.json
    proc.communicate(timeout=60)
    assert out.is_dir() and not (out / "run.json").exists()
    line = parser_error(train.main, ["--env", ENV, "--out", str(out), "--no-progress"], capsys)
    assert "did not finish" in line and "--overwrite" in line, line
    train.main(
        ["--env", ENV, "--timesteps", "64", "--n-envs", "1", "--out", str(out), "--no-progress"]
        + ["--overwrite"]
    )
    assert json.loads((out / "run.json").read_text())["timesteps"] >= 64
    stranger = tmp_path / "stranger"  # a folder this script did not write is still refused
    stranger.mkdir()
    (stranger / "notes.txt").write_text("mine")
    line = parser_error(
        train.main, ["--env", ENV, "--out", str(stranger), "--overwrite", "--no-progress"], capsys
    )
    assert "no run" in line and (stranger / "notes.txt").exists()


def test_a_run_killed_with_sigkill_resumes_from_its_last_checkpoint(tmp_path, capsys):
    """A real run, killed outright (SIGKILL: no handler runs, nothing is saved at the end) halfway
    between two checkpoints, resumes from the newest checkpoint (model, VecNormalize statistics and
    step count), past a half-written file, and loses at most one ``--checkpoint-every`` interval."""
    import threading

    out, every, total = tmp_path / "killed", 512, 3072
    proc = subprocess.Popen(
        [sys.executable, "-m", "training.train", "--env", ENV, "--timesteps", str(total)]
        + ["--n-envs", "2", "--out", str(out), "--checkpoint-every", str(every)]
        + ["--progress-every", "0.2"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    lines, seen = [], threading.Event()
    checkpoints = out / "checkpoints" / "progress.json"

    def read():
        for line in proc.stdout:
            lines.append(line)
            match = re.match(r"progress: ([\d,]+) /", line)
            # halfway through the interval after the second checkpoint
            if match and checkpoints.exists():
                saved = json.loads(checkpoints.read_text())["steps"]
                if saved >= 2 * every and int(match[1].replace(",", "")) >= saved + every // 2:
                    seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert seen.wait(timeout=240), "".join(lines)
    proc.kill()
    killed_at = time.time()
    proc.wait(timeout=60)
    reader.join(timeout=10)
    steps_at_kill = max(
        int(m[1].replace(",", ""))
        for m in map(re.compile(r"progress: ([\d,]+) /").match, lines)
        if m
    )  # the last progress line: the run had done at least that many steps
    assert proc.returncode == -signal.SIGKILL and not (out / "run.json").exists()
    assert not (out / "model.zip").exists()
    progress = json.loads(checkpoints.read_text())
    # a checkpoint a kill cut short (written before checkpoints were written whole): passed over
    (out / "checkpoints" / "model_99999_steps.zip").write_bytes(b"PK\x03\x04 cut short")
    train.main(
        ["--env", ENV, "--timesteps", str(total), "--n-envs", "2", "--out", str(out)]
        + ["--checkpoint-every", str(every), "--no-progress", "--resume"]
    )
    resumed_from = int(re.search(r"at ([\d,]+) steps", capsys.readouterr().out)[1].replace(",", ""))
    record = json.loads((out / "run.json").read_text())
    killed, finished = record["segments"]
    assert killed["killed"] and killed["steps"] == resumed_from == progress["steps"]
    assert resumed_from >= 2 * every and 0 <= steps_at_kill - resumed_from <= every
    assert total <= record["timesteps"] == finished["steps"] < total + 2 * 64  # whole rollouts
    assert sorted(p.name for p in (out / "monitor").iterdir()) == ["segment0", "segment1"]
    print(
        f"killed at >= {steps_at_kill} steps, resumed from {resumed_from} "
        f"({steps_at_kill - resumed_from} steps, {killed_at - progress['saved_at']:.1f} s lost); "
        f"finished at {record['timesteps']}"
    )
