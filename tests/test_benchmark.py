"""The benchmark command: planning, errors, records, resume, failures, report."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import time
from dataclasses import fields
from pathlib import Path

import pytest

from benchmarks import run as bench
from benchmarks.records import METRICS, OPTIONAL_METRICS, SPEC_FIELDS, read_record, validate_record
from benchmarks.report import COLUMNS
from benchmarks.runner import RunSpec, execute, start_set


def cli_error(argv: list[str], capsys) -> str:
    """The one-line ``error:`` that ``argv`` ends with at parse time (exit code 2)."""
    with pytest.raises(SystemExit) as exit_info:
        bench.main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("python -m benchmarks.run: error: ")
    return last


def test_unknown_names_list_the_valid_ones(capsys):
    assert "valid suites" in cli_error(["--suite", "nope"], capsys)
    assert re.search(
        r"unknown agent 'nobody'.*facl", cli_error(["--agents", "nobody", "--list"], capsys)
    )
    assert re.search(
        r"unknown scenario 'arena51'.*paper_1v1",
        cli_error(["--scenarios", "arena51", "--list"], capsys),
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seeds=-2000"], r"--seeds must be integers in \[0, "),
        (["--seeds", "-1"], r"--seeds must be integers in \[0, "),
        (["--seeds", "0,0"], r"--seeds repeats 0"),
        (["--seeds", "1,x"], r"--seeds must be comma-separated integers"),
        (["--agents", ""], r"--agents is empty"),
        (["--agents", "pn,"], r"--agents 'pn,' has an empty agent name"),
        (["--agents", "pn,pn"], r"--agents repeats pn"),
        (["--scenarios", ""], r"--scenarios is empty"),
        (["--agents", "no_such_module:Thing"], r"cannot import agent 'no_such_module:Thing'"),
        (["--agents", "benchmarks.run:Nope"], r"cannot import agent 'benchmarks.run:Nope'"),
        (["--agents", "benchmarks.run:Suite"], r"not a subclass of agents.base.Agent"),
        (["--suite", "paper", "--agents", "pn"], r"--agents does not apply"),
        (["--suite", "paper", "--scenarios", "paper_1v1"], r"--scenarios does not apply"),
        (["--suite", "paper", "--budget", "0"], r"--suite paper needs --budget >= 1"),
    ],
)
def test_cli_misuse_is_a_one_line_error_at_parse_time(argv, message, capsys):
    assert re.search(message, cli_error([*argv, "--list"], capsys))


def test_a_plugin_that_fails_to_import_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    (tmp_path / "broken_plugin.py").write_text("raise RuntimeError('half-written plug-in')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    line = cli_error(["--agents", "broken_plugin:Agent", "--list"], capsys)
    assert "cannot load agent 'broken_plugin:Agent': RuntimeError: half-written plug-in" in line


def test_paper_suite_honours_budget_and_seed_and_notes_what_it_ignores(
    tmp_path, monkeypatch, capsys
):
    from benchmarks import paper

    calls = []

    def fake_run(out, **kwargs):
        calls.append(kwargs)
        (out / "report.md").parent.mkdir(parents=True, exist_ok=True)
        (out / "report.md").write_text("# paper\n")
        return {}

    monkeypatch.setattr(paper, "run", fake_run)
    args = ["--suite", "paper", "--out", str(tmp_path), "--no-progress"]
    bench.main([*args, "--budget", "22", "--seeds", "3", "--executor", "serial", "--resume"])
    assert calls[-1]["games"] == 22 and tuple(calls[-1]["seeds"]) == (3,)
    assert "ignores --resume, --executor" in capsys.readouterr().err
    bench.main([*args, "--seeds", "4,7"])  # a list of seeds: each trains both learners
    assert tuple(calls[-1]["seeds"]) == (4, 7)
    bench.main(args)  # the defaults: the paper's own budget, seeds 1-10
    assert calls[-1]["games"] is None and tuple(calls[-1]["seeds"]) == paper.DEFAULT_SEEDS
    assert "ignores" not in capsys.readouterr().err


def test_an_ad_hoc_paper_run_does_not_replace_the_papers_results(tmp_path, monkeypatch):
    from benchmarks import paper

    written = []

    def fake_run(out, **kwargs):
        written.append(Path(out))
        (Path(out) / "report.md").parent.mkdir(parents=True, exist_ok=True)
        (Path(out) / "report.md").write_text("# paper\n")
        return {}

    monkeypatch.setattr(paper, "run", fake_run)
    monkeypatch.chdir(tmp_path)
    bench.main(["--suite", "paper", "--budget", "5", "--seeds", "1", "--no-progress"])
    bench.main(["--suite", "paper", "--no-progress"])
    assert written[0].parent == Path("results") and written[0].name.startswith("paper-adhoc-")
    assert written[1] == Path("results/paper")


def test_list_prints_the_plan(capsys):
    bench.main(["--suite", "quick", "--list"])
    out = capsys.readouterr().out
    assert "facl__paper_1v1__seed0" in out and "optimal x classic_1v1" in out


def test_quick_sweep_writes_records_and_report_and_resumes(tmp_path, capsys):
    args = ["--suite", "quick", "--agents", "facl,pn", "--scenarios", "paper_1v1,pursuit_2v1",
            "--budget", "20", "--out", str(tmp_path), "--executor", "serial", "--no-progress"]  # fmt: skip
    records = bench.main(args)
    assert {r["status"] for r in records} == {"ok"} and len(records) == 4
    saved = sorted(p.name for p in (tmp_path / "runs").glob("*.json"))
    assert saved == sorted(f"{r['run_id']}.json" for r in records)
    facl = json.loads((tmp_path / "runs" / "facl__paper_1v1__seed0.json").read_text())
    assert facl["metrics"]["env_steps"] > 0 and facl["training"]["games"] == 20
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
    from benchmarks.figures import agent_style

    for name in ("learning_curves", "learning_curves_time", "capture_rate", "time_ratio",
                 "trajectories"):  # fmt: skip
        width, height = struct.unpack(">II", (tmp_path / f"{name}.png").read_bytes()[16:24])
        assert width <= 1700 and height <= 1700, (name, width, height)
    assert agent_style("facl") != agent_style("pn")
    assert "| paper_1v1 | pn |" in capsys.readouterr().out
    again = bench.main([*args, "--resume"])
    assert [r["wall_time_s"] for r in again] == [r["wall_time_s"] for r in records]  # not re-run
    for r in records:  # training, robustness and the test start follow the record schema
        assert validate_record(read_record(tmp_path / "runs" / f"{r['run_id']}.json")) == r


def test_the_record_schema_knows_every_spec_field():
    assert list(SPEC_FIELDS) == [f.name for f in fields(RunSpec)]
    assert {m for m, _, _ in COLUMNS} <= set(METRICS) | set(OPTIONAL_METRICS)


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
    with pytest.warns(UserWarning, match=re.escape(str(path))):
        assert start_set("paper_1v1", "eval", 5, 4, str(tmp_path)) == first


def _restamp(data: dict) -> dict:
    """A cache whose starts were edited, with its hash made to match again."""
    from benchmarks.start_sets import _digest

    return {**data, "starts_hash": _digest(data["starts"])}


@pytest.mark.parametrize(
    "tamper",
    [
        lambda d: {**d, "starts": d["starts"][:5]},  # cut short
        lambda d: {
            **d,
            "starts": [{**d["starts"][0], "evader_0": [1.0, 2.0, 0.5]}, *d["starts"][1:]],
        },
        lambda d: {},
        lambda d: d["starts"],  # the old format: a bare list
        lambda d: {**d, "kind": "train"},
        lambda d: {**d, "seed": 6},
        lambda d: {**d, "config_hash": "0" * 64},  # drawn for another version of the game
        lambda d: _restamp({**d, "starts": [*d["starts"][:-1], {"pursuer_0": [0, 0, 0]}]}),
        lambda d: _restamp(
            {**d, "starts": [*d["starts"][:-1], {**d["starts"][0], "evader_0": [1e9, 0, 0]}]}
        ),
    ],
    ids=["cut", "moved", "empty", "bare-list", "kind", "seed", "config", "agents", "outside"],
)
def test_start_cache_is_checked_and_redrawn_on_a_mismatch(tmp_path, tamper):
    first = start_set("paper_1v1", "eval", 5, 8, str(tmp_path))
    (path,) = tmp_path.glob("eval-seed5-n8-*.json")
    data = json.loads(path.read_text())
    assert {"kind", "seed", "n", "config_hash", "starts_hash"} <= set(data)
    path.write_text(json.dumps(tamper(data)))
    with pytest.warns(UserWarning, match=re.escape(str(path))):
        assert start_set("paper_1v1", "eval", 5, 8, str(tmp_path)) == first
    assert json.loads(path.read_text()) == data  # drawn again and stored


def test_scenarios_of_one_game_share_their_start_sets(tmp_path):
    from benchmarks.start_sets import start_key

    key = start_key("paper_1v1", "train", 1000, 6)
    assert key == start_key("learning_evader", "train", 1000, 6)  # the same game and filter
    assert key == start_key("best_response", "train", 1000, 6)
    assert key != start_key("classic_1v1", "train", 1000, 6)  # another game
    assert (
        key != start_key("paper_1v1", "train", 1001, 6) != start_key("paper_1v1", "eval", 1000, 6)
    )
    # the evaluation sets: the learning evader's has no reference and no capturable filter
    assert start_key("paper_1v1", "eval", 5, 6) != start_key("learning_evader", "eval", 5, 6)
    drawn = start_set("paper_1v1", "train", 1000, 6, str(tmp_path))
    assert [p.stem for p in tmp_path.iterdir()] == [key]
    assert start_set("learning_evader", "train", 1000, 6, str(tmp_path)) == drawn
    assert len(list(tmp_path.iterdir())) == 1  # read, not drawn again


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
        ["--steps", "300", "--repeats", "2", "--json", out, "--batch", "32", "--evaluate", "20",
         "--workers", "2"]
    )  # fmt: skip
    assert result["median_steps_per_s"]["twocars"] > 0
    assert json.loads((tmp_path / "perf.json").read_text())["repeats"] == 2
    if importlib.util.find_spec("mpe2") is not None:  # installed: it must be measured
        assert result["median_steps_per_s"]["mpe2_simple_tag"] > 0
        assert result["ratio_vs_mpe2"] > 0 and result["mpe2_module"].startswith("mpe2.simple_tag_v")
    else:
        assert "mpe2_simple_tag" not in result["median_steps_per_s"]
    assert result["batched"]["arenas"] == 32 and len(result["batched"]["runs"]) == 2
    assert result["batched"]["median_steps_per_s"] > 0 and result["batched"]["pymunk_step_s"] > 0
    assert result["batched"]["vector_env_steps_per_s"] > 0  # the Gymnasium vector env
    assert (
        len(result["batched"]["vector_env_runs"]) == 2 and result["batched"]["vector_env_share"] > 0
    )
    assert result["batched"]["ceiling_share"] > 0 and len(result["batched"]["pymunk_runs"]) == 2
    inter = result["batched"]["interleaved"]  # the shares timed in alternating blocks
    assert len(inter["vector_env_share_runs"]) == 2 and len(inter["ceiling_share_runs"]) == 2
    assert inter["vector_env_share"] > 0 and inter["ceiling_share"] > 0
    assert inter["multicore_speedup"] > 0 and len(inter["multicore_speedup_runs"]) == 2
    if importlib.util.find_spec("vmas") is not None and importlib.util.find_spec("torch"):
        assert result["batched"]["vmas_steps_per_s"] > 0 and result["batched"]["ratio_vs_vmas"] > 0
        assert len(result["batched"]["vmas_runs"]) == 2  # interleaved with the other figures
    else:
        assert "vmas_steps_per_s" not in result["batched"]
    assert set(result["evaluation_s"]) == set(perf.EVALUATED)
    assert result["batched"]["workers"] == 2 and len(result["batched"]["multicore_runs"]) == 2
    assert result["batched"]["multicore_steps_per_s"] > 0


def test_perf_scaling_plot(tmp_path, monkeypatch):
    from benchmarks import perf, perf_batched

    monkeypatch.setattr(perf, "SCALING_SIZES", (1, 8))
    monkeypatch.setattr(perf_batched, "SCALING_ENV_STEPS", 100)  # VMAS's steps are slow
    png = tmp_path / "scaling.png"
    result = perf.main(
        ["--steps", "200", "--repeats", "1", "--workers", "2", "--scaling", str(png)]
    )
    rows = result["scaling"]["rows"]
    assert [r["arenas"] for r in rows] == [1, 8]
    assert all(r["batched"] > 0 and r["multicore"] > 0 for r in rows)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_perf_takes_mpe2s_highest_simple_tag_module(tmp_path, monkeypatch):
    from benchmarks import perf

    package = tmp_path / "mpe2"
    package.mkdir()
    (package / "__init__.py").write_text("")
    for name in ("simple_tag_v3", "simple_tag_v12", "simple_tag_v4", "simple_tagger_v99"):
        (package / f"{name}.py").write_text(f"NAME = {name!r}\n")
    monkeypatch.syspath_prepend(str(tmp_path))

    def mpe2_modules() -> list[str]:
        return [m for m in sys.modules if m == "mpe2" or m.startswith("mpe2.")]

    for name in mpe2_modules():
        monkeypatch.delitem(sys.modules, name)  # the real modules come back at teardown
    try:
        assert perf.mpe2_simple_tag().NAME == "simple_tag_v12"
    finally:
        for name in mpe2_modules():  # the fake ones go for good
            del sys.modules[name]


def test_independent_learners_and_ppo_self_play(tmp_path):
    independent = execute(RunSpec("facl", "pursuit_2v1_independent", 0, 12, 6, cache=str(tmp_path)))
    shared = execute(RunSpec("facl", "pursuit_2v1", 0, 12, 6, cache=str(tmp_path)))
    assert independent["status"] == shared["status"] == "ok"
    assert independent["training"]["env_steps"] > 0
    selfplay = execute(
        RunSpec("ppo", "ppo_self_play", 0, 12, 6, curve_every=1, cache=str(tmp_path))
    )
    assert selfplay["status"] == "ok", selfplay.get("error")
    assert validate_record(selfplay) is selfplay  # with a learning curve
    assert len(selfplay["training"]["curve"]) == 3  # after each round's evader half
    assert 0.0 <= selfplay["metrics"]["escape_rate"] <= 1.0


FIXED_LAWS = ["--suite", "quick", "--agents", "pn,pure_pursuit", "--scenarios",
              "classic_1v1,pursuit_2v1,pursuit_3v2", "--executor", "serial", "--no-progress"]  # fmt: skip
"""Six cheap runs: fixed laws against the scripted side (no training)."""


@pytest.fixture(scope="module")
def fixed_sweep(tmp_path_factory) -> tuple[Path, list[dict]]:
    """A finished sweep of FIXED_LAWS (copy it before changing it)."""
    out = tmp_path_factory.mktemp("fixed") / "out"
    return out, bench.main([*FIXED_LAWS, "--out", str(out)])


def _copy(fixed_sweep, tmp_path: Path) -> tuple[Path, dict[str, float]]:
    out, records = fixed_sweep
    shutil.copytree(out, tmp_path / "out")
    return tmp_path / "out", {r["run_id"]: r["wall_time_s"] for r in records}


def _strict(text: str):
    def refuse(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_records_are_strict_json_with_null_for_a_missing_figure(fixed_sweep):
    out, records = fixed_sweep
    assert {r["status"] for r in records} == {"ok"} and len(records) == 6
    for path in (out / "runs").glob("*.json"):
        record = _strict(path.read_text())
        ratio = record["metrics"]["mean_time_ratio"]
        if record["spec"]["scenario"] == "classic_1v1":
            assert ratio is None  # no reference time here
        else:  # the N-player games' reference: the best assignment's last capture
            assert ratio >= 1.0 - 1e-9
    report = (out / "report.md").read_text()
    assert "| classic_1v1 | pn | both | 1 |" in report
    row = next(line for line in report.splitlines() if line.startswith("| classic_1v1 | pn |"))
    assert row.split("|")[8].strip() == "-"  # time / optimal: missing


def test_write_json_atomic_writes_strict_json(tmp_path):
    from twocars.io import write_json_atomic

    write_json_atomic(tmp_path / "x.json", {"a": math.nan, "b": [math.inf, 1.5, (-math.inf,)]})
    assert _strict((tmp_path / "x.json").read_text()) == {"a": None, "b": [None, 1.5, [None]]}


def test_the_report_reads_null_as_missing():
    from benchmarks.report import markdown_table, robustness_table, summarise_runs

    spec = {"agent": "pn", "scenario": "paper_1v1", "seed": 0}
    metrics = {"capture_rate": None, "escape_rate": 0.5, "mean_capture_time": None,
               "mean_time_ratio": None, "train_wall_time_s": 0.0, "env_steps": 0}  # fmt: skip
    record = {"spec": spec, "status": "ok", "metrics": metrics,
              "robustness": {"lost packets": {"capture_rate": None}}}  # fmt: skip
    rows = summarise_runs([record])
    assert math.isnan(rows[0]["capture_rate"]["mean"]) and rows[0]["escape_rate"]["mean"] == 0.5
    assert "| paper_1v1 | pn | both | 1 | - | 0.500 | - | - |" in markdown_table(rows)
    assert "| pn | both | - | - |" in robustness_table([record])


def test_resume_redoes_invalid_records_with_a_warning_naming_each(fixed_sweep, tmp_path):
    out, before = _copy(fixed_sweep, tmp_path)
    runs = out / "runs"
    ok = json.loads((runs / "pn__classic_1v1__seed0.json").read_text())
    no_metrics = {k: v for k, v in ok.items() if k != "metrics"}
    bad_rate = {**ok, "metrics": {**ok["metrics"], "capture_rate": "abc"}}
    (runs / "pn__classic_1v1__seed0.json").write_text("[]")
    (runs / "pure_pursuit__classic_1v1__seed0.json").write_text("null")
    (runs / "pn__pursuit_2v1__seed0.json").write_bytes(b'{"run_id": "\xff\xfe"}')
    (runs / "pure_pursuit__pursuit_2v1__seed0.json").unlink()
    (runs / "pure_pursuit__pursuit_2v1__seed0.json").mkdir()
    (runs / "pn__pursuit_3v2__seed0.json").write_text(json.dumps(no_metrics))
    (runs / "pure_pursuit__pursuit_3v2__seed0.json").write_text(json.dumps(bad_rate))
    with pytest.warns(UserWarning) as caught:
        again = bench.main([*FIXED_LAWS, "--out", str(out), "--resume"])
    messages = "\n".join(str(w.message) for w in caught)
    for run_id in before:
        assert f"invalid record {runs / run_id}.json" in messages, run_id
    assert "moved to" in messages  # the directory is set aside, not deleted
    assert (runs / "pure_pursuit__pursuit_2v1__seed0.json.invalid").is_dir()
    assert {r["status"] for r in again} == {"ok"} and len(again) == 6
    for r in again:
        assert r["wall_time_s"] != before[r["run_id"]]  # redone
        assert _strict((runs / f"{r['run_id']}.json").read_text()) == r
    third = bench.main([*FIXED_LAWS, "--out", str(out), "--resume"])  # no crash, nothing redone
    assert [r["wall_time_s"] for r in third] == [r["wall_time_s"] for r in again]


def test_resume_is_keyed_on_what_runs_compute_not_the_folder_name(
    fixed_sweep, tmp_path, monkeypatch
):
    out, before = _copy(fixed_sweep, tmp_path)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    again = bench.main([*FIXED_LAWS, "--out", "../out", "--resume"])  # a copy, named otherwise
    assert {r["run_id"]: r["wall_time_s"] for r in again} == before  # nothing re-run
    reseeded = [*FIXED_LAWS, "--out", "../out", "--resume", "--seeds", "1"]
    with pytest.raises(SystemExit, match="would replace that plan"):
        bench.main(reseeded)  # another plan: only when asked for
    changed = bench.main([*reseeded, "--replan"])
    assert all(r["spec"]["seed"] == 1 for r in changed)  # another run: computed


def test_a_folders_plan_is_not_replaced_by_another_plan_of_its_suite(fixed_sweep, tmp_path, capsys):
    """The same suite with other agents, seeds or budgets, afresh or resumed, would replace
    the folder's plan (its other finished runs then out of its report and of --resume): it
    is refused, the plan left as it was; --list says so; --replan allows it."""
    out, before = _copy(fixed_sweep, tmp_path)
    plan = (out / "plan.json").read_text()
    narrower = [*FIXED_LAWS[:3], "pn", *FIXED_LAWS[4:], "--out", str(out)]
    for argv in (
        narrower,
        [*narrower, "--resume"],
        [*FIXED_LAWS, "--out", str(out), "--budget", "5"],
    ):
        with pytest.raises(SystemExit, match=r"holds suite 'quick'.s plan \(6 of its 6 runs"):
            bench.main(argv)
    assert (out / "plan.json").read_text() == plan
    assert bench.main([*narrower, "--list"]) == []
    assert "note: " in capsys.readouterr().out and (out / "plan.json").read_text() == plan
    again = bench.main([*FIXED_LAWS, "--out", str(out)])  # the same plan, run afresh: allowed
    assert len(again) == 6
    kept = bench.main([*narrower, "--resume", "--replan"])  # asked for: the finished ones kept
    assert {r["run_id"]: r["wall_time_s"] for r in kept} == {
        r["run_id"]: r["wall_time_s"] for r in again if r["spec"]["agent"] == "pn"
    }
    assert len(json.loads((out / "plan.json").read_text())["runs"]) == 3


def test_a_folder_of_another_suite_or_with_a_broken_plan_is_refused_not_replaced(
    fixed_sweep, tmp_path, capsys
):
    out, _ = _copy(fixed_sweep, tmp_path)
    plan = (out / "plan.json").read_text()
    with pytest.raises(SystemExit, match="holds suite 'quick'.s plan .6 of its 6 runs"):
        bench.main(["--suite", "default", "--out", str(out), "--no-progress"])
    (out / "plan.json").write_text(plan[:-20])  # cut short
    where = ["--out", str(out)]
    for argv in ([*FIXED_LAWS, *where, "--resume"], [*where, "--report"], [*FIXED_LAWS, *where]):
        with pytest.raises(SystemExit, match="plan.json cannot be read .JSONDecodeError"):
            bench.main(argv)
    assert (out / "plan.json").read_text() == plan[:-20]  # left as it was, to mend
    with pytest.raises(SystemExit, match="cannot write the results to"):
        bench.main([*FIXED_LAWS, "--out", str(out / "report.md" / "sub")])
    fresh = tmp_path / "fresh"
    assert len(bench.main([*FIXED_LAWS, "--out", str(fresh), "--resume"])) == 6
    assert "no plan.json in" in capsys.readouterr().out  # nothing to resume: said, then run


def test_a_plugin_raising_system_exit_is_a_failed_run_and_the_sweep_goes_on(tmp_path, monkeypatch):
    (tmp_path / "quitting_plugin.py").write_text(
        "from agents.base import Agent\n\n\n"
        "class Quitter(Agent):\n"
        "    def act(self, obs, explore=False):\n"
        "        raise SystemExit(3)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "out"
    records = bench.main(["--suite", "quick", "--agents", "quitting_plugin:Quitter,pn",
                          "--scenarios", "classic_1v1", "--out", str(out), "--executor", "serial",
                          "--no-progress"])  # fmt: skip
    status = {r["run_id"]: (r["status"], r.get("error")) for r in records}
    assert status == {
        "quitting_plugin.Quitter__classic_1v1__seed0": ("failed", "SystemExit: 3"),
        "pn__classic_1v1__seed0": ("ok", None),
    }
    assert (out / "runs" / "quitting_plugin.Quitter__classic_1v1__seed0.json").exists()
    assert "## Failed runs" in (out / "report.md").read_text()


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def _running(pid: int) -> bool:
    try:
        stat = (Path("/proc") / str(pid) / "stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"  # a zombie has ended


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_pool_workers_end_when_the_sweep_is_killed(tmp_path):
    root = Path(__file__).resolve().parent.parent
    argv = [sys.executable, "-m", "benchmarks.run", "--suite", "quick", "--agents", "facl",
            "--scenarios", "classic_1v1", "--budget", "1000000", "--executor", "process",
            "--workers", "2", "--no-progress", "--out", str(tmp_path / "out")]  # fmt: skip
    sweep = subprocess.Popen(argv, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline and sweep.poll() is None:
            time.sleep(0.1)
            workers = _children(sweep.pid)
        assert len(workers) >= 2, "the sweep's pool did not start"
        time.sleep(0.5)  # past the workers' initializer
        os.kill(sweep.pid, signal.SIGKILL)
        sweep.wait()
        deadline = time.monotonic() + 5
        while any(_running(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [w for w in workers if _running(w)], "workers outlived the killed sweep"
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
        for w in workers:  # only the pids this test started
            if _running(w):
                os.kill(w, signal.SIGKILL)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_the_portable_fallback_ends_a_worker_whose_parent_died(tmp_path):
    """Without prctl (sys.platform not Linux), the polling thread alone ends the worker."""
    root = Path(__file__).resolve().parent.parent
    worker = (
        "import os, sys, time; sys.platform = 'elsewhere'; "
        "from benchmarks.run import die_with_parent; "
        "die_with_parent(os.getppid(), poll_s=0.1); print('ready', flush=True); time.sleep(60)"
    )
    parent = (
        "import subprocess, sys, time; "
        f"w = subprocess.Popen([sys.executable, '-c', {worker!r}], stdout=sys.stdout); "
        "print(w.pid, flush=True); time.sleep(60)"
    )
    middle = subprocess.Popen(
        [sys.executable, "-c", parent], cwd=root, stdout=subprocess.PIPE, text=True
    )
    pid = 0
    try:
        assert middle.stdout is not None
        lines = [middle.stdout.readline(), middle.stdout.readline()]
        pid = int(next(line for line in lines if line.strip().isdigit()))
        assert "ready\n" in lines
        os.kill(middle.pid, signal.SIGKILL)
        middle.wait()
        deadline = time.monotonic() + 5
        while _running(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _running(pid), "the worker outlived its parent"
    finally:
        if middle.poll() is None:
            middle.kill()
            middle.wait()
        if pid and _running(pid):
            os.kill(pid, signal.SIGKILL)
