"""Misuse of the envs, the batched arenas and the config: each gets a clear error naming the
problem, and leaves the env usable (the review of issue 13, section 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import steer

import twocars
from twocars.batch import BatchGame
from twocars.config import MAX_CARS, make_config
from twocars.starts import sample_poses, sample_start
from twocars.sysid import read_log
from twocars.vector import PursuerVectorEnv

ONE_ON_ONE = {"pursuer_0": (60.0, 60.0, 1.0), "evader_0": (120.0, 120.0, 0.5)}


def test_vector_env_and_batched_arenas_refuse_to_step_before_reset():
    env = PursuerVectorEnv(num_envs=4)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step(np.zeros((4, 1), np.float32))
    game = BatchGame(make_config(), 3)
    with pytest.raises(RuntimeError, match=r"before reset.*\[0, 1, 2\]"):
        game.step(np.zeros((3, 2)))
    game.reset(mask=np.array([True, False, True]), rng=np.random.default_rng(0))
    with pytest.raises(RuntimeError, match=r"arenas \[1\]"):
        game.step(np.zeros((3, 2)))
    game.reset(mask=np.array([False, True, False]), rng=np.random.default_rng(1))
    game.step(np.zeros((3, 2)))  # every arena has a game now


@pytest.mark.parametrize("shape", [(8, 2), (4, 4), (1, 16), (16, 2), (2, 16, 1)])
def test_vector_env_takes_one_action_per_game_only(shape):
    env = PursuerVectorEnv(num_envs=16)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(16, 1\) or \(16,\)"):
        env.step(np.zeros(shape, np.float32))
    for good in ((16,), (16, 1)):
        env.step(np.zeros(good, np.float32))
    with pytest.raises(ValueError, match="real numbers"):
        env.step(np.array(["a"] * 16))


def test_vector_env_takes_a_named_start_for_every_game():
    env = PursuerVectorEnv(num_envs=3)
    obs, _ = env.reset(options={"initial_state": "paper_test"})
    single, _ = twocars.parallel_env().reset(options={"initial_state": "paper_test"})
    assert obs.shape == (3, single["pursuer_0"].shape[0])
    np.testing.assert_array_equal(obs, np.repeat(single["pursuer_0"][None], 3, axis=0))


@pytest.mark.parametrize("bad", [-5, 0, 2.7, True, "10"])
def test_max_cycles_is_validated_like_the_config(bad):
    with pytest.raises(ValueError, match="max_cycles"):
        twocars.parallel_env(max_cycles=bad)


def test_max_cycles_is_the_configs():
    env = twocars.parallel_env(max_cycles=7)
    assert env.config.max_cycles == env.max_cycles == 7
    env.reset(options={"initial_state": ONE_ON_ONE})
    for step in range(1, 8):
        _, _, _, truncations, _ = env.step({a: steer(0.0) for a in env.agents})
        assert all(truncations.values()) == (step == 7)


@pytest.mark.parametrize("bad", ["False", "no", 2, 1, float("nan"), None])
def test_actuator_lag_is_a_boolean(bad):
    with pytest.raises(ValueError, match="actuator_lag must be True or False"):
        make_config(actuator_lag=bad)


def test_aec_env_checks_each_action_on_its_own_turn():
    env = twocars.env()
    env.reset(seed=0)
    assert env.agent_selection == "pursuer_0"
    with pytest.raises(ValueError, match="pursuer_0.*not finite"):
        env.step(np.array([np.nan], np.float32))
    assert env.agent_selection == "pursuer_0"  # nothing was buffered
    for _ in range(10):  # the env plays on as if the bad action had never been given
        env.step(steer(0.1))
        env.step(steer(-0.1))
    env.step(steer(0.0))
    with pytest.raises(ValueError, match="evader_0"):
        env.step("left")
    assert env.agent_selection == "evader_0"


@pytest.mark.parametrize("heading", [1e18, -1e18, 7.0, -40.0, 2 * math.pi])
def test_given_headings_are_wrapped_alike_in_the_single_env_and_batched_arenas(heading):
    start = {"pursuer_0": (60.0, 60.0, heading), "evader_0": (120.0, 120.0, 0.5)}
    env = twocars.parallel_env()
    obs, infos = env.reset(options={"initial_state": start})
    assert -math.pi <= infos["pursuer_0"]["pose"][2] <= math.pi
    assert infos["pursuer_0"]["pose"][2] == pytest.approx(math.remainder(heading, 2 * math.pi))
    game = BatchGame(env.config, 1)
    game.reset([start])
    np.testing.assert_array_equal(game.observe()[0, 0], obs["pursuer_0"])
    for _ in range(12):  # the car turns, and both play the same game
        obs, *_ = env.step({"pursuer_0": steer(1.0), "evader_0": steer(0.0)})
        batched = game.step(np.array([[1.0, 0.0]]))[0]
    np.testing.assert_allclose(batched[0, 0], obs["pursuer_0"], rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("compiled", [False, None])
def test_angles_of_exactly_pi_wrap_alike_in_the_single_env_and_batched_arenas(compiled):
    """Head on, straight: the cars' relative heading is exactly pi at every step (the
    batched arenas gave +pi where the single env gives -pi)."""
    start = {"pursuer_0": (40.0, 113.0, 0.0), "evader_0": (150.0, 113.0, math.pi)}
    env = twocars.parallel_env()
    obs, _ = env.reset(options={"initial_state": start})
    game = BatchGame(env.config, 1, compiled=compiled)
    game.reset([start])
    batched = game.observe()
    for _ in range(10):
        for i, name in enumerate(("pursuer_0", "evader_0")):
            np.testing.assert_allclose(batched[0, i], obs[name], rtol=1e-5, atol=1e-4)
        assert obs["pursuer_0"][4] == -np.float32(math.pi)  # psi, in [-pi, pi)
        obs, *_ = env.step({"pursuer_0": steer(0.0), "evader_0": steer(0.0)})
        batched = game.step(np.zeros((1, 2)))[0]


@pytest.mark.parametrize("heading", [math.nan, math.inf])
def test_non_finite_headings_are_refused(heading):
    start = {"pursuer_0": (60.0, 60.0, heading), "evader_0": (120.0, 120.0, 0.5)}
    with pytest.raises(ValueError, match="pursuer_0.*not finite"):
        twocars.parallel_env().reset(options={"initial_state": start})
    with pytest.raises(ValueError, match="finite"):
        BatchGame(make_config(), 1).reset_poses(np.array([[[60, 60, heading], [9, 9, 0]]]), [0])


def test_player_counts_are_bounded_at_once():
    with pytest.raises(ValueError, match=f"more than MAX_CARS = {MAX_CARS}"):
        twocars.parallel_env(n_pursuers=1000)
    with pytest.raises(ValueError, match="MAX_CARS"):
        make_config(n_pursuers=1000, n_evaders=1000)
    with pytest.raises(ValueError, match=r"GiB.*fewer arenas"):
        BatchGame(make_config(), 10**9)


def test_hopeless_start_conditions_fail_with_the_reason():
    config = make_config(n_pursuers=8, n_evaders=8)  # no 8v8 start in 200,000 draws
    with pytest.raises(RuntimeError, match="no start met the conditions.*fewer cars"):
        sample_start(config, np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="no start met the conditions"):
        sample_poses(config, np.random.default_rng(0), 16)
    rare = make_config(n_pursuers=5, n_evaders=5)  # about 3e-4 of draws: too few for 4096
    with pytest.raises(RuntimeError, match="only .* starts met the conditions"):
        sample_poses(rare, np.random.default_rng(0), 4096)


@pytest.mark.parametrize(
    "action", ["0.5", b"1", True, np.True_, 1 + 2j, np.array([True]), np.array(["0.1"])]
)
def test_string_bytes_boolean_and_complex_actions_are_refused(action):
    env = twocars.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="pursuer_0.*real steering value"):
        env.step({"pursuer_0": action, "evader_0": steer(0.0)})
    env.step({"pursuer_0": 1, "evader_0": steer(0.0)})  # a plain integer is a number


def test_reset_options_must_be_a_dict():
    with pytest.raises(ValueError, match="reset options must be a dict"):
        twocars.parallel_env().reset(options="paper_test")


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("arena", None, "arena must be"),
        ("arena", (0.0, 0.0, 100.0), "arena must be"),
        ("target", 5, "target must be"),
        ("target", (1.0, 2.0, 3.0), "target must be"),
        ("dt_range", (0.05,), "dt_range must be"),
        ("dt_range", "ab", "dt_range must be"),
    ],
)
def test_config_shapes_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        make_config(**{field: value})


@pytest.mark.parametrize("n", [1.5, "4", True, 0])
def test_batched_arena_count_is_a_positive_integer(n):
    with pytest.raises(ValueError, match="number of arenas must be an integer"):
        BatchGame(make_config(), n)


def test_bad_reset_masks_and_poses_are_named():
    game = BatchGame(make_config(), 3)
    game.reset(rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"mask must be a bool array of shape \(3,\)"):
        game.reset(mask=np.array([True, False]))
    with pytest.raises(ValueError, match="mask"):
        game.reset(mask=np.array([0, 2, 1]))
    pose = np.array([[[60.0, 60.0, 0.0], [120.0, 120.0, 0.0]]] * 2)
    with pytest.raises(ValueError, match="distinct"):
        game.reset_poses(pose, [1, 1])
    outside = pose.copy()
    outside[1, 1, 0] = 500.0
    with pytest.raises(ValueError, match=r"evader_0 in arena 2.*outside the arena"):
        game.reset_poses(outside, [0, 2])
    with pytest.raises(ValueError, match="list of starts"):
        game.reset("paper_test", mask=np.array([True, False, False]))
    before = game.observe()
    game.step(np.zeros((3, 2)))  # nothing of the refused restarts went in
    assert not np.array_equal(game.observe(), before)


def test_sysid_log_with_a_short_row(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("t,u,delta,v,w\n0,1,0,0,0\n0.09,1,0\n")
    with pytest.raises(ValueError, match=r"line 3 is short.*\['v', 'w'\]"):
        read_log(path)


def test_an_unknown_keyword_names_the_envs_and_the_views_own_and_the_configs_fields():
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"\['foo'\]; valid: \['config', 'preset'.*'n_pursuers'"):
        twocars.parallel_env(foo=1)
    with pytest.raises(ValueError, match=r"\['normalise'\]; valid: \['learner', .*'normalize'"):
        gym.make("twocars/Pursuer-v0", normalise=True)
    import inspect

    from twocars.config import ENV_KEYWORDS
    from twocars.env import PursuitEvasionEnv

    named = inspect.signature(PursuitEvasionEnv.__init__).parameters
    assert tuple(k for k in named if k not in ("self", "overrides")) == ENV_KEYWORDS
    env = gym.make("twocars/Pursuer-v0", normalize=True, max_cycles=10, finished_agents="keep")
    assert env.unwrapped.config.max_cycles == 10  # the view's, the env's and the config's


def test_an_unknown_hyper_parameter_names_the_agents_own():
    from agents.registry import make_agent

    with pytest.raises(ValueError, match=r"agent 'pn': \['gian'\]; valid: \['gain', 'pursuit'\]"):
        make_agent("pn", make_config(), gian=4)
    assert make_agent("pn", make_config(), gain=4).gain == 4.0


@pytest.mark.parametrize(
    ("module", "argv", "named"),
    [
        ("paper", ["--seeds", "abc"], "seeds must be integers or ranges"),
        ("paper", ["--games", "-1"], "--games must be >= 0"),
        ("exploit", ["--seeds", "a,b"], "--seeds must be comma-separated integers"),
        ("exploit", ["--config", "pursuer_turn_rate=0.3"], "--config: options of --population"),
        ("exploit", ["--first-steps", "10"], "--first-steps: options of --population"),
        ("escape_bound", ["--pursuers", "pn:gian=2"], "unknown hyper-parameters of agent 'pn'"),
        ("escape_bound", ["--pursuers", "bogus"], "unknown agent 'bogus'"),
        ("readme_results", ["no/such/folder"], "no/such/folder"),
        ("population_figure", ["no/such/folder", "--out", "x.png"], "no/such/folder"),
    ],
)
def test_the_benchmark_commands_name_bad_arguments(module, argv, named, capsys):
    """A one-line ``error:`` (exit code 2) naming the problem, before any work, not a
    traceback."""
    import importlib

    main = importlib.import_module(f"benchmarks.{module}").main
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and named in err and f"python -m benchmarks.{module}" in err
