"""The paper suite over seeds (tiny budgets) and the FACL terminal handling (Eq. 14)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import twocars
from agents.base import Agent
from agents.facl import FACL, FACLParams
from benchmarks import paper


def _pair(terminal: str) -> tuple[FACL, FACL]:
    cfg = twocars.make_config()
    return (
        FACL(cfg, seed=0, terminal=terminal, critic_games=0),
        FACL(cfg, seed=0, terminal=terminal, critic_games=0),
    )


def _step(agent: FACL, terminated: bool) -> None:
    obs = np.zeros(twocars.observation.SIZE)
    nxt = np.zeros(twocars.observation.SIZE)
    i, j = twocars.observation.index("eps", "eps_dot")
    obs[i], obs[j] = 0.3, 0.2
    nxt[i], nxt[j] = 0.1, -0.1
    agent.zeta = [0.5 + 0.01 * k for k in range(len(agent.zeta))]  # V(k+1) != 0
    agent.begin_game()
    action = agent.act(obs, explore=True)
    agent.learn(obs, action, 1.0, nxt, terminated, False)


def test_the_two_terminal_handlings_differ_exactly_in_the_final_steps_target():
    cfg = twocars.make_config()
    for terminated in (False, True):
        tables = {}
        for terminal in ("bootstrap", "zero"):
            a = FACL(cfg, seed=0, terminal=terminal, critic_games=0)
            _step(a, terminated)
            tables[terminal] = (a.critic_table, a.actor_table)
        same = all(
            np.array_equal(x, y) for x, y in zip(tables["bootstrap"], tables["zero"], strict=True)
        )
        assert same == (not terminated)  # only the game's last step differs
    # at the final step the difference is gamma V(k+1) in Delta: alpha gamma V(k+1) phi_l
    b, z = FACL(cfg, seed=0, critic_games=0), FACL(cfg, seed=0, terminal="zero", critic_games=0)
    _step(b, True)
    _step(z, True)
    probe = FACL(cfg, seed=0)
    probe.zeta = [0.5 + 0.01 * k for k in range(len(probe.zeta))]
    nxt = np.zeros(twocars.observation.SIZE)
    i, j = twocars.observation.index("eps", "eps_dot")
    nxt[i], nxt[j] = 0.1, -0.1
    obs = np.zeros(twocars.observation.SIZE)
    obs[i], obs[j] = 0.3, 0.2
    v_next = probe.value(nxt)
    rules, phi = probe._rules(obs)
    expected = np.zeros(len(probe.zeta))
    for r, f in zip(rules, phi, strict=True):
        expected[r] = b.params.alpha * b.params.gamma * v_next * f
    assert np.allclose((b.critic_table - z.critic_table).ravel(), expected)


def test_terminal_is_a_checked_saved_hyperparameter(tmp_path):
    cfg = twocars.make_config()
    assert FACLParams().terminal == "bootstrap" and FACLParams().sigma == 1.0
    with pytest.raises(ValueError, match="terminal must be one of"):
        FACL(cfg, terminal="nope")
    with pytest.raises((TypeError, ValueError)):
        FACL(cfg, terminal=0)
    a = FACL(cfg, terminal="zero", sigma=0.5)
    a.save(tmp_path / "a.npz")
    b = Agent.load(tmp_path / "a.npz")
    assert isinstance(b, FACL) and b.params.terminal == "zero" and b.params.sigma == 0.5


def test_paper_suite_reports_every_seed_and_saves_its_agents(tmp_path):
    r = paper.run(tmp_path, n_eval=30, seeds=(0, 1), games=20, progress=False, workers=1)
    assert r["seeds"] == [0, 1]
    for name in paper.LEARNERS:
        assert [row["seed"] for row in r["per_seed"][name]] == [0, 1]
        for row in r["per_seed"][name]:
            ts = row["evaluation"]["test_start"]
            assert len(ts["point"]) == 2 and ts["outcome"]
            assert row["evaluation"]["games"] == 30 and row["training"]["games"] == 20
        sp = r["spread"][name]
        assert sp["seeds"] == 2 and 0 <= sp["hits"] <= 2
        assert sp["capture_rate"]["min"] <= sp["capture_rate"]["mean"] <= sp["capture_rate"]["max"]
        for seed in (0, 1):
            agent = Agent.load(tmp_path / f"{name}_seed{seed}.npz")
            assert isinstance(agent, FACL) and agent.name == name
            assert agent.games_played == 20
            table = r["per_seed"][name][seed]["table"]
            assert np.array_equal(agent.actor_table, np.array(table))
    with open(tmp_path / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == paper.SUMMARY_COLUMNS
    learned = [(row["controller"], row["seed"]) for row in rows if row["seed"]]
    assert learned == [(n, s) for n in paper.LEARNERS for s in ("0", "1")]
    fixed = {row["controller"] for row in rows if not row["seed"]}
    assert "Table 4 (the paper's learned table)" in fixed and "optimal" in fixed
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["spread"]["facl"]["seeds"] == 2
    t4 = saved["evaluation"]["Table 4 (the paper's learned table)"]["test_start"]
    assert t4["outcome"] == "captured" and t4["point"] == pytest.approx([150.1, 112.0], abs=0.1)
    text = (tmp_path / "report.md").read_text()
    assert "| facl | 1 |" in text and "within 10 px" in text


def test_sensitivity_table_shape(tmp_path):
    r = paper.sensitivity(
        tmp_path,
        seeds=(0, 1),
        sigmas=(0.2, 1.0),
        n_eval=10,
        games=12,
        workers=1,
        progress=False,
    )
    assert [(row["sigma"], row["terminal"]) for row in r["rows"]] == [
        (0.2, "bootstrap"),
        (0.2, "zero"),
        (1.0, "bootstrap"),
        (1.0, "zero"),
    ]
    assert all(row["seeds"] == 2 and 0 <= row["hits"] <= 2 for row in r["rows"])
    md = (tmp_path / "sensitivity.md").read_text()
    assert md.count("\n") == 2 + 4 and "bootstrapped (as written)" in md
    assert json.loads((tmp_path / "sensitivity.json").read_text())["rows"]


def test_parse_seeds():
    assert paper.parse_seeds("1-3,7") == (1, 2, 3, 7)
    with pytest.raises(ValueError):
        paper.parse_seeds("1,1")
