"""The ladders' protocol's arithmetic and report (training/protocol.py), on recorded-shape results:
scores between the anchors, rliable's IQM against its definition, the RESULTS.md section written
in place and kept by the plain benchmark's writer."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

pytest.importorskip("rliable")

from training import protocol  # noqa: E402

RUNG = "mech_envs/IntermediateAxis-v0"


def episodes(returns, success=True):
    return {
        "returns": list(returns),
        "success": [success] * len(returns),
        "terminated": [False] * len(returns),
        "lengths": [300] * len(returns),
    }


def fake_results(seed_returns, zero=100.0, reference=300.0):
    runs = [
        {
            "env": RUNG,
            "algo": "ppo",
            "seed": seed,
            "budget": protocol.BUDGETS["ppo"],
            "timesteps": 1000,
            "wall_s": 1.0,
            "commit": "abc1234",
            "test": episodes([r, r]),
            "train": episodes([r + 10, r + 10]),
        }
        for seed, r in enumerate(seed_returns)
    ]
    anchors = {"zero": episodes([zero] * 2, False), "reference": episodes([reference] * 2)}
    return [
        *runs,
        {"env": RUNG, "reference": True, "wall_s": 1.0, "test": anchors, "train": anchors},
    ]


def test_scores_and_the_iqm_follow_their_definitions():
    returns = [100.0, 150.0, 200.0, 250.0, 300.0, 290.0, 120.0, 280.0]
    summary = protocol.aggregate(fake_results(returns))
    rung = summary["ppo"]["rungs"][RUNG]
    expected = (np.array(returns) - 100.0) / 200.0
    np.testing.assert_allclose(rung["test_scores"], expected)
    np.testing.assert_allclose(rung["train_scores"], expected + 10 / 200)
    # the IQM: the mean of the middle half (scipy's 25 % trimmed mean)
    np.testing.assert_allclose(rung["iqm"], stats.trim_mean(expected, 0.25))
    low, high = rung["ci"]
    assert low <= rung["iqm"] <= high and low < high
    assert rung["reference_success"] == 1.0 and rung["zero_return"] == 100.0
    level = summary["ppo"]["levels"][0]
    assert level["tasks"] == 1
    np.testing.assert_allclose(level["iqm"], rung["iqm"])


def test_the_section_is_written_in_place_and_kept_by_the_plain_results(tmp_path):
    results = fake_results([200.0, 250.0, 300.0])
    summary = protocol.aggregate(results)
    path = tmp_path / "RESULTS.md"
    path.write_text("# Results\n\nbefore\n")
    section = protocol.report(summary, results, ["a test run.", "an earlier run."])
    protocol.write_section(path, section)
    protocol.write_section(path, section)  # a second run replaces, not appends
    text = path.read_text()
    assert text.count(protocol.START) == 1 and "before" in text
    assert "| mech_envs/IntermediateAxis-v0 | PPO | 1000000 | 3 |" in text
    assert "newest first:\n\n- a test run.\n- an earlier run.\n" in text
    assert protocol.kept_section(path) == section
    from training.benchmark import write_results

    write_results([], path, 10)
    assert protocol.kept_section(path) == section


def test_equal_anchors_are_refused():
    with pytest.raises(ValueError, match="no score"):
        protocol.aggregate(fake_results([1.0], zero=5.0, reference=5.0))


def test_a_rung_trains_with_its_tasks_entry():
    from training import hyperparams

    for algo in ("ppo", "sac"):
        task = hyperparams.load(algo, "mech_envs/SlidingWedge-v0")
        for rung in ("mech_envs/SlidingWedge-Randomized-v0", "mech_envs/SlidingWedge-Noisy-v0"):
            assert hyperparams.load(algo, rung) == task


def test_a_merged_run_keeps_the_other_algorithms_runs_and_says_so(tmp_path, monkeypatch):
    import argparse
    import json

    import training.jobs

    earlier = fake_results([200.0, 250.0, 300.0])  # PPO's runs and the rung's reference
    record_path = tmp_path / "benchmarks" / "protocol.json"  # the repository's record
    record_path.parent.mkdir()
    record_path.write_text(json.dumps({"runs": ["42 Ray jobs of PPO."], "results": earlier}))
    sac_runs = [
        {**run, "algo": "sac", "budget": 200_000, "commit": "def5678"} for run in earlier[:2]
    ]

    def dispatch(jobs, address, num_cpus):
        assert [job[0] for job in jobs] == [protocol.train_rung] * 2 + [protocol.reference_rung]
        return [*sac_runs, earlier[-1]]

    monkeypatch.setattr(training.jobs, "dispatch", dispatch)
    monkeypatch.setattr(protocol, "FIGURE", tmp_path / "protocol.png")
    args = argparse.Namespace(
        tasks=["IntermediateAxis"], rungs=[RUNG], budget=200_000, algo="sac", seeds=[0, 1],
        out=tmp_path / "out", episodes=2, address=None, num_cpus=1, merge=True,
        results=tmp_path / "RESULTS.md", record=record_path,
    )  # fmt: skip
    protocol.run_protocol(args)
    record = json.loads(record_path.read_text())
    assert json.loads((tmp_path / "out" / "protocol.json").read_text()) == record
    assert (tmp_path / "protocol_rungs.png").exists()  # beside the first figure
    algos = [r.get("algo") for r in record["results"]]
    assert algos.count("ppo") == 3 and algos.count("sac") == 2 and algos.count(None) == 1
    newest, older = record["runs"]
    assert "seeds of SAC" in newest and "commit def5678." in newest
    assert "kept the runs of 1 other (rung, algorithm, budget) triple(s)" in newest
    assert older == "42 Ray jobs of PPO."
    text = (tmp_path / "RESULTS.md").read_text()
    assert "| mech_envs/IntermediateAxis-v0 | PPO | 1000000 | 3 |" in text
    assert "| mech_envs/IntermediateAxis-v0 | SAC | 200000 | 2 |" in text


def test_algorithms_are_compared_on_the_rungs_they_all_ran():
    other = "mech_envs/HeavyTop-v0"
    ppo = fake_results([200.0, 250.0, 300.0])
    ppo += [{**r, "env": other} for r in fake_results([100.0, 100.0, 100.0])]  # PPO only
    sac = [
        {**r, "algo": "sac", "budget": 200_000}
        for r in fake_results([300.0, 300.0, 300.0])
        if not r.get("reference")
    ]
    summary = protocol.aggregate(ppo + sac)
    assert summary["ppo"]["levels"][0]["tasks"] == 2
    shared = summary["ppo"]["shared_levels"][0]
    assert shared["tasks"] == 1
    np.testing.assert_allclose(shared["iqm"], summary["ppo"]["rungs"][RUNG]["iqm"])
    assert summary["sac"]["shared_levels"][0]["tasks"] == 1
    text = protocol.table(summary)
    assert "| PPO | -v0 | 2 | 0.31 [" in text and "] | 1 | 0.75 [" in text
    assert protocol.aggregate(ppo)["ppo"]["shared_levels"] == {}  # one algorithm: nothing to share


def test_another_budget_is_its_own_series_and_not_compared(tmp_path, monkeypatch):
    """PPO at 1M steps (its primary budget) and at 10M on the same rung: two rows, the 10M one
    named for its budget, never averaged with the other nor in the comparison or plot; an
    algorithm run only at another budget is not taken for its primary one."""
    small = fake_results([200.0, 250.0, 300.0])
    large = [
        {**r, "budget": 10_000_000} for r in fake_results([300.0] * 3) if not r.get("reference")
    ]
    sac = [
        {**r, "algo": "sac", "budget": 200_000}
        for r in fake_results([300.0] * 3)
        if not r.get("reference")
    ]
    summary = protocol.aggregate(small + large + sac)
    assert sorted(summary) == ["ppo", "ppo@10M", "sac"]
    assert summary["ppo@10M"]["rungs"][RUNG]["iqm"] == 1.0 and not summary["ppo@10M"]["primary"]
    assert summary["ppo"]["rungs"][RUNG]["budget"] == 1_000_000
    assert summary["ppo@10M"]["shared_levels"] == {} and summary["ppo"]["shared_levels"]
    text = protocol.table(summary)
    assert "| mech_envs/IntermediateAxis-v0 | PPO@10M | 10000000 | 3 | 1.00 [" in text
    protocol.plot(summary, tmp_path / "protocol.png")  # the other budget left out, not an error
    protocol.plot_rungs(summary, tmp_path / "rungs.png")
    assert (tmp_path / "protocol.png").stat().st_size > 0 and (tmp_path / "rungs.png").exists()
    assert protocol.budget_name(200_000) == "200k" and protocol.budget_name(10**7) == "10M"
    assert sorted(protocol.aggregate([*large, *sac, small[-1]])) == ["ppo@10M", "sac"]  # no "ppo"
    with pytest.raises(ValueError, match="two budgets share a name"):
        protocol.aggregate(small + large + [{**r, "budget": 10_000_001} for r in large])
