"""Agents declare what they can do (training, batched acting, what they need of the opponent,
the sides benchmarked), one registration mechanism, and a new agent is one module."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import twocars
from agents import registry
from agents.base import OPPONENT_NEEDS, ROLES, TRAINING, Agent, check_declarations
from benchmarks.runner import compatible
from benchmarks.scenarios import get_scenario
from benchmarks.suites import SUITES, plan

CFG = twocars.make_config()
ROOT = Path(__file__).resolve().parent.parent


def test_every_registered_agent_declares_valid_capabilities():
    for name in registry.available():
        cls = registry.agent_class(name)
        assert cls.name == name and cls.training in TRAINING and isinstance(cls.batched, bool)
        assert cls.needs_opponent in OPPONENT_NEEDS and set(cls.benchmark_roles) <= set(ROLES)
        check_declarations(cls)
    declared = {n: registry.agent_class(n).training for n in registry.available()}
    assert {k: declared[k] for k in ("facl", "qlearning", "facl_batched", "ppo", "pn")} == {
        "facl": "online",
        "qlearning": "online",
        "facl_batched": "own",
        "ppo": "own",
        "pn": "none",
    }
    assert registry.agent_class("optimal").needs_opponent == "scripted"
    assert (
        not registry.agent_class("optimal").batched and not registry.agent_class("swerve").batched
    )


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("training = 'sometimes'", "training must be one of"),
        ("training = 'own'", "declares 'train' but does not implement it"),
        ("training = 'online'", "declares 'learn' but does not implement it"),
        ("batched = True", "declares 'batch' but does not implement it"),
        ("batched = 1", "batched must be a bool"),
        ("needs_opponent = 'nice'", "needs_opponent must be one of"),
        ("benchmark_roles = ('referee',)", "benchmark_roles must be a tuple of"),
        ("benchmark_roles = 'pursuer'", "benchmark_roles must be a tuple of"),
    ],
)
def test_a_wrong_declaration_is_an_error_when_the_class_is_defined(body, message):
    code = f"class Wrong(Agent):\n    name = 'wrong'\n    {body}\n"
    with pytest.raises(TypeError, match=message):
        exec(code, {"Agent": Agent})


def test_batched_agents_batch_as_they_act_row_by_row():
    env, rng, rows = twocars.parallel_env(config=CFG), np.random.default_rng(0), []
    for k in range(6):
        obs, _ = env.reset(seed=k)
        while env.agents:
            rows.append(obs["pursuer_0"])
            obs, *_ = env.step({a: rng.uniform(-1, 1, (1,)).astype(np.float32) for a in env.agents})
    obs = np.array(rows)
    checked = []
    for name in registry.available():
        if not registry.agent_class(name).batched or registry.agent_class(name).training == "own":
            continue  # the agents training in their own loop have no policy before it
        agent = registry.make_agent(name, CFG)
        assert np.array_equal(agent.batch(obs), [agent.act(o) for o in obs]), name
        checked.append(name)
    assert {"facl", "qlearning", "pn", "pure_pursuit", "seek_target", "flee"} <= set(checked)
    swerve = registry.make_agent("swerve", CFG, role="evader")  # not batched: row by row
    assert np.array_equal(swerve.batch(obs[:50]), [swerve.act(o) for o in obs[:50]])


def test_register_is_the_one_mechanism(monkeypatch):
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))

    @registry.register
    class Bare(Agent):
        name = "bare_test_agent"

    @registry.register("unnamed_test_agent")
    class Unnamed(Agent):
        pass

    assert registry.agent_class("bare_test_agent") is Bare
    assert registry.agent_class("unnamed_test_agent") is Unnamed
    assert Unnamed.name == "unnamed_test_agent"  # what its files' headers will say
    with pytest.raises(ValueError, match="whose name is 'bare_test_agent'"):
        registry.register("another_name")(Bare)
    with pytest.raises(ValueError, match="already registered"):

        @registry.register("bare_test_agent")
        class Impostor(Agent):
            name = "bare_test_agent"

    with pytest.raises(ValueError, match="has no name"):

        @registry.register
        class Nameless(Agent):
            pass

    source = (ROOT / "agents" / "registry.py").read_text()
    assert "agents.facl:FACL" not in source  # no second list of names


def test_a_new_agent_is_one_module_picked_up_by_the_suites(tmp_path, monkeypatch):
    """A package's module with a @register-ed class declaring benchmark_roles: no other edit,
    and the suites run it (where its declarations allow)."""
    package = tmp_path / "twocars_test_agents"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "straight.py").write_text(
        "from agents.base import Agent\n"
        "from agents.registry import register\n\n\n"
        "@register\n"
        "class Straight(Agent):\n"
        "    name = 'straight_test'\n"
        "    batched = True\n"
        "    benchmark_roles = ('pursuer',)\n\n"
        "    def act(self, obs, explore=False):\n"
        "        return 0.0\n\n"
        "    def batch(self, obs):\n"
        "        return obs[:, 0] * 0.0\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_MODULES", [])
    monkeypatch.setattr(registry, "PACKAGES", (*registry.PACKAGES, "twocars_test_agents"))
    try:
        _suites_pick_up_straight()
    finally:
        for module in ("twocars_test_agents.straight", "twocars_test_agents"):
            sys.modules.pop(module, None)


def _suites_pick_up_straight() -> None:
    assert "straight_test" in registry.available()
    assert "straight_test" in registry.benchmarked("pursuer")
    assert "straight_test" not in registry.benchmarked("evader")
    runs, skipped = plan(SUITES["quick"], "")
    planned = {(r.agent, r.scenario) for r in runs}
    assert {("straight_test", "paper_1v1"), ("straight_test", "classic_1v1")} <= planned
    assert "straight_test x pursuit_2v1_independent: a fixed law" in "\n".join(skipped)
    for name in ("seek_target", "swerve", "flee"):  # scripted opponents: not benchmarked
        assert name not in {r.agent for r in runs}


def test_compatibility_comes_from_declarations():
    assert compatible("optimal", get_scenario("learning_evader")) == (
        "plans against the scripted evader's known path"
    )
    assert compatible("optimal", get_scenario("paper_1v1_swerve")) is None  # scripted: it plays
    assert "train alike" in compatible("pn", get_scenario("ppo_self_play"))
    assert "train alike" in compatible("ppo", get_scenario("learning_evader"))
    assert compatible("pn", get_scenario("learning_evader")) is None  # only the evader learns
    assert "own loop" in compatible("facl_batched", get_scenario("pursuit_2v1_independent"))
