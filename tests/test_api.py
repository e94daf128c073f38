"""The ecosystem's own checkers, registration, seeding and pickling."""

from __future__ import annotations

import pickle
import subprocess
import sys

import gymnasium
import numpy as np
import pettingzoo
import pytest
from conftest import assert_same
from gymnasium.utils.env_checker import check_env as gym_check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test, render_test

import twocars
from twocars.outcomes import OUTCOMES
from twocars.single_agent import EvaderEnv, PursuerEnv


@pytest.mark.parametrize(
    "kwargs", [{}, {"target": None}, {"n_pursuers": 2}, {"n_pursuers": 3, "n_evaders": 2}]
)
def test_parallel_api(kwargs):
    parallel_api_test(twocars.parallel_env(**kwargs), num_cycles=1000)


def test_parallel_seed():
    parallel_seed_test(lambda: twocars.parallel_env(), num_cycles=200)


def test_aec_env_runs_and_renders():
    render_test(lambda render_mode=None: twocars.env(render_mode=render_mode))


@pytest.mark.parametrize("kwargs", [{}, {"n_pursuers": 3, "n_evaders": 2}, {"target": None}])
def test_many_step_determinism(kwargs):
    """Same seed, same actions: identical trajectories over whole games."""

    def run():
        env = twocars.parallel_env(**kwargs)
        rng = np.random.default_rng(7)
        record = []
        for game in range(3):
            obs, infos = env.reset(seed=100 + game)
            record.append((obs, infos))
            while env.agents:
                actions = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents}
                record.append(env.step(actions))
        return record

    a, b = run(), run()
    assert len(a) == len(b) > 10
    for x, y in zip(a, b, strict=True):
        assert_same(x, y)


def test_reset_seed_reproduces_start_and_none_continues():
    env = twocars.parallel_env()
    o1, _ = env.reset(seed=3)
    o2, _ = env.reset()
    o3, _ = env.reset(seed=3)
    assert np.array_equal(o1["pursuer_0"], o3["pursuer_0"])
    assert not np.array_equal(o1["pursuer_0"], o2["pursuer_0"])


@pytest.mark.skipif(
    not hasattr(pettingzoo, "parallel_registry"), reason="PettingZoo < 1.27 has no registry"
)
def test_pettingzoo_registry():
    env = pettingzoo.make("parallel", "twocars/PursuitEvasion-v0")
    assert isinstance(env, twocars.PursuitEvasionEnv) and env.max_cycles is not None
    env = pettingzoo.make("parallel", "twocars/PursuitEvasion-v0", max_cycles=17, target=None)
    env.reset(seed=0)
    steps = 0
    while env.agents:
        env.step({a: np.zeros(1, np.float32) for a in env.agents})
        steps += 1
    assert steps <= 17 and env.config.target is None


def test_max_cycles_is_read_at_step_time():
    env = twocars.parallel_env(target=None)
    env.max_cycles = 5
    env.reset(options={"initial_state": {"pursuer_0": (50, 50, 0), "evader_0": (150, 150, 0)}})
    for _ in range(5):
        _, _, terms, truncs, infos = env.step({a: np.zeros(1, np.float32) for a in env.agents})
    assert truncs == {"pursuer_0": True, "evader_0": True} and not any(terms.values())
    assert OUTCOMES[infos["evader_0"]["outcome"]] == "time_out" and env.agents == []


@pytest.mark.parametrize("cls", [PursuerEnv, EvaderEnv])
def test_gymnasium_and_sb3_checkers(cls):
    gym_check_env(cls(), skip_render_check=True)
    pytest.importorskip("stable_baselines3")  # the API tests also run on the core packages
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(cls(), warn=True)


def test_gymnasium_make_from_a_fresh_interpreter():
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('twocars:twocars/Pursuer-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, r, term, trunc, info = env.step(env.action_space.sample())\n"
        "venv = gymnasium.make_vec('twocars:twocars/Evader-v0', num_envs=2)\n"
        "o, i = venv.reset(seed=1)\n"
        "o, r, te, tr, i = venv.step(venv.action_space.sample())\n"
        "from twocars.observation import SIZE\n"
        "assert o.shape == (2, SIZE), o.shape\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr


def test_gymnasium_views_play_whole_episodes():
    env = gymnasium.make("twocars/Pursuer-v0")
    obs, _ = env.reset(seed=0, options={"initial_state": "paper_test"})
    done, steps = False, 0
    while not done:
        obs, reward, term, trunc, info = env.step(np.array([0.0], np.float32))
        done, steps = term or trunc, steps + 1
    assert OUTCOMES[info["outcome"]] in {"reached_target", "captured", "left_arena", "time_out"}


def test_envs_are_picklable_and_continue_identically():
    env = twocars.parallel_env(n_pursuers=2)
    env.reset(seed=5)
    for _ in range(10):
        env.step({a: np.full(1, 0.3, np.float32) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(30):
        if not env.agents:
            break
        actions = {a: np.full(1, -0.2, np.float32) for a in env.agents}
        assert_same(env.step(actions), clone.step(actions))
    gym_env = pickle.loads(pickle.dumps(PursuerEnv()))
    gym_env.reset(seed=0)
    import cloudpickle

    cloudpickle.loads(cloudpickle.dumps(twocars.parallel_env()))


def test_spaces_are_the_same_objects_every_call():
    env = twocars.parallel_env()
    assert env.observation_space("pursuer_0") is env.observation_space("pursuer_0")
    assert env.action_space("evader_0") is env.action_space("evader_0")
    assert env.observation_space("pursuer_0").dtype == np.float32
