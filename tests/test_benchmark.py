"""The benchmark command: planning, errors, records, resume, failures, report."""

from __future__ import annotations

import json

import pytest

from benchmarks import run as bench
from benchmarks.runner import RunSpec, execute, start_set


def test_unknown_names_list_the_valid_ones(capsys):
    with pytest.raises(SystemExit):
        bench.main(["--suite", "nope"])
    assert "valid suites" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="unknown agent 'nobody'.*facl"):
        bench.main(["--agents", "nobody", "--list"])
    with pytest.raises(SystemExit, match="unknown scenario 'arena51'.*paper_1v1"):
        bench.main(["--scenarios", "arena51", "--list"])


def test_list_prints_the_plan(capsys):
    bench.main(["--suite", "quick", "--list"])
    out = capsys.readouterr().out
    assert "facl__paper_1v1__seed0" in out and "optimal x classic_1v1" in out


def test_quick_sweep_writes_records_and_report_and_resumes(tmp_path, capsys):
    args = ["--suite", "quick", "--agents", "facl,pn", "--scenarios", "paper_1v1,pursuit_2v1",
            "--budget", "12", "--out", str(tmp_path), "--executor", "serial", "--no-progress"]  # fmt: skip
    records = bench.main(args)
    assert {r["status"] for r in records} == {"ok"} and len(records) == 4
    saved = sorted(p.name for p in (tmp_path / "runs").glob("*.json"))
    assert saved == sorted(f"{r['run_id']}.json" for r in records)
    facl = json.loads((tmp_path / "runs" / "facl__paper_1v1__seed0.json").read_text())
    assert facl["metrics"]["env_steps"] > 0 and facl["training"]["games"] == 12
    assert 0.0 <= facl["metrics"]["capture_rate"] <= 1.0
    assert set(facl["robustness"]) == {
        "camera noise",
        "jittered steps",
        "lost packets",
        "actuator lag",
        "experiment",
    }
    assert "## Robustness" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "report.md").exists() and (tmp_path / "summary.csv").exists()
    assert (tmp_path / "capture_rate.png").exists()
    assert "| paper_1v1 | pn |" in capsys.readouterr().out
    again = bench.main([*args, "--resume"])
    assert [r["wall_time_s"] for r in again] == [r["wall_time_s"] for r in records]  # not re-run


def test_same_spec_same_record(tmp_path):
    spec = RunSpec("facl", "paper_1v1", 3, 10, 10, cache=str(tmp_path))
    a, b = execute(spec), execute(spec)
    assert a["status"] == "ok" and a["metrics"]["capture_rate"] == b["metrics"]["capture_rate"]
    assert a["training"]["env_steps"] == b["training"]["env_steps"]


def test_a_crashed_run_is_recorded_not_raised(tmp_path):
    record = execute(RunSpec("optimal", "classic_1v1", 0, 0, 5))
    assert record["status"] == "failed" and "optimal" in record["error"]


def test_start_cache_survives_corruption(tmp_path):
    first = start_set("paper_1v1", "eval", 5, 4, str(tmp_path))
    path = next(tmp_path.glob("*.json"))
    path.write_text("{not json")
    assert start_set("paper_1v1", "eval", 5, 4, str(tmp_path)) == first


def test_ray_executor_gives_the_local_executors_results(tmp_path):
    ray = pytest.importorskip("ray")  # in the test extra; optional for users
    args = ["--suite", "quick", "--agents", "facl,pn", "--scenarios", "paper_1v1,classic_1v1",
            "--budget", "10", "--no-progress"]  # fmt: skip
    local = bench.main(
        [*args, "--out", str(tmp_path / "local"), "--executor", "process", "--workers", "2"]
    )
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = bench.main([*args, "--out", str(tmp_path / "ray"), "--executor", "ray"])
    finally:
        ray.shutdown()
    assert [r["run_id"] for r in local] == [r["run_id"] for r in remote]
    for a, b in zip(local, remote, strict=True):
        assert a["status"] == b["status"] == "ok"
        assert a["metrics"]["capture_rate"] == b["metrics"]["capture_rate"]
        assert a["metrics"]["env_steps"] == b["metrics"]["env_steps"]


def test_perf_benchmark_measures_both_envs(tmp_path):
    from benchmarks import perf

    out = str(tmp_path / "perf.json")
    result = perf.main(
        ["--steps", "300", "--repeats", "2", "--json", out, "--batch", "32", "--evaluate", "20"]
    )
    assert result["median_steps_per_s"]["twocars"] > 0
    assert json.loads((tmp_path / "perf.json").read_text())["repeats"] == 2
    if "mpe2_simple_tag" in result["median_steps_per_s"]:
        assert result["ratio_vs_mpe2"] > 0
    assert result["batched"]["arenas"] == 32 and len(result["batched"]["runs"]) == 2
    assert result["batched"]["median_steps_per_s"] > 0 and result["batched"]["pymunk_step_s"] > 0
    if "vmas_steps_per_s" in result["batched"]:
        assert result["batched"]["ratio_vs_vmas"] > 0
    assert set(result["evaluation_s"]) == set(perf.EVALUATED)


def test_independent_learners_and_ppo_self_play(tmp_path):
    independent = execute(RunSpec("facl", "pursuit_2v1_independent", 0, 12, 6, cache=str(tmp_path)))
    shared = execute(RunSpec("facl", "pursuit_2v1", 0, 12, 6, cache=str(tmp_path)))
    assert independent["status"] == shared["status"] == "ok"
    assert independent["training"]["env_steps"] > 0
    selfplay = execute(
        RunSpec("ppo", "ppo_self_play", 0, 12, 6, curve_every=1, cache=str(tmp_path))
    )
    assert selfplay["status"] == "ok", selfplay.get("error")
    assert len(selfplay["training"]["curve"]) == 3  # after each round's evader half
    assert 0.0 <= selfplay["metrics"]["escape_rate"] <= 1.0
