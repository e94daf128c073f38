"""Bad input gets a clear error; N-player games; observations; rewards; rendering."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import play, steer

import twocars
from twocars.observation import NAMES, index
from twocars.outcomes import OUTCOMES
from twocars.policies import default_evader, pure_pursuit
from twocars.wrappers import DiscreteSteering, DiscreteSteeringParallel


@pytest.fixture
def env():
    e = twocars.parallel_env()
    e.reset(seed=0)
    return e


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.array([np.nan], np.float32), "not finite"),
        (np.array([np.inf], np.float32), "not finite"),
        (np.zeros(2, np.float32), "shape"),
        ("left", "shape"),
        (None, "shape"),
    ],
)
def test_bad_actions_name_the_agent(env, action, match):
    with pytest.raises(ValueError, match=f"evader_0.*{match}|{match}.*evader_0"):
        env.step({"pursuer_0": steer(0.0), "evader_0": action})


def test_unknown_missing_and_finished_agents(env):
    with pytest.raises(ValueError, match="unknown agent 'pursuer_7'"):
        env.step({"pursuer_0": steer(0), "evader_0": steer(0), "pursuer_7": steer(0)})
    with pytest.raises(ValueError, match="missing actions.*evader_0"):
        env.step({"pursuer_0": steer(0)})
    with pytest.raises(ValueError, match="unknown agent 'evader_7'"):
        env.step({"pursuer_0": steer(0), "evader_7": steer(0)})
    with pytest.raises(ValueError, match="unknown agent"):
        env.action_space("nobody")
    e = twocars.parallel_env(n_evaders=2)
    start = {
        "pursuer_0": (50.0, 100.0, 0.0),
        "evader_0": (58.0, 100.0, 0.0),  # captured in the first step
        "evader_1": (150.0, 60.0, 0.0),
    }
    e.reset(options={"initial_state": start})
    e.step({a: steer(0) for a in e.agents})
    assert e.agents == ["pursuer_0", "evader_1"]
    # an action for a finished agent is ignored (PettingZoo's aec_to_parallel does the same)
    obs, *_ = e.step({"pursuer_0": steer(0), "evader_1": steer(0), "evader_0": steer(1)})
    assert sorted(obs) == ["evader_1", "pursuer_0"]
    with pytest.raises(ValueError, match="evader_0.*not finite"):  # ... but still checked
        e.step({"pursuer_0": steer(0), "evader_1": steer(0), "evader_0": steer(np.nan)})


def test_out_of_range_actions_are_clipped():
    starts = {"pursuer_0": (60.0, 60.0, 0.0), "evader_0": (150.0, 150.0, 0.0)}
    a, b = twocars.parallel_env(), twocars.parallel_env()
    a.reset(options={"initial_state": starts})
    b.reset(options={"initial_state": starts})
    oa = a.step({"pursuer_0": steer(7.0), "evader_0": steer(-3.0)})[0]
    ob = b.step({"pursuer_0": steer(1.0), "evader_0": steer(-1.0)})[0]
    assert np.array_equal(oa["pursuer_0"], ob["pursuer_0"])
    # plain floats and 0-d arrays are accepted too
    a.step({"pursuer_0": 0.5, "evader_0": np.float32(0.1)})


def test_bad_initial_states(env):
    good = {"pursuer_0": (50.0, 50.0, 0.0), "evader_0": (100.0, 100.0, 0.0)}
    for bad, match in [
        ({"pursuer_0": good["pursuer_0"]}, "missing.*evader_0"),
        ({**good, "evader_9": (1, 2, 3)}, "unknown.*evader_9"),
        ({**good, "evader_0": (500.0, 100.0, 0.0)}, "evader_0.*outside"),
        ({**good, "evader_0": (np.nan, 100.0, 0.0)}, "evader_0.*not finite"),
        ({**good, "evader_0": (1.0, 2.0)}, "evader_0"),
        ("nowhere", "unknown named start"),
    ]:
        with pytest.raises(ValueError, match=match):
            env.reset(options={"initial_state": bad})
    with pytest.warns(UserWarning, match="initial_sate"):
        env.reset(options={"initial_sate": good})


def test_render_mode_is_checked():
    with pytest.raises(ValueError, match="render_mode"):
        twocars.parallel_env(render_mode="video")


def test_step_after_the_end_is_an_error(env):
    env.max_cycles = 1
    env.step({a: steer(0) for a in env.agents})
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_observation_entries_by_name(env):
    obs, _ = env.reset(options={"initial_state": "paper_test"})
    p = obs["pursuer_0"]
    eps, eps_dot = p[index("eps", "eps_dot")]
    # evader at (50, 110) seen from (15, 30) heading 72 deg: bearing 66.4 deg, to the right
    assert math.degrees(eps) == pytest.approx(72 - math.degrees(math.atan2(80, 35)), abs=1e-3)
    d = math.hypot(35, 80)
    assert p[index("distance")[0]] == pytest.approx(d, rel=1e-6)
    xr, yr = p[index("x_rel", "y_rel")]
    assert math.hypot(xr, yr) == pytest.approx(d, rel=1e-6) and xr < 0  # right of heading
    assert p[index("psi")[0]] == pytest.approx(-math.radians(72), abs=1e-6)
    assert p[index("target_distance")[0]] == pytest.approx(math.hypot(185, 83), rel=1e-6)
    assert list(index(*NAMES)) == list(range(len(NAMES)))
    with pytest.raises(ValueError, match="unknown observation entry 'epsilon'"):
        index("epsilon")


def test_eps_dot_matches_a_finite_difference():
    env = twocars.parallel_env()
    env.reset(options={"initial_state": "paper_test"})
    i = index("eps", "eps_dot")
    # at reset the rate assumes no steering yet: start comparing once the steering is held
    prev = env.step({"pursuer_0": steer(0.4), "evader_0": steer(0.0)})[0]["pursuer_0"][i]
    for _ in range(20):
        obs, *_ = env.step({"pursuer_0": steer(0.4), "evader_0": steer(0.0)})
        now = obs["pursuer_0"][i]
        assert (now[0] - prev[0]) / 0.09 == pytest.approx((now[1] + prev[1]) / 2, abs=5e-3)
        prev = now


def test_pursuer_reward_is_eq45_in_unit_interval(env):
    rewards = []
    while env.agents:
        _, r, terms, truncs, info = env.step({a: steer(0.0) for a in env.agents})
        if env.agents:
            rewards.append(r["pursuer_0"])
    assert all(0.0 <= x <= 1.0 for x in rewards)


def test_two_pursuers_and_three_versus_two():
    for n_p, n_e in [(2, 1), (3, 2)]:
        env = twocars.parallel_env(n_pursuers=n_p, n_evaders=n_e)
        cfg = env.config
        policies = {
            a: (pure_pursuit(cfg) if a.startswith("pursuer") else default_evader(cfg))
            for a in env.possible_agents
        }
        outcomes = []
        for seed in range(5):
            obs, _ = env.reset(seed=seed)
            pursuers_seen = []
            while env.agents:
                obs, _, terms, truncs, infos = env.step(
                    {a: steer(policies[a](obs[a])) for a in env.agents}
                )
                evaders_left = [a for a in env.agents if a.startswith("evader")]
                if evaders_left:
                    pursuers_seen.append(sum(a.startswith("pursuer") for a in env.agents))
                for a in terms:
                    if terms[a] or truncs[a]:
                        assert "outcome" in infos[a] and a not in env.agents
                        outcomes.append(OUTCOMES[infos[a]["outcome"]])
            assert all(k >= 1 for k in pursuers_seen)
        assert "captured" in outcomes


def test_classic_game_without_target():
    env = twocars.parallel_env(preset="classic")
    policies = {"pursuer_0": pure_pursuit(env.config), "evader_0": default_evader(env.config)}
    steps, infos = play(env, policies, seed=1)
    assert OUTCOMES[infos["evader_0"]["outcome"]] in {"captured", "left_arena", "time_out"}
    obs, _ = env.reset(seed=2)
    assert obs["evader_0"][index("target_distance")[0]] == 0.0


def test_discrete_wrappers():
    env = DiscreteSteeringParallel(twocars.parallel_env(), n=3)
    env.reset(seed=0)
    assert env.action_space("pursuer_0").n == 3
    env.step({"pursuer_0": 0, "evader_0": 2})
    with pytest.raises(ValueError, match="pursuer_0"):
        env.step({"pursuer_0": 3, "evader_0": 0})
    import gymnasium

    g = DiscreteSteering(gymnasium.make("twocars/Pursuer-v0"), n=5)
    g.reset(seed=0)
    g.step(4)
    with pytest.raises(ValueError):
        g.step(1.5)
    with pytest.raises(ValueError, match=">= 2"):
        DiscreteSteering(gymnasium.make("twocars/Pursuer-v0"), n=1)


def test_rgb_array_and_human_render():
    env = twocars.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step({a: steer(0.5) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # something was drawn
    env.close()
    human = twocars.parallel_env(render_mode="human")
    human.reset(seed=0)
    assert human.render() is None
    human.close()
    assert twocars.parallel_env().render() is None


def test_step_reward_weight_zero_leaves_the_outcome_alone():
    from twocars.batch import BatchGame

    cfg = twocars.make_config(step_reward_weight=0.0)
    env = twocars.parallel_env(config=cfg)
    obs, _ = env.reset(options={"initial_state": "paper_test"})
    laws = {"pursuer_0": pure_pursuit(cfg), "evader_0": default_evader(cfg)}
    game = BatchGame(cfg, 1)
    game.reset([dict(env.start)])
    while env.agents:
        actions = {a: np.array([laws[a](obs[a])], np.float32) for a in env.agents}
        obs, rewards, term, trunc, infos = env.step(actions)
        steering = np.array([[float(actions[a][0]) if a in actions else 0.0 for a in cfg.agents]])
        _, b_rewards, _, _, _ = game.step(steering)
        assert np.allclose([rewards[a] for a in cfg.agents], b_rewards[0])  # the same rule
        if not env.agents:
            break
        assert rewards == {"pursuer_0": 0.0, "evader_0": 0.0}  # no step term
    assert infos["evader_0"]["outcome"] == OUTCOMES.index("captured")
    assert rewards == {"pursuer_0": cfg.capture_reward, "evader_0": -cfg.capture_reward}
    with pytest.raises(ValueError, match="step_reward_weight must be >= 0"):
        twocars.make_config(step_reward_weight=-1.0)


@pytest.mark.parametrize("target", [None, (200.0, 113.0)])
def test_the_pair_kernel_is_two_calls_of_the_kernel_bit_for_bit(target):
    """``relative_pair`` (the 1v1 hot path) equals ``relative`` from either car, exactly,
    including cars closer than the kernel's minimum distance."""
    from twocars.observation import relative, relative_pair

    rng = np.random.default_rng(0)
    for k in range(3000):
        sx, sy, ox, oy = rng.uniform(0.0, 250.0, 4)
        if k % 5 == 0:
            ox, oy = sx + rng.normal() * 1e-3, sy
        sth, oth = rng.uniform(-10.0, 10.0, 2)
        sv, ov = rng.uniform(0.0, 20.0, 2)
        sw, ow = rng.uniform(-1.0, 1.0, 2)
        mine, theirs = relative_pair(sx, sy, sth, sv, sw, ox, oy, oth, ov, ow, target, 6.4, 5.0)
        expected_mine = relative(sx, sy, sth, sv, sw, ox, oy, oth, ov, target, 6.4, 5.0)
        expected_theirs = relative(ox, oy, oth, ov, ow, sx, sy, sth, sv, target, 6.4, 5.0)
        assert np.array(mine).tobytes() == np.array(expected_mine).tobytes()
        assert np.array(theirs).tobytes() == np.array(expected_theirs).tobytes()
