"""Q-learning, PPO, learning evaders and N-player games: smoke runs and measured improvement."""

from __future__ import annotations

import numpy as np
import pytest

import twocars
from agents.base import Agent, AgentFileError
from agents.registry import make_agent
from agents.training import draw_starts, train_online
from baselines.optimal import capturable
from baselines.ppo import PPOAgent
from baselines.qlearning import QLearning
from benchmarks.evaluate import play_games, summarise
from twocars.observation import SIZE
from twocars.policies import seek_target

CFG = twocars.make_config()


@pytest.fixture(scope="module")
def capturable_starts():
    return {
        "train": draw_starts(CFG, 300, seed=21, start_filter=capturable),
        "eval": draw_starts(CFG, 40, seed=22, start_filter=capturable),
    }


def capture_rate(config, policies, starts, evaders=("evader_0",)):
    return summarise(play_games(config, policies, starts), list(evaders))


def test_qlearning_discretisation_and_validation():
    q = QLearning(CFG, bins=5)
    obs = np.zeros(SIZE, np.float32)
    assert q.state(obs) == 2 * 5 + 2  # the middle cell of each input
    obs[0], obs[1] = -99.0, 99.0
    assert q.state(obs) == 0 * 5 + 4  # clipped into the end cells
    with pytest.raises(ValueError, match="unknown Q-learning hyper-parameters"):
        QLearning(CFG, bin=5)
    with pytest.raises(ValueError, match="bins"):
        QLearning(CFG, bins=0)


def test_qlearning_learns_and_saves(tmp_path, capturable_starts):
    agent = QLearning(CFG, seed=0)
    before = capture_rate(
        CFG, {"pursuer_0": agent, "evader_0": seek_target(CFG)}, capturable_starts["eval"]
    )
    agent.set_budget(900)
    starts = capturable_starts["train"] * 3  # three passes over the training starts
    train_online(agent, CFG, 900, 0, {"evader_0": seek_target(CFG)}, starts=starts)
    after = capture_rate(
        CFG, {"pursuer_0": agent, "evader_0": seek_target(CFG)}, capturable_starts["eval"]
    )
    assert after["capture_rate"] > before["capture_rate"] + 0.1
    agent.save(tmp_path / "q.npz")
    loaded = Agent.load(tmp_path / "q.npz")
    assert isinstance(loaded, QLearning) and np.array_equal(loaded.table, agent.table)


def test_ppo_trains_improves_saves_and_loads(tmp_path, capturable_starts):
    untrained = PPOAgent(CFG, seed=0)
    untrained.train(
        0, {"evader_0": seek_target(CFG)}, starts=capturable_starts["train"]
    )  # one rollout
    base = capture_rate(
        CFG, {"pursuer_0": untrained, "evader_0": seek_target(CFG)}, capturable_starts["eval"]
    )
    agent = PPOAgent(CFG, seed=0)
    report = agent.train(300, {"evader_0": seek_target(CFG)}, starts=capturable_starts["train"])
    assert report.env_steps >= 300 * 65
    trained = capture_rate(
        CFG, {"pursuer_0": agent, "evader_0": seek_target(CFG)}, capturable_starts["eval"]
    )
    assert trained["capture_rate"] > base["capture_rate"]
    agent.save(tmp_path / "ppo.npz")
    loaded = PPOAgent.load(tmp_path / "ppo.npz")
    obs, _ = twocars.parallel_env().reset(options={"initial_state": "paper_test"})
    assert loaded.act(obs["pursuer_0"]) == agent.act(obs["pursuer_0"])
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(AgentFileError):
        PPOAgent.load(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="one car"):
        PPOAgent(CFG.replace(n_pursuers=2))


def test_a_learned_evader_escapes_more_than_the_scripted_one(capturable_starts):
    pursuer = make_agent("pn", CFG)
    evader = make_agent("facl", CFG, role="evader")
    evader.seed(0)
    scripted = capture_rate(
        CFG, {"pursuer_0": pursuer, "evader_0": seek_target(CFG)}, capturable_starts["eval"]
    )
    train_online(evader, CFG, 300, 0, {"pursuer_0": pursuer}, starts=capturable_starts["train"])
    learned = capture_rate(
        CFG, {"pursuer_0": pursuer, "evader_0": evader}, capturable_starts["eval"]
    )
    assert learned["capture_rate"] < scripted["capture_rate"]
    assert learned["escape_rate"] >= scripted["escape_rate"]


def test_both_sides_learning_at_once(capturable_starts):
    pursuer, evader = make_agent("facl", CFG), make_agent("facl", CFG, role="evader")
    pursuer.seed(1)
    evader.seed(2)
    pursuer.set_budget(40)
    evader.set_budget(40)
    before = evader.actor_table.copy()
    report = train_online(
        pursuer, CFG, 40, 0, {}, starts=capturable_starts["train"], co_learners={"evader_0": evader}
    )
    assert report.games == 40 and not np.array_equal(before, evader.actor_table)
    assert np.abs(pursuer.critic_table).sum() > 0


@pytest.mark.parametrize("n_p, n_e", [(2, 1), (3, 2)])
def test_shared_parameters_in_n_player_games(n_p, n_e):
    cfg = CFG.replace(n_pursuers=n_p, n_evaders=n_e)
    starts = draw_starts(cfg, 30, seed=5)
    evaders = [f"evader_{i}" for i in range(n_e)]
    law = {e: seek_target(cfg) for e in evaders}
    agent = make_agent("facl_improved", cfg)
    agent.seed(0)
    report = train_online(agent, cfg, 30, 0, law, starts=starts)
    assert report.games == 30 and sum(report.outcomes.values()) >= 30
    policies = {**law, **{f"pursuer_{i}": agent for i in range(n_p)}}
    result = capture_rate(cfg, policies, starts[:10], evaders)
    assert 0.0 <= result["capture_rate"] <= 1.0
