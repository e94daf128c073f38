"""The residual PPO agent (``baselines.ppo_residual``): PPO's correction added to a fixed
law, in acting, in training on batched arenas (``BatchedVecEnv(base=...)``) and on the
Gymnasium view (``twocars.wrappers.Corrections``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import twocars
from agents.base import Agent
from agents.registry import make_agent
from twocars.config import make_config
from twocars.observation import bounds
from twocars.policies import seek_target
from twocars.sb3 import BatchedVecEnv
from twocars.single_agent import SingleAgentView
from twocars.wrappers import Corrections

CFG = make_config()
SMALL = {
    "n_envs": 64,
    "vec_env": "batched",
    "ppo_kwargs": {"n_steps": 16, "batch_size": 512, "n_epochs": 1},
}


def _observations(n: int, seed: int = 0) -> np.ndarray:
    low, high = bounds(CFG)
    return (low + (high - low) * np.random.default_rng(seed).uniform(size=(n, len(low)))).astype(
        np.float32
    )


@pytest.fixture(scope="module")
def residual():
    agent = make_agent("ppo_residual", CFG, seed=0, **SMALL)
    agent.train(0, {"evader_0": seek_target(CFG)}, env_steps=1)  # one rollout and update
    return agent


def _set_correction(agent, bias: float) -> None:
    """PPO's mean action made the constant ``bias`` (its action layer's weights zeroed)."""
    layer = agent.model.policy.action_net
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.fill_(bias)


def test_a_zero_correction_is_the_law_and_a_correction_is_added_to_it(residual, tmp_path):
    pn = make_agent("pn", CFG)
    obs = _observations(256)
    path = tmp_path / "residual.npz"
    residual.save(path)
    try:
        _set_correction(residual, 0.0)
        assert np.array_equal(residual.batch(obs), pn.batch(obs))
        assert [residual.act(o) for o in obs[:16]] == [pn.act(o) for o in obs[:16]]
        _set_correction(residual, 0.25)
        expected = np.clip(pn.batch(obs) + np.float32(0.25), -1.0, 1.0)
        assert np.allclose(residual.batch(obs), expected, atol=1e-7)
        assert 0 < np.mean(residual.batch(obs) == 1.0) < 1  # clipped where pn + 0.25 > 1
    finally:
        loaded = Agent.load(path)  # the trained net back (the fixture is shared)
        residual.model.policy.load_state_dict(loaded.model.policy.state_dict())


def test_the_law_is_saved_by_name_and_rebuilt(residual, tmp_path):
    agent = make_agent("ppo_residual", CFG, base="pn", base_kwargs={"gain": 4.0}, **SMALL)
    assert agent.law.gain == 4.0
    residual.save(tmp_path / "r.npz")
    loaded = Agent.load(tmp_path / "r.npz")
    assert loaded.hyperparameters()["base"] == "pn" and type(loaded.law) is type(residual.law)
    obs = _observations(64, seed=1)
    assert np.array_equal(loaded.batch(obs), residual.batch(obs))


def test_bad_laws_are_refused():
    with pytest.raises(ValueError, match="fixed law"):
        make_agent("ppo_residual", CFG, base="facl")  # a learner, not a law
    with pytest.raises(TypeError, match="agent's name"):
        make_agent("ppo_residual", CFG, base=3)
    with pytest.raises(TypeError, match="batch"):
        BatchedVecEnv(4, CFG, base=lambda obs: 0.0)


def test_batched_training_games_steer_the_law_plus_the_action():
    pn = make_agent("pn", CFG)
    starts = [twocars.PAPER_TEST_START] * 3
    corrected = BatchedVecEnv(8, CFG, seed=3, base=pn, starts=starts)
    plain = BatchedVecEnv(8, CFG, seed=3, starts=starts)
    obs_c, obs_p = corrected.reset(), plain.reset()
    rng = np.random.default_rng(0)
    finished = 0
    for _ in range(150):  # through captures and restarts
        action = rng.uniform(-0.5, 0.5, (8, 1)).astype(np.float32)
        steer = np.clip(pn.batch(obs_p) + action[:, 0], -1, 1)
        obs_c, r_c, done_c, _ = corrected.step(action)
        obs_p, r_p, done_p, _ = plain.step(steer.reshape(8, 1))
        assert np.array_equal(obs_c, obs_p) and np.array_equal(r_c, r_p)
        assert np.array_equal(done_c, done_p)
        finished += int(done_p.sum())
    assert finished >= 8  # every arena restarted at least once on the way


def test_the_gymnasium_view_steers_the_law_plus_the_action():
    pn = make_agent("pn", CFG)
    corrected = Corrections(SingleAgentView("pursuer_0", config=CFG), pn)
    plain = SingleAgentView("pursuer_0", config=CFG)
    obs_c, _ = corrected.reset(seed=5)
    obs_p, _ = plain.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(400):
        action = rng.uniform(-0.5, 0.5, 1).astype(np.float32)
        steer = np.clip(pn.act(obs_p) + action.astype(np.float64), -1, 1).astype(np.float32)
        obs_c, r_c, term_c, trunc_c, _ = corrected.step(action)
        obs_p, r_p, term_p, trunc_p, _ = plain.step(steer)
        assert np.array_equal(obs_c, obs_p) and r_c == r_p
        if term_p or trunc_p:
            assert (term_c, trunc_c) == (term_p, trunc_p)
            obs_c, _ = corrected.reset()
            obs_p, _ = plain.reset()
    with pytest.raises(RuntimeError, match="before reset"):
        Corrections(SingleAgentView("pursuer_0", config=CFG), pn).step(np.zeros(1, np.float32))
