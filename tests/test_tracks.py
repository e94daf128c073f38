"""The two tracks: converged declarations, env-step budgets with learning curves, the batched
Q-learning, ``--track``, ``--steps`` and ``--save-agents`` (saved agents reload and act the
same), and resume."""

from __future__ import annotations

import json

import numpy as np
import pytest

import twocars
from agents import registry
from agents.base import Agent, check_declarations
from agents.tracks import TRACKS, Converged
from agents.training import draw_starts, train_online, training_config
from benchmarks import run as bench
from benchmarks.records import read_record, run_key, validate_record
from benchmarks.report import summarise_runs, tracks_table
from benchmarks.runner import RunSpec, execute
from benchmarks.scenarios import get_scenario
from benchmarks.suites import SUITES, plan

CFG = twocars.make_config()
SCENARIO = get_scenario("paper_1v1")


def _opponents():
    return SCENARIO.fixed_opponents(CFG, 20_000)


def test_the_learners_with_their_own_loop_declare_a_converged_budget():
    declared = {n: registry.agent_class(n).converged for n in registry.available()}
    assert {n for n, c in declared.items() if c is not None} == {
        "ppo",
        "facl_batched",
        "qlearning_batched",
    }
    for name, c in declared.items():
        if c is not None:
            assert c.env_steps >= 100_000 and c.measured and c.curve_every > 0, name
            registry.agent_class(name)(CFG, **c.hyperparameters)  # the settings build it


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("converged = 3", "converged must be an agents.tracks.Converged"),
        ("converged = Converged(10)", "converged needs training = 'own'"),
        ("benchmark_tracks = ('fast',)", "benchmark_tracks must be a tuple of"),
    ],
)
def test_a_wrong_track_declaration_is_an_error_when_the_class_is_defined(body, message):
    code = f"class Wrong(Agent):\n    name = 'wrong'\n    training = 'none'\n    {body}\n"
    with pytest.raises(TypeError, match=message):
        exec(code, {"Agent": Agent, "Converged": Converged})


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [({"env_steps": 0}, ValueError), ({"env_steps": 1.5}, TypeError),
     ({"env_steps": 10, "curve_points": -1}, ValueError),
     ({"env_steps": 10, "hyperparameters": 3}, TypeError)],
)  # fmt: skip
def test_a_converged_declaration_checks_its_fields(kwargs, error):
    with pytest.raises(error):
        Converged(**kwargs)


def test_training_rewards_change_only_the_reward_fields():
    assert training_config(CFG, {"reward_far": 20.0}).reward_far == 20.0
    assert training_config(CFG, None) is CFG
    with pytest.raises(ValueError, match="may change only"):
        training_config(CFG, {"pursuer_speed": 1.0})


@pytest.mark.parametrize("name", ["facl_batched", "qlearning_batched"])
def test_an_env_step_budget_stops_there_with_a_curve_that_changes_nothing(name):
    def fresh() -> Agent:
        agent = registry.make_agent(name, CFG, arenas=8)
        agent.seed(3)
        return agent

    calls = []

    def evaluate(agent: Agent) -> dict[str, float]:
        calls.append(agent.batch(np.zeros((2, len(twocars.observation.NAMES)))))
        return {"capture_rate": 0.5}

    watched, plain = fresh(), fresh()
    report = watched.train(0, _opponents(), seed=5, env_steps=3000, evaluate=evaluate,
                           evaluate_every=1000)  # fmt: skip
    other = plain.train(0, _opponents(), seed=5, env_steps=3000)
    assert 3000 <= report.env_steps < 3000 + 8 and report.env_steps == other.env_steps
    assert [p["env_steps"] // 1000 for p in report.curve] == [1, 2, 3] and len(calls) == 3
    assert all(p["wall_time_s"] <= report.wall_time_s for p in report.curve)
    assert report.games == other.games > 0
    learned, same = watched.arrays(), plain.arrays()
    assert list(learned) == list(same)
    for key in learned:  # the tables and counters: evaluating changed nothing
        np.testing.assert_array_equal(learned[key], same[key])


def test_batched_qlearning_is_reproducible_bit_for_bit_and_seeded():
    def trained(seed: int) -> np.ndarray:
        agent = registry.make_agent("qlearning_batched", CFG, arenas=16)
        agent.seed(seed)
        agent.train(60, _opponents(), seed=7)
        return agent.table

    first = trained(1)
    np.testing.assert_array_equal(first, trained(1))
    assert not np.array_equal(first, trained(2)) and np.any(first != 0)


def test_batched_qlearning_on_one_arena_is_the_online_update():
    """Greedy (epsilon 0) on one arena, both play the same games and take the same steps:
    the tables are equal."""
    starts = draw_starts(CFG, 6, 11)
    greedy = {"epsilon_start": 0.0, "epsilon_end": 0.0}
    online = registry.make_agent("qlearning", CFG, **greedy)
    train_online(online, CFG, 6, 0, _opponents(), starts=starts)
    batched = registry.make_agent("qlearning_batched", CFG, arenas=1, **greedy)
    batched.train(6, _opponents(), starts=starts)
    np.testing.assert_allclose(batched.table, online.table, rtol=0, atol=1e-12)
    assert np.any(online.table != 0)


def test_ppo_trains_for_env_steps_with_a_curve():
    agent = registry.make_agent(
        "ppo", CFG, n_envs=4, ppo_kwargs={"n_steps": 16, "batch_size": 32, "n_epochs": 1},
        obs_spans={"los_rate": 0.2}, rewards={"step_reward_weight": 0.0},
    )  # fmt: skip
    points = []
    report = agent.train(0, None, env_steps=128, evaluate=lambda a: points.append(1) or {},
                         evaluate_every=64)  # fmt: skip
    assert report.env_steps == 128 and [p["env_steps"] for p in report.curve] == [64, 128]
    assert agent.hyperparameters()["obs_spans"] == {"los_rate": 0.2}
    with pytest.raises(ValueError, match="obs_spans"):
        registry.make_agent("ppo", CFG, obs_spans={"nope": 1.0})


def test_the_suites_plan_both_tracks():
    default, _ = plan(SUITES["default"], "")
    converged = [s for s in default if s.track == "converged"]
    assert {s.scenario for s in converged} == {"paper_1v1"}
    assert {s.agent for s in converged} == {"ppo", "facl_batched", "qlearning_batched"}
    assert all(s.budget == registry.agent_class(s.agent).converged.env_steps for s in converged)
    assert default[: len(converged)] == converged  # the longest runs first
    assert not any(s.agent == "qlearning_batched" and s.track == "paper" for s in default)
    full, _ = plan(SUITES["full"], "")
    assert {s.scenario for s in full if s.track == "converged"} > {"paper_1v1", "classic_1v1"}
    assert len({s.seed for s in full}) == 10 and set(SUITES["full"].tracks) == set(TRACKS)
    order = [s.scenario for s in full]  # scenario by scenario: each one's runs together
    blocks = [name for k, name in enumerate(order) if k == 0 or order[k - 1] != name]
    assert len(blocks) == len(set(blocks)) and blocks[0] == "paper_1v1"
    assert blocks[-1] == "best_response"  # the exploited game, the longest runs, last
    first = [s.track for s in full if s.scenario == "classic_1v1"]
    assert first == sorted(first)  # "converged" before "paper" within a scenario
    quick, _ = plan(SUITES["quick"], "")
    assert {s.track for s in quick} == {"paper"}


def test_track_misuse_is_a_one_line_error(capsys):
    for argv, message in (
        (["--track", "fast"], "invalid choice"),
        (["--track", "paper", "--steps", "10"], "--steps sets the converged track's budget"),
        (["--steps", "0"], "--steps must be >= 1"),
        (["--suite", "paper", "--track", "converged"], "--track does not apply"),
    ):
        with pytest.raises(SystemExit):
            bench.main(argv)
        assert message in capsys.readouterr().err.strip().splitlines()[-1]


def test_list_shows_each_runs_track(capsys):
    bench.main(["--track", "paper", "--scenarios", "paper_1v1", "--list"])
    paper = capsys.readouterr().out
    assert "track=paper" in paper and "track=converged" not in paper
    bench.main(["--list"])
    both = capsys.readouterr().out
    assert "ppo__paper_1v1__seed0__converged  track=converged budget=" in both


def test_a_paper_track_key_is_the_key_before_tracks():
    spec = RunSpec("facl", "paper_1v1", 0, 10, 5)
    old = {k: v for k, v in spec.__dict__.items() if k != "track"}
    assert spec.key == run_key(old) != RunSpec("facl", "paper_1v1", 0, 10, 5, track="converged").key
    assert spec.run_id == "facl__paper_1v1__seed0"
    assert RunSpec("facl", "paper_1v1", 0, 10, 5, track="converged").run_id.endswith("__converged")
    with pytest.raises(ValueError, match="unknown track"):
        RunSpec("facl", "paper_1v1", 0, 10, 5, track="fast")


def test_a_converged_run_records_its_track_and_curve(tmp_path):
    spec = RunSpec("facl_batched", "paper_1v1", 0, 2000, 6, 1000, 4, str(tmp_path), "converged")
    record = execute(spec)
    assert record["status"] == "ok", record.get("traceback")
    assert record["spec"]["track"] == "converged" and record["metrics"]["env_steps"] >= 2000
    assert [p["env_steps"] // 1000 for p in record["training"]["curve"]] == [1, 2]
    validate_record(json.loads(json.dumps(record)))
    failed = execute(RunSpec("pn", "paper_1v1", 0, 100, 4, track="converged"))
    assert failed["status"] == "failed" and "fixed law" in failed["error"]


def test_track_steps_and_save_agents_from_the_command_line(tmp_path, monkeypatch, capsys):
    from benchmarks import runner

    trained: dict[str, Agent] = {}
    save = runner.save_agents

    def keep(folder, files):
        trained.update(files)
        return save(folder, files)

    monkeypatch.setattr(runner, "save_agents", keep)
    args = ["--agents", "facl_batched,qlearning_batched,pn", "--scenarios", "paper_1v1",
            "--seeds", "0", "--track", "converged", "--steps", "1500", "--out", str(tmp_path),
            "--executor", "serial", "--no-progress", "--save-agents"]  # fmt: skip
    records = bench.main(args)
    assert sorted(r["run_id"] for r in records) == [
        "facl_batched__paper_1v1__seed0__converged",
        "qlearning_batched__paper_1v1__seed0__converged",
    ]
    assert "pn x paper_1v1 (converged)" not in capsys.readouterr().out  # a fixed law: no run
    obs = np.random.default_rng(0).uniform(-1, 1, (50, len(twocars.observation.NAMES)))
    for r in records:
        assert r["agent_files"] == [f"{r['run_id']}.npz"]
        loaded = Agent.load(tmp_path / "agents" / r["agent_files"][0])
        np.testing.assert_array_equal(loaded.batch(obs), trained[r["agent_files"][0]].batch(obs))
        assert loaded.hyperparameters() == trained[r["agent_files"][0]].hyperparameters()
        assert (
            read_record(tmp_path / "runs" / f"{r['run_id']}.json")["spec"]["track"] == "converged"
        )
    plan_data = json.loads((tmp_path / "plan.json").read_text())
    assert (
        plan_data["suite_plan"]["tracks"] == ["converged"]
        and plan_data["suite_plan"]["steps"] == 1500
    )
    again = bench.main(
        ["--out", str(tmp_path), "--resume", "--executor", "serial", "--no-progress"]
    )
    assert [r["wall_time_s"] for r in again] == [r["wall_time_s"] for r in records]  # kept
    report = (tmp_path / "report.md").read_text()
    assert "| paper_1v1 | facl_batched | converged | 1 |" in report
    assert "## The two tracks compared: paper_1v1" in report


def test_a_paper_track_save_names_every_learner(tmp_path):
    record = execute(RunSpec("facl", "pursuit_2v1_independent", 0, 4, 4, cache=str(tmp_path)),
                     agents_dir=str(tmp_path / "agents"))  # fmt: skip
    run = "facl__pursuit_2v1_independent__seed0"
    assert record["agent_files"] == sorted([f"{run}.npz", f"{run}__pursuer_1.npz"])
    for name in record["agent_files"]:
        assert Agent.load(tmp_path / "agents" / name).name == "facl"


def test_the_tracks_table_puts_both_tracks_side_by_side():
    def record(agent: str, track: str, rate: float, trained: bool = True) -> dict:
        metrics = {"capture_rate": rate, "escape_rate": 0.0, "mean_capture_time": 4.0,
                   "mean_time_ratio": 1.01, "train_wall_time_s": 1.0, "env_steps": 100}  # fmt: skip
        spec = {"agent": agent, "scenario": "paper_1v1", "seed": 0, "track": track}
        training = {"games": 1, "env_steps": 100, "wall_time_s": 1.0, "curve": []}
        return {"spec": spec, "status": "ok", "metrics": metrics,
                "training": training if trained else None}  # fmt: skip

    rows = summarise_runs([record("ppo", "paper", 0.5), record("ppo", "converged", 0.97),
                           record("pn", "paper", 0.99, trained=False)])  # fmt: skip
    assert [(r["agent"], r["track"]) for r in rows] == [
        ("pn", "both"),
        ("ppo", "paper"),
        ("ppo", "converged"),
    ]
    table = tracks_table(rows, "paper_1v1")
    assert "| ppo | 0.500 | 1.0100 | 100 | 1.0 | 0.970 | 1.0100 | 100 | 1.0 |" in table
    assert "| pn | 0.990 |" in table and table.count("| pn | 0.990 |") == 1
    assert tracks_table(rows[:2], "paper_1v1") == ""  # no converged run: no table


def test_declarations_still_checked_for_every_agent():
    for name in registry.available():
        check_declarations(registry.agent_class(name))


@pytest.mark.slow
def test_plain_sb3_on_the_gymnasium_view_captures_as_often_as_pure_pursuit():
    """PPO with SB3's defaults on ``make_vec_env("twocars/Pursuer-v0", n_envs=8,
    env_kwargs={"normalize": True})`` for 300k steps (about 4 minutes on 2 busy cores;
    measured: 0.73 against pure pursuit's 0.67 on these 200 starts, seed 0)."""
    from benchmarks.plain_sb3 import measure

    result = measure(300_000, seed=0, n_eval=200)
    assert result["ppo_capture_rate"] >= result["pure_pursuit_capture_rate"]
