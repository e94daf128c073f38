"""What the ecosystem's clients need of the env (TorchRL, BenchMARL, Tianshou, AgileRL, RLlib,
SuperSuit): one info schema on every step, finished agents' actions ignored, the global
state, finished agents kept in the game on request. Runs without any client installed."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import steer
from pettingzoo.test import parallel_api_test, state_test

import twocars
from twocars.outcomes import OUTCOMES, PLAYING, outcome_code
from twocars.wrappers import DiscreteSteering, DiscreteSteeringAEC, DiscreteSteeringParallel

SIZES = [{}, {"n_pursuers": 2}, {"n_pursuers": 3, "n_evaders": 2}, {"target": None}]
SCHEMA = {"pose": (np.float64, (3,)), "outcome": (int, ()), "time": (float, ()),
          "point": (np.float64, (2,))}  # fmt: skip


def _check_info(info: dict) -> None:
    assert set(info) == set(SCHEMA)
    for key, (kind, shape) in SCHEMA.items():
        value = info[key]
        if shape:
            assert isinstance(value, np.ndarray) and value.dtype == kind and value.shape == shape
            assert np.isfinite(value).all()  # no NaN: Tianshou's buffer refuses them
        else:
            assert type(value) is kind, (key, type(value))


def _random_games(env, games: int, seed: int):
    rng = np.random.default_rng(seed)
    for game in range(games):
        obs, infos = env.reset(seed=seed + game)
        yield obs, None, None, None, infos
        while env.agents:
            actions = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents}
            yield env.step(actions)


@pytest.mark.parametrize("kwargs", SIZES)
def test_every_info_has_the_same_keys_and_types_over_whole_games(kwargs):
    env = twocars.parallel_env(**kwargs)
    ends = set()
    for obs, _, terms, truncs, infos in _random_games(env, 6, seed=1):
        assert set(infos) == set(obs)
        for agent, info in infos.items():
            _check_info(info)
            done = terms is not None and (terms[agent] or truncs[agent])
            assert (info["outcome"] != PLAYING) == done
            if done:
                ends.add(OUTCOMES[info["outcome"]])
    assert ends  # games ended, with codes that have names


def test_a_capture_reports_its_code_time_and_interception_point():
    env = twocars.parallel_env()
    start = {"pursuer_0": (50.0, 100.0, 0.0), "evader_0": (58.0, 100.0, 0.0)}
    env.reset(options={"initial_state": start})
    _, _, terms, _, infos = env.step({a: steer(0.0) for a in env.agents})
    assert terms == {"pursuer_0": True, "evader_0": True}
    for info in infos.values():
        assert info["outcome"] == outcome_code("captured") == twocars.OUTCOMES.index("captured")
        assert info["time"] == pytest.approx(0.09)
        np.testing.assert_allclose(info["point"], infos["evader_0"]["pose"][:2])


def test_actions_for_finished_agents_are_ignored_and_bad_ones_still_raise():
    env = twocars.parallel_env(n_pursuers=3, n_evaders=2)
    everyone = env.possible_agents
    rng = np.random.default_rng(0)
    finished_seen = False
    for game in range(20):
        env.reset(seed=game)
        while env.agents:
            finished_seen |= len(env.agents) < len(everyone)
            actions = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in everyone}
            env.step(actions)  # actions for every car, playing or not, as AgileRL sends
    assert finished_seen
    with pytest.raises(ValueError, match="unknown agent 'pursuer_9'"):
        env.reset(seed=0)
        env.step({**{a: steer(0.0) for a in env.agents}, "pursuer_9": steer(0.0)})


@pytest.mark.parametrize("kwargs", SIZES)
def test_state_is_in_its_space_and_passes_pettingzoos_state_test(kwargs):
    env = twocars.parallel_env(**kwargs)
    for *_, _infos in _random_games(env, 3, seed=2):
        state = env.state()
        assert env.state_space.contains(state), state
    n = len(env.possible_agents)
    assert env.state_space.shape == (4 * n + (0 if kwargs.get("target", 1) is None else 2),)
    alive = env.state()[3 : 4 * n : 4]
    assert alive.sum() == len(env.agents) == 0  # the game is over: no car alive
    env.reset(seed=0)
    np.testing.assert_array_equal(env.state()[3 : 4 * n : 4], np.ones(n, np.float32))
    state_test(twocars.env(**kwargs), twocars.parallel_env(**kwargs))


@pytest.mark.parametrize("kwargs", SIZES[1:])
def test_kept_finished_agents_stay_until_the_game_ends(kwargs):
    env = twocars.parallel_env(finished_agents="keep", **kwargs)
    everyone = env.possible_agents
    rng = np.random.default_rng(3)
    early = 0
    for game in range(10):
        env.reset(seed=game)
        ended: dict[str, dict] = {}
        while env.agents:
            assert env.agents == everyone
            actions = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in everyone}
            obs, rewards, terms, truncs, infos = env.step(actions)
            assert set(obs) == set(rewards) == set(terms) == set(truncs) == set(infos)
            assert set(obs) == set(everyone)
            over = not env.agents
            for a in everyone:
                _check_info(infos[a])
                if a in ended:  # finished in an earlier step: zeros, no reward, its end
                    early += 1
                    assert not obs[a].any() and rewards[a] == 0.0
                    assert infos[a]["outcome"] == ended[a]["outcome"] != PLAYING
                elif infos[a]["outcome"] != PLAYING:
                    ended[a] = infos[a]
                assert (terms[a] or truncs[a]) == over  # done flags only at the game's end
            if over:  # one flag for all: truncated on a time out, else terminated
                timed_out = any(infos[a]["outcome"] == outcome_code("time_out") for a in infos)
                assert all(truncs[a] == timed_out and terms[a] != timed_out for a in everyone)
    if kwargs.get("n_evaders", 1) > 1:
        assert early > 0  # some cars finished before their game did
    parallel_api_test(twocars.parallel_env(finished_agents="keep", **kwargs), num_cycles=300)


def test_keeping_finished_agents_plays_the_same_game():
    """Keeping finished cars changes what they report, not the game."""
    removed = twocars.parallel_env(n_pursuers=3, n_evaders=2)
    kept = twocars.parallel_env(n_pursuers=3, n_evaders=2, finished_agents="keep")
    for seed in range(5):
        a, _ = removed.reset(seed=seed)
        b, _ = kept.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while removed.agents:
            actions = {x: rng.uniform(-1, 1, 1).astype(np.float32) for x in kept.agents}
            a, ra, *_ = removed.step({x: actions[x] for x in removed.agents})
            b, rb, *_ = kept.step(actions)
            for x in a:
                np.testing.assert_array_equal(a[x], b[x])
                assert ra[x] == rb[x]
        assert not kept.agents


def test_finished_agents_option_is_checked():
    with pytest.raises(ValueError, match="finished_agents must be one of"):
        twocars.parallel_env(finished_agents="zombie")


def test_render_takes_the_argument_rllib_passes():
    env = twocars.parallel_env()
    env.reset(seed=0)
    assert env.render("human") is None  # no render_mode: nothing drawn, no TypeError


def test_discrete_steering_wraps_every_kind_of_env():
    parallel = DiscreteSteering(twocars.parallel_env(n_pursuers=2), 5)
    assert isinstance(parallel, DiscreteSteeringParallel)
    parallel_api_test(parallel, num_cycles=200)
    aec = DiscreteSteering(twocars.env(), 3)
    assert isinstance(aec, DiscreteSteeringAEC)
    aec.reset(seed=0)
    for agent in aec.agent_iter(max_iter=2000):
        _, _, term, trunc, _ = aec.last()
        aec.step(None if term or trunc else aec.action_space(agent).sample())
    with pytest.raises(TypeError, match="Gymnasium env or a PettingZoo env"):
        DiscreteSteering(object(), 3)
