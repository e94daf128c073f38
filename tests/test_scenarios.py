"""Scenarios are data and pluggable: a game, the side benchmarked, the opponent (any agent),
how starts are drawn, the reference and the test start; plug-ins by spec, registry call or
entry point; the runner and the report name no scenario."""

from __future__ import annotations

import ast
import re
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from agents.registry import make_agent
from baselines.optimal import capturable
from benchmarks import run as bench
from benchmarks import scenarios
from benchmarks.evaluate import evaluation_starts, play_games, play_games_batched
from benchmarks.records import read_record
from benchmarks.runner import EVAL_SEED, RunSpec, execute
from benchmarks.scenarios import BUILTIN, Scenario, get_scenario, optimal_time, register_scenario
from benchmarks.start_sets import start_key
from benchmarks.suites import SUITES, plan

ROOT = Path(__file__).resolve().parent.parent
PLUGIN = """
from benchmarks.scenarios import CAPTURABLE, Scenario

scenario = Scenario(
    "tiny_swerve",
    "a plug-in: the paper's game against the swerving evader, capturable starts",
    opponent="swerve",
    start_filter=CAPTURABLE,
    test_start="paper_test",
)
not_a_scenario = 3
"""


@pytest.fixture
def plugin(tmp_path, monkeypatch) -> str:
    """A module holding a scenario, importable as ``twocars_test_scenarios``."""
    (tmp_path / "twocars_test_scenarios.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(scenarios, "_LOADED", {})
    yield "twocars_test_scenarios"
    sys.modules.pop("twocars_test_scenarios", None)


def test_a_plugin_scenario_runs_through_the_benchmark_command(plugin, tmp_path, capsys):
    spec = f"{plugin}:scenario"
    out = tmp_path / "out"
    args = ["--suite", "quick", "--scenarios", spec, "--agents", "pn,facl", "--budget", "4",
            "--out", str(out), "--executor", "serial", "--no-progress"]  # fmt: skip
    records = bench.main(args)
    assert [r["run_id"] for r in records] == [
        f"pn__{plugin}.scenario__seed0",
        f"facl__{plugin}.scenario__seed0",
    ]
    assert {r["status"] for r in records} == {"ok"}
    for r in records:
        assert read_record(out / "runs" / f"{r['run_id']}.json") == r
        assert r["metrics"]["mean_time_ratio"] is None  # it declares no reference
        assert "test_start" in r and "robustness" not in r
    assert records[1]["training"]["games"] == 4
    assert f"| {spec} | pn |" in (out / "report.md").read_text()
    assert (out / "trajectories.png").exists()
    assert (out / "starts" / f"{start_key(spec, 'eval', EVAL_SEED, 30)}.json").exists()
    bench.main(["--suite", "quick", "--scenarios", spec, "--list"])
    assert f"facl__{plugin}.scenario__seed0" in capsys.readouterr().out  # the suite's agents


def test_plugin_scenario_errors_are_one_line_cli_errors(plugin, capsys):
    for argv, message in (
        (["--scenarios", "no_such_module:scenario"], "cannot import scenario 'no_such_module"),
        (["--scenarios", f"{plugin}:not_a_scenario"], "is not a benchmarks.scenarios.Scenario"),
        (["--scenarios", f"{plugin}:missing"], "cannot import scenario"),
    ):
        with pytest.raises(SystemExit):
            bench.main([*argv, "--list"])
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert last.startswith("python -m benchmarks.run: error: ") and message in last


def test_scenarios_register_by_call_and_by_entry_point(plugin, monkeypatch):
    monkeypatch.setattr(scenarios, "SCENARIOS", dict(scenarios.SCENARIOS))
    mine = Scenario("registered_test", "a registered one", opponent="swerve")
    assert register_scenario(mine) is mine and get_scenario("registered_test") is mine
    assert "registered_test" in scenarios.available_scenarios()
    with pytest.raises(ValueError, match="already registered"):
        register_scenario(Scenario("registered_test", "another", opponent="flee"))
    monkeypatch.setattr(scenarios, "_entry_points", lambda: {"plugged": f"{plugin}:scenario"})
    assert scenarios.available_scenarios()[-1] == "plugged"
    assert get_scenario("plugged").opponent == "swerve"
    runs, _ = plan(replace(SUITES["quick"], agents=("pn",)), "")
    assert {"registered_test", "plugged"} <= {r.scenario for r in runs}


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"role": "referee"}, "role must be one of"),
        ({"test_start": "nowhere"}, "test_start must be one of"),
        ({"opponent": ""}, "opponent must be a non-empty string"),
    ],
)
def test_a_scenario_checks_its_fields(fields, message):
    with pytest.raises(ValueError, match=message):
        Scenario("bad", "bad", **fields)


def test_the_swerving_scenario_is_one_entry_without_the_solvers_reference():
    swerve = get_scenario("paper_1v1_swerve")
    paper = get_scenario("paper_1v1")
    assert swerve.config() == paper.config() and swerve.start_filter == paper.start_filter
    assert swerve.opponent == "swerve" and swerve.reference is None
    # why no reference: the solver predicts the target-seeking evader; against the swerving
    # one, captures can come sooner than its "optimal" time (it is no bound there)
    cfg = swerve.config()
    starts = evaluation_starts(cfg, 40, seed=2010, accept=capturable)
    best = [optimal_time(cfg, s) for s in starts]
    for opponent, faster in (("seek_target", False), ("swerve", True)):
        games = play_games(
            cfg,
            {"pursuer_0": make_agent("pn", cfg), "evader_0": make_agent(opponent, cfg, "evader")},
            starts,
        )
        ratios = [
            g["outcomes"]["evader_0"]["time"] / b
            for g, b in zip(games, best, strict=True)
            if g["outcomes"]["evader_0"]["outcome"] == "captured"
        ]
        assert (min(ratios) < 1 - 1e-9) is faster, opponent
    record = execute(RunSpec("optimal", "paper_1v1_swerve", 0, 0, 6))
    assert record["status"] == "ok" and record["metrics"]["mean_time_ratio"] is None
    assert record["test_start"]["paths"]["evader_0"]


def test_the_runner_and_the_report_name_no_scenario():
    names = [s.name for s in BUILTIN]
    for module in ("runner", "report", "suites", "sweep", "cli", "run"):
        source = (ROOT / "benchmarks" / f"{module}.py").read_text()
        source = source.replace(ast.get_docstring(ast.parse(source), clean=False) or "", "")
        found = [n for n in names if re.search(rf"\b{n}\b", source)]
        assert not found, f"benchmarks/{module}.py names {found}"


def test_both_ways_of_playing_give_the_same_record_type():
    cfg = get_scenario("paper_1v1").config()
    starts = evaluation_starts(cfg, 4, seed=1)
    policies = {"pursuer_0": make_agent("pn", cfg), "evader_0": make_agent("seek_target", cfg)}
    single, batched = play_games(cfg, policies, starts), play_games_batched(cfg, policies, starts)
    for one, many in zip(single, batched, strict=True):
        assert set(one) == set(many) == {"outcomes", "steps"}
        assert set(one["outcomes"]) == set(many["outcomes"]) == {"pursuer_0", "evader_0"}
        for car, ending in one["outcomes"].items():
            assert set(ending) == set(many["outcomes"][car]) == {"outcome", "time", "point"}
            assert [type(v) for v in ending.values()] == [
                type(v) for v in many["outcomes"][car].values()
            ]
        assert type(one["steps"]) is type(many["steps"]) is int


def test_no_module_is_over_400_lines():
    for package in ("twocars", "agents", "baselines", "benchmarks"):
        for path in (ROOT / package).glob("*.py"):
            n = len(path.read_text().splitlines())
            assert n <= 400, f"{package}/{path.name} has {n} lines"


def test_a_scenario_benchmarking_the_evaders_runs_the_agents_declaring_that_side(
    monkeypatch, tmp_path
):
    monkeypatch.setattr(scenarios, "SCENARIOS", dict(scenarios.SCENARIOS))
    register_scenario(
        Scenario("evading_pn_test", "evaders against pn", role="evader", opponent="pn")
    )
    runs, skipped = plan(replace(SUITES["quick"], scenarios=("evading_pn_test",)), str(tmp_path))
    assert {r.agent for r in runs} == {"facl", "facl_improved", "facl_batched", "qlearning", "ppo"}
    assert not skipped
    facl = next(r for r in runs if r.agent == "facl")
    record = execute(replace(facl, budget=4, n_eval=5, curve_every=0))
    assert record["status"] == "ok", record.get("error")
    assert record["training"]["games"] == 4 and 0.0 <= record["metrics"]["escape_rate"] <= 1.0
