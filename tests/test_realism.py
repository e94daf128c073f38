"""The experiment preset: camera noise, jittered steps, lost packets, actuator lag, filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_same, same
from pettingzoo.test import parallel_api_test

import twocars
from twocars.observation import index

X, Y, EPS_DOT = (int(i) for i in index("x", "y", "eps_dot"))
FAR = {"pursuer_0": (60.0, 60.0, 0.0), "evader_0": (150.0, 170.0, math.pi)}


def run(env, steps, steering=0.0, seed=0):
    obs, infos = env.reset(seed=seed, options={"initial_state": FAR})
    trace = [(obs, infos)]
    for _ in range(steps):
        if not env.agents:
            break
        trace.append(env.step({a: np.full(1, steering, np.float32) for a in env.agents}))
    return trace


def test_preset_is_valid_and_checked():
    cfg = twocars.make_config("experiment")
    assert cfg.realistic and not twocars.make_config().realistic
    with pytest.raises(ValueError, match="packet_loss"):
        twocars.make_config(packet_loss=1.5)
    with pytest.raises(ValueError, match="dt_range .* must hold dt"):
        twocars.make_config(dt_jitter=0.02, dt_range=(0.1, 0.2))
    with pytest.raises(ValueError, match="dt_range's top"):  # jittered steps: the longest
        twocars.make_config(dt=0.15, dt_jitter=0.02, dt_range=(0.05, 0.3))
    # without jitter dt_range is unused: a longer dt needs only a capture radius to match
    assert twocars.make_config(dt=0.25, capture_radius=12.0, dt_range=(0.05, 0.19)).dt == 0.25
    with pytest.raises(ValueError, match="eps_dot_filter"):
        twocars.make_config(eps_dot_filter=0)
    parallel_api_test(twocars.parallel_env(preset="experiment"), num_cycles=200)


def test_experiment_is_reproducible_for_a_seed():
    a = run(twocars.parallel_env(preset="experiment"), 60)
    b = run(twocars.parallel_env(preset="experiment"), 60)
    assert_same(a, b)
    c = run(twocars.parallel_env(preset="experiment"), 60, seed=1)
    assert not same(a, c)


def test_camera_noise_has_the_configured_spread():
    env = twocars.parallel_env(position_noise=2.0, heading_noise=0.1)
    errors = []
    for obs, *rest in run(env, 40)[1:]:
        infos = rest[-1]
        errors.append(obs["pursuer_0"][X] - infos["pursuer_0"]["pose"][0])
    assert abs(np.mean(errors)) < 1.0 and 1.3 < np.std(errors) < 2.7


def test_jittered_steps_stay_in_range_and_add_up():
    env = twocars.parallel_env(dt_jitter=0.03, target=None)
    run(env, 50)
    assert env._arena.steps == 50
    assert 50 * 0.05 <= env._arena.time <= 50 * 0.19 and env._arena.time != pytest.approx(4.5)


def test_actuator_lag_reaches_the_section_7_steady_state():
    env = twocars.parallel_env(actuator_lag=True, arena=(0.0, 0.0, 3000.0, 3000.0), target=None)
    env.reset(
        options={
            "initial_state": {"pursuer_0": (1500.0, 1500.0, 0.0), "evader_0": (100.0, 2900.0, 0.0)}
        }
    )
    arena = env._arena
    assert arena.v == [0.0, 0.0]
    env.step({a: np.ones(1, np.float32) for a in env.agents})
    assert 0 < arena.v[0] < 19.8 and 0 < arena.turn[0] < 0.1969
    for _ in range(60):
        env.step({a: np.ones(1, np.float32) for a in env.agents})
    assert arena.v[0] == pytest.approx(19.8) and arena.turn[0] == pytest.approx(0.1969)
    assert arena.v[1] == pytest.approx(11.235) and arena.turn[1] == pytest.approx(0.2285)


def test_lost_packets_repeat_the_last_observation():
    env = twocars.parallel_env(packet_loss=0.5, target=None)
    trace = run(env, 40, steering=0.3)
    repeats = sum(
        np.array_equal(trace[k][0]["pursuer_0"], trace[k + 1][0]["pursuer_0"])
        for k in range(len(trace) - 1)
    )
    assert 8 <= repeats <= 32


def test_eps_dot_filter_is_a_running_average():
    plain = run(twocars.parallel_env(target=None), 10, steering=0.5)
    filtered = run(twocars.parallel_env(target=None, eps_dot_filter=3), 10, steering=0.5)
    rates = [o["pursuer_0"][EPS_DOT] for o, *_ in plain]
    for k in range(2, 10):
        assert filtered[k][0]["pursuer_0"][EPS_DOT] == pytest.approx(
            np.mean(rates[k - 2 : k + 1]), abs=1e-6
        )


def test_evaluation_under_the_experiment_is_reproducible():
    from benchmarks.evaluate import play_games
    from twocars.policies import pure_pursuit, seek_target
    from twocars.starts import sample_start

    cfg = twocars.make_config("experiment")
    rng = np.random.default_rng(3)
    starts = [sample_start(cfg, rng) for _ in range(8)]
    policies = {"pursuer_0": pure_pursuit(cfg), "evader_0": seek_target(cfg)}
    assert_same(play_games(cfg, policies, starts), play_games(cfg, policies, starts))
