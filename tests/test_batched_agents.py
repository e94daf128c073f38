"""Agents on batched arenas: array versions of the policies, the batched fuzzy actor-critic,
PPO trained on batched arenas, batched evaluation."""

from __future__ import annotations

import numpy as np
import pytest

import twocars
from agents.base import Agent
from agents.facl import FACL
from agents.facl_batched import BatchedFACL
from agents.registry import make_agent
from baselines.optimal import capturable
from benchmarks.evaluate import evaluation_starts, play, play_games, summarise
from twocars.policies import seek_target

CFG = twocars.make_config()
FAITHFUL = {"inputs": ("eps", "eps_dot"), "spans": ((-2.0, 2.0), (-1.5, 1.5)), "initial": "table3"}


def _observations(n_games: int = 30) -> np.ndarray:
    env, rng, rows = twocars.parallel_env(config=CFG), np.random.default_rng(0), []
    for k in range(n_games):
        obs, _ = env.reset(seed=k)
        while env.agents:
            rows.append(obs["pursuer_0"])
            obs, *_ = env.step({a: rng.uniform(-1, 1, (1,)).astype(np.float32) for a in env.agents})
            if "pursuer_0" not in obs:
                break
    return np.array(rows)


@pytest.mark.parametrize("name", ["facl", "facl_improved", "facl_batched", "qlearning"])
def test_array_version_equals_act_row_by_row(name):
    agent = make_agent(name, CFG)
    rng = np.random.default_rng(1)
    if name == "qlearning":  # a table with structure, ties included
        agent.q = np.round(rng.normal(size=np.shape(agent.q)), 1).tolist()
    else:
        agent.chi = rng.normal(size=len(agent.chi)).tolist()
    obs = _observations()
    assert len(obs) > 500
    assert np.array_equal(agent.batch(obs), [agent.act(o) for o in obs])


@pytest.mark.parametrize("terminal", ["bootstrap", "zero"])
def test_batched_update_is_the_online_rule_for_one_transition(terminal):
    obs = _observations(3)
    same = {"critic_games": 0, "sigma": 0.2, "terminal": terminal}
    online, batched = FACL(CFG, **same), BatchedFACL(CFG, **same, **FAITHFUL)
    rng = np.random.default_rng(2)
    table = rng.normal(size=len(online.chi)).tolist()
    online.chi, batched.chi = list(table), list(table)
    for k in range(40):
        o, o_next, action = obs[k], obs[k + 1], float(rng.uniform(-1, 1))
        done = k % 10 == 9  # some game ends: the terminal handling applies
        online.begin_game()  # the noise is then action - u(obs), as the batched update's
        noise = action - batched.output(o)
        r = online._eq45(o, o_next)
        online.learn(o, action, 0.0, o_next, done, False)
        batched.update(o[None], np.array([noise]), np.array([r]), o_next[None], np.array([done]))
        assert np.allclose(batched.zeta, online.zeta, atol=1e-12)
        assert np.allclose(batched.chi, online.chi, atol=1e-12)


def test_many_games_on_the_same_rules_take_one_games_full_step():
    agent = BatchedFACL(CFG, critic_games=0)
    obs = _observations(2)[:1].repeat(8, axis=0)  # eight games in the same state
    agent.update(obs, np.zeros(8), np.ones(8), obs, np.ones(8, dtype=bool))  # Delta = 1
    rules, phi = agent.rules_batch(obs[:1])
    alpha = agent.params.alpha
    expected = alpha * 8 * phi[0] / np.maximum(8 * phi[0], 1.0)  # sum / max(1, sum phi)
    assert np.allclose(np.asarray(agent.zeta)[rules[0]], expected)
    assert max(agent.zeta) <= alpha + 1e-12  # a plain sum would step 8 * alpha * phi


@pytest.fixture(scope="module")
def starts():
    return (
        evaluation_starts(CFG, 200, seed=1, accept=capturable),
        evaluation_starts(CFG, 40, seed=11, accept=capturable),
    )


def test_batched_facl_improves_over_table_3(starts):
    train, evaluation = starts
    evader = {"evader_0": seek_target(CFG)}
    before = BatchedFACL(CFG, seed=0, **FAITHFUL)
    rate0 = summarise(play(CFG, {"pursuer_0": before, **evader}, evaluation), ["evader_0"])
    agent = BatchedFACL(CFG, seed=0, arenas=16, critic_games=20, games=180, **FAITHFUL)
    report = agent.train(200, evader, starts=train)
    assert report.games == 200 and sum(report.outcomes.values()) == 200
    rate1 = summarise(play(CFG, {"pursuer_0": agent, **evader}, evaluation), ["evader_0"])
    assert rate1["capture_rate"] >= rate0["capture_rate"] + 0.1


def test_batched_facl_is_reproducible_and_saves(starts, tmp_path):
    train, _ = starts
    evader = {"evader_0": seek_target(CFG)}

    def trained(seed: int) -> BatchedFACL:
        agent = BatchedFACL(CFG, seed=seed, arenas=8)
        agent.set_budget(60)
        agent.train(60, evader, starts=train)
        return agent

    a, b, c = trained(0), trained(0), trained(1)
    assert a.chi == b.chi and a.zeta == b.zeta
    assert a.chi != c.chi
    a.save(tmp_path / "a.npz")
    loaded = Agent.load(tmp_path / "a.npz")
    assert isinstance(loaded, BatchedFACL) and loaded.arenas == 8
    obs = _observations(3)
    assert np.array_equal(loaded.batch(obs), a.batch(obs))


def test_batched_facl_errors():
    with pytest.raises(ValueError, match="arenas"):
        BatchedFACL(CFG, arenas=0)
    with pytest.raises(ValueError, match="evader_0"):
        BatchedFACL(CFG).train(4, {})
    assert BatchedFACL.unsupported(twocars.make_config("experiment"), "pursuer")


def test_play_picks_batched_arenas_with_the_same_outcomes(starts, monkeypatch):
    import benchmarks.evaluate as evaluate

    _, evaluation = starts
    agent = make_agent("facl_improved", CFG)
    policies = {"pursuer_0": agent, "evader_0": seek_target(CFG)}
    batched_games, calls = evaluate.play_games_batched, []
    monkeypatch.setattr(
        evaluate, "play_games_batched", lambda *a: calls.append(a) or batched_games(*a)
    )
    batched, single = play(CFG, policies, evaluation), play_games(CFG, policies, evaluation)
    assert len(calls) == 1  # play did batch
    for s, b in zip(single, batched, strict=True):
        one, many = s["outcomes"]["evader_0"], b["outcomes"]["evader_0"]
        assert one["outcome"] == many["outcome"] and one["time"] == pytest.approx(many["time"])
        assert one["point"] == pytest.approx(many["point"])
        assert s["steps"] == b["steps"]


def test_ppo_trains_on_batched_arenas_and_acts_in_batches():
    agent = make_agent("ppo", CFG, n_envs=32, ppo_kwargs={"n_steps": 16, "batch_size": 64})
    assert agent.vec_env == "batched"  # "auto" from 32 envs on
    assert make_agent("ppo", CFG).vec_env == "dummy"  # 8 envs: the faster one there
    agent.seed(0)
    report = agent.train(8, {"evader_0": seek_target(CFG)}, starts=[twocars.PAPER_TEST_START] * 32)
    assert report.env_steps >= 512
    obs = _observations(2)
    assert np.allclose(agent.batch(obs), [agent.act(o) for o in obs], atol=1e-6)
    assert make_agent("ppo", twocars.make_config("experiment")).vec_env == "dummy"
