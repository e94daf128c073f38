"""Hand-computed expectations of the game's physics (issue: tests of the physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_same, play, steer

import twocars
from twocars.arena import Arena
from twocars.dubins import best_cs_inside
from twocars.outcomes import OUTCOMES
from twocars.policies import pure_pursuit, seek_target

BIG = (0.0, 0.0, 2000.0, 2000.0)


def test_full_left_turn_traces_the_papers_circle():
    cfg = twocars.make_config(arena=BIG, target=None)
    arena = Arena(cfg)
    arena.reset([(1000.0, 1000.0, 0.0), (100.0, 1900.0, 0.0)])
    centre = (1000.0, 1000.0 + 100.56)  # heading +x, turning left: centre at +y
    radii = []
    for _ in range(400):  # more than a full circle (2 pi / 0.1969 s = 355 steps)
        arena.step([1.0, 0.0])
        radii.append(math.hypot(arena.x[0] - centre[0], arena.y[0] - centre[1]))
    assert max(abs(r / 100.56 - 1) for r in radii) < 0.01
    assert math.isclose(arena.heading[0], 400 * 0.09 * 0.1969, rel_tol=1e-9)


def test_straight_line_speed():
    cfg = twocars.make_config(arena=BIG, target=None)
    arena = Arena(cfg)
    arena.reset([(100.0, 100.0, 0.3), (1500.0, 1500.0, 0.0)])
    for _ in range(100):
        arena.step([0.0, 0.0])
    travelled = math.hypot(arena.x[0] - 100.0, arena.y[0] - 100.0)
    assert math.isclose(travelled / (100 * 0.09), 19.8, rel_tol=1e-9)


def test_capture_exactly_when_the_discs_touch():
    # tail chase along +x: the gap shrinks by (19.8 - 11.235) * 0.09 px per step
    gap0, closing = 30.3, (19.8 - 11.235) * 0.09
    k_capture = math.floor((gap0 - 10.0) / closing) + 1  # first step with gap < 10
    env = twocars.parallel_env(target=None, max_cycles=1000)
    start = {"pursuer_0": (20.0, 100.0, 0.0), "evader_0": (20.0 + gap0, 100.0, 0.0)}
    env.reset(options={"initial_state": start})
    for k in range(1, k_capture + 1):
        obs, rewards, terms, truncs, infos = env.step({a: steer(0.0) for a in env.agents})
        gap = gap0 - k * closing
        assert math.isclose(obs["pursuer_0"][5], gap, abs_tol=1e-3)
        if k < k_capture:
            assert gap >= 10.0 and not any(terms.values())
    assert gap < 10.0
    assert terms == {"pursuer_0": True, "evader_0": True}
    assert OUTCOMES[infos["evader_0"]["outcome"]] == "captured"
    assert OUTCOMES[infos["pursuer_0"]["outcome"]] == "captured"
    assert infos["pursuer_0"]["point"] == pytest.approx(infos["evader_0"]["pose"][:2])
    assert infos["evader_0"]["time"] == pytest.approx(k_capture * 0.09)
    assert rewards["pursuer_0"] > 1.0 and rewards["evader_0"] < -0.5
    assert env.agents == []


def test_the_target_is_reached():
    env = twocars.parallel_env()
    start = {"pursuer_0": (20.0, 190.0, -math.pi / 2), "evader_0": (150.0, 113.0, 0.0)}
    env.reset(options={"initial_state": start})
    k = 0
    while env.agents:
        obs, rewards, terms, _, infos = env.step({a: steer(0.0) for a in env.agents})
        k += 1
    # the evader's disc touches the target's when its centre is within 5 + 5 px of (200, 113)
    assert OUTCOMES[infos["evader_0"]["outcome"]] == "reached_target"
    assert k == math.floor((50.0 - 10.0) / (11.235 * 0.09)) + 1
    assert rewards["evader_0"] > 0.9


def test_leaving_the_arena_ends_the_game_for_that_car():
    env = twocars.parallel_env()
    start = {"pursuer_0": (200.0, 60.0, 0.0), "evader_0": (60.0, 150.0, math.pi / 2)}
    env.reset(options={"initial_state": start})
    xs = [200.0]
    while env.agents:
        _, rewards, terms, _, infos = env.step({a: steer(0.0) for a in env.agents})
        xs.append(infos["pursuer_0"]["pose"][0])
    assert OUTCOMES[infos["pursuer_0"]["outcome"]] == "left_arena"
    assert xs[-2] <= 223.0 < xs[-1]  # ends as the centre crosses x_max
    assert rewards["pursuer_0"] < 0
    assert OUTCOMES[infos["evader_0"]["outcome"]] == "opponents_out"


def test_scripted_evader_reaches_the_target_from_anywhere(rng):
    """With a pursuer that cannot interfere, from every start whose path can stay inside."""
    cfg = twocars.make_config(pursuer_speed=0.01, start_min_distance=0.0)
    env = twocars.parallel_env(config=cfg)
    seek = seek_target(cfg)
    policies = {"pursuer_0": lambda o: 0.0, "evader_0": seek}
    tried = 0
    for _ in range(120):
        x, y, th = rng.uniform(21, 213), rng.uniform(35, 192), rng.uniform(-math.pi, math.pi)
        if not best_cs_inside(x, y, th, cfg.evader_turn_radius, *cfg.target, cfg.arena)[3]:
            continue
        tried += 1
        start = {"pursuer_0": (12.0, 26.0, math.pi), "evader_0": (x, y, th)}
        _, infos = play(env, policies, options={"initial_state": start})
        assert OUTCOMES[infos["evader_0"]["outcome"]] == "reached_target", (x, y, th)
    assert tried > 60


def test_pure_pursuit_from_the_paper_test_start():
    env = twocars.parallel_env()
    policies = {"pursuer_0": pure_pursuit(env.config), "evader_0": seek_target(env.config)}
    _, infos = play(env, policies, options={"initial_state": "paper_test"})
    assert OUTCOMES[infos["pursuer_0"]["outcome"]] == "captured"
    assert np.hypot(*(np.array(infos["pursuer_0"]["point"]) - (129.0, 112.0))) < 2.0
    assert infos["pursuer_0"]["time"] == pytest.approx(7.0, abs=0.15)


@pytest.mark.parametrize("n_pursuers", [1, 2])
def test_fast_path_and_public_properties_give_the_same_game(n_pursuers):
    """The arena's direct Chipmunk calls and pymunk's public properties agree exactly."""
    runs = []
    for fast in (True, False):
        env = twocars.parallel_env(n_pursuers=n_pursuers)
        env._arena.fast_path = fast
        rng = np.random.default_rng(0)
        env.reset(seed=4)
        trace = []
        while env.agents:
            trace.append(
                env.step({a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents})
            )
        runs.append(trace)
    assert_same(runs[0], runs[1])


@pytest.mark.parametrize("n_pursuers", [1, 2])
def test_the_arenas_positions_are_pymunks(n_pursuers):
    """The arena mirrors Chipmunk's kinematic integration (p + v dt): its positions are the
    bodies' own, bit for bit, over whole games."""
    env = twocars.parallel_env(n_pursuers=n_pursuers)
    rng = np.random.default_rng(1)
    for seed in range(3):
        env.reset(seed=seed)
        arena = env._arena
        while env.agents:
            env.step({a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents})
            for i in range(arena.n_cars):
                assert (arena.x[i], arena.y[i]) == tuple(arena.bodies[i].position)
