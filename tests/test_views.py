"""The Gymnasium views and their vector envs as the ecosystem uses them: metadata and render
modes, time limits, the vector entry points of both views, their infos against ``sync``
mode's, rendering and observation scaling."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import twocars
from twocars.observation import SIZE, Normalizer, bounds
from twocars.outcomes import CAPTURED, PLAYING, TIME_OUT
from twocars.policies import pure_pursuit
from twocars.single_agent import EvaderEnv, PursuerEnv
from twocars.vector import EvaderVectorEnv, PursuerVectorEnv, SingleAgentVectorEnv

IDS = ["twocars/Pursuer-v0", "twocars/Evader-v0"]
# a start where no car can end its game within 40 steps of straight driving
QUIET = {"pursuer_0": (200.0, 40.0, np.pi), "evader_0": (60.0, 180.0, 0.0)}


def _zero(n: int | None = None) -> np.ndarray:
    return np.zeros(1 if n is None else (n, 1), np.float32)


@pytest.mark.parametrize("cls", [PursuerEnv, EvaderEnv])
def test_views_declare_their_render_modes_on_the_class(cls):
    assert cls.metadata["render_modes"] == twocars.PursuitEvasionEnv.metadata["render_modes"]
    assert cls.metadata["render_fps"] == twocars.PursuitEvasionEnv.metadata["render_fps"]
    env_id = f"twocars/{cls.__name__[: -len('Env')]}-v0"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "render_mode ... not in the possible render_modes"
        env = gymnasium.make(env_id, render_mode="rgb_array")
        env.reset(seed=0)
        frame = env.render()
        gym_check_env(env.unwrapped)  # the render check included
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("env_id", IDS)
def test_the_registered_time_limit_is_the_games_own(env_id):
    spec = gymnasium.spec(env_id)
    assert spec.max_episode_steps == twocars.GameConfig().max_cycles == 500
    env = gymnasium.make(env_id)
    assert env.spec.max_episode_steps == env.unwrapped.config.max_cycles
    # a shorter game: the game truncates itself (time_out) under the registered TimeLimit
    env = gymnasium.make(env_id, max_cycles=30)
    env.reset(options={"initial_state": QUIET})
    for step in range(1, 31):
        _, _, term, trunc, info = env.step(_zero())
        assert not term and trunc == (step == 30)
        assert info["outcome"] == (TIME_OUT if step == 30 else PLAYING)
    # both limits at the same step agree
    env = gymnasium.make(env_id, max_cycles=25, max_episode_steps=25)
    env.reset(options={"initial_state": QUIET})
    for step in range(1, 26):
        _, _, term, trunc, info = env.step(_zero())
        assert not term and trunc == (step == 25)
    assert info["outcome"] == TIME_OUT


@pytest.mark.parametrize("env_id", IDS)
def test_make_with_max_episode_steps_gives_episodes_of_at_most_that_many_steps(env_id):
    env = gymnasium.make(env_id, max_episode_steps=20)
    rng = np.random.default_rng(0)
    for episode in range(5):
        env.reset(seed=episode)
        steps, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
            steps, done = steps + 1, term or trunc
            assert steps <= 20


@pytest.mark.parametrize(("env_id", "cls"), [(IDS[0], PursuerVectorEnv), (IDS[1], EvaderVectorEnv)])
def test_both_views_have_a_vector_entry_point(env_id, cls):
    env = gymnasium.make_vec(env_id, num_envs=6, vectorization_mode="vector_entry_point")
    assert type(env) is cls and env.learner == cls().learner
    assert env.learner == ("pursuer_0" if "Pursuer" in env_id else "evader_0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6, SIZE) and env.single_observation_space.contains(obs[0])
    ended = np.zeros(6, dtype=bool)
    for _ in range(300):
        obs, reward, term, trunc, info = env.step(np.full((6, 1), 0.4, np.float32))
        assert np.all(reward[ended] == 0.0) and not np.any(term[ended])  # the reset step
        assert np.all(info["outcome"][ended] == PLAYING) and np.all(info["time"][ended] == 0)
        ended = term | trunc
        assert np.all((info["outcome"] > 0) == ended)
    env.close()


@pytest.mark.parametrize("learner", ["pursuer", "evader"])
@pytest.mark.parametrize("action", [0.0, 0.3, -0.5, "pure_pursuit"])
def test_vector_env_infos_match_the_single_views(learner, action):
    """Captures, departures, arrivals and opponents out: the same pose, outcome, time and
    point (a capture's interception point) in both."""
    cls = PursuerVectorEnv if learner == "pursuer" else EvaderVectorEnv
    vec = cls(num_envs=2)
    single = gymnasium.make(f"twocars/{learner.capitalize()}-v0")
    law = pure_pursuit(twocars.make_config())
    _, i_vec = vec.reset(options={"initial_state": "paper_test"})
    o_one, i_one = single.reset(options={"initial_state": "paper_test"})
    for _ in range(500):
        a = law(o_one) if action == "pure_pursuit" else action
        for key in ("pose", "point"):
            np.testing.assert_allclose(i_vec[key][0], i_one[key], rtol=0, atol=1e-6)
        assert i_vec["outcome"][0] == i_one["outcome"]
        assert i_vec["time"][0] == pytest.approx(i_one["time"], abs=1e-9)
        _, _, t_vec, tr_vec, i_vec = vec.step(np.full((2, 1), a, np.float32))
        o_one, _, t_one, tr_one, i_one = single.step(np.array([a], np.float32))
        assert (t_vec[0], tr_vec[0]) == (t_one, tr_one)
        if t_one or tr_one:
            break
    assert i_one["outcome"] != PLAYING and i_vec["outcome"][0] == i_one["outcome"]
    np.testing.assert_allclose(i_vec["point"][0], i_one["point"], rtol=0, atol=1e-6)


@pytest.mark.parametrize("cls", [PursuerVectorEnv, EvaderVectorEnv])
def test_vector_env_compiled_infos_and_evader_are_numpys(cls, monkeypatch):
    """The infos built in one compiled pass and the scripted evader's compiled exact paths
    give numpy's numbers bit for bit, along games with captures and restarts."""
    from twocars import fused

    if not fused.ENABLED:
        pytest.skip("numba is not installed (or TWOCARS_NUMBA=0)")

    def play(compiled: bool) -> list:
        env = cls(num_envs=64)  # the batched arenas' kernels either way (chosen here)
        monkeypatch.setattr(fused, "ENABLED", compiled)  # the infos', the evader's
        obs, info = env.reset(seed=3)
        rng = np.random.default_rng(3)
        record = [obs, info]
        for _ in range(300):
            record += list(env.step(rng.uniform(-1, 1, (64, 1)).astype(np.float32)))
        monkeypatch.undo()
        return record

    with_kernels, without = play(True), play(False)
    codes = np.concatenate([r["outcome"] for r in with_kernels if isinstance(r, dict)])
    assert (codes == CAPTURED).any() and (codes == PLAYING).any()
    for a, b in zip(with_kernels, without, strict=True):
        if isinstance(a, dict):
            assert a.keys() == b.keys()
            for key in a:
                assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key]), key
        else:
            assert np.array_equal(a, b)


def test_vector_env_caps_max_cycles_with_max_episode_steps():
    def make(**kwargs):
        return gymnasium.make_vec(
            IDS[0], num_envs=4, vectorization_mode="vector_entry_point", **kwargs
        )

    assert make().config.max_cycles == 500  # the registered max_episode_steps
    assert make(max_episode_steps=20).config.max_cycles == 20
    assert make(max_cycles=30).config.max_cycles == 30
    assert make(max_cycles=1000).config.max_cycles == 500  # as sync mode's TimeLimit
    assert make(max_cycles=1000, max_episode_steps=-1).config.max_cycles == 1000
    assert PursuerVectorEnv(2, max_cycles=40).config.max_cycles == 40  # no cap given
    for bad in (0, 2.5, "10", True):
        with pytest.raises(ValueError, match="max_episode_steps"):
            make(max_episode_steps=bad)
    env = make(max_episode_steps=20)
    env.reset(options={"initial_state": QUIET})
    for step in range(1, 21):
        _, _, term, trunc, info = env.step(_zero(4))
        assert not term.any() and trunc.all() == (step == 20)
    assert np.all(info["outcome"] == TIME_OUT)
    _, _, _, trunc, info = env.step(_zero(4))  # the autoreset step
    assert not trunc.any() and np.all(info["outcome"] == PLAYING)


def test_sync_and_vector_entry_point_infos_have_the_same_schema():
    """Over whole runs with games ending (captures, time outs) and autoresets: the same keys,
    dtypes and shapes every step, masks all set, and the reset info on autoreset steps."""

    def run(mode: str) -> list[dict]:
        env = gymnasium.make_vec(IDS[0], num_envs=4, vectorization_mode=mode, max_cycles=30)
        rng = np.random.default_rng(1)
        _, info = env.reset(seed=2)
        infos, ended, autoresets = [info], np.zeros(4, dtype=bool), 0
        for _ in range(100):
            _, _, term, trunc, info = env.step(rng.uniform(-1, 1, (4, 1)).astype(np.float32))
            assert np.all(info["outcome"][ended] == PLAYING) and np.all(info["time"][ended] == 0)
            np.testing.assert_array_equal(info["point"][ended], info["pose"][ended, :2])
            assert np.all((info["outcome"] > 0) == (term | trunc))
            autoresets += int(ended.sum())
            ended = term | trunc
            infos.append(info)
        assert autoresets > 4  # games ended and restarted
        env.close()
        return infos

    def schema(info: dict) -> dict:
        return {key: (np.asarray(value).dtype, np.shape(value)) for key, value in info.items()}

    sync, vector = run("sync"), run("vector_entry_point")
    assert set(sync[0]) == {"pose", "outcome", "time", "point", "_pose", "_outcome", "_time",
                            "_point"}  # fmt: skip
    for s, v in zip(sync, vector, strict=True):
        assert schema(s) == schema(v)
        assert all(v[key].all() for key in v if key.startswith("_"))
        assert all(s[key].all() for key in s if key.startswith("_"))
    ends = {int(c) for info in vector for c in info["outcome"]} - {PLAYING}
    assert TIME_OUT in ends and len(ends) > 1


def test_vector_env_renders_its_first_arenas_on_a_grid():
    single = PursuerEnv(render_mode="rgb_array")
    single.reset(options={"initial_state": "paper_test"})
    one = PursuerVectorEnv(1, render_mode="rgb_array")
    one.reset(options={"initial_state": "paper_test"})
    for _ in range(40):  # the single view's picture, trails included
        np.testing.assert_array_equal(one.render(), single.render())
        single.step(np.full(1, 0.3, np.float32))
        one.step(np.full((1, 1), 0.3, np.float32))
    env = gymnasium.make_vec(
        IDS[1], num_envs=20, vectorization_mode="vector_entry_point", render_mode="rgb_array"
    )
    env.reset(seed=0)
    for _ in range(120):
        env.step(np.full((20, 1), 0.2, np.float32))
    frame = env.render()
    tile = env.unwrapped._renderers[0].size  # (width, height)
    assert frame.dtype == np.uint8 and frame.shape == (4 * tile[1], 4 * tile[0], 3)  # 16 of 20
    tiles = [
        frame[r * tile[1] : (r + 1) * tile[1], c * tile[0] : (c + 1) * tile[0]]
        for r in range(4)
        for c in range(4)
    ]
    assert len({t.tobytes() for t in tiles}) == 16  # sixteen different games
    env.close()
    assert PursuerVectorEnv(2).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        PursuerVectorEnv(2, render_mode="human")


@pytest.mark.parametrize("env_id", IDS)
def test_normalize_maps_the_observation_bounds_to_the_unit_box(env_id):
    config = twocars.make_config()
    normalize = Normalizer.of(config)
    low, high = bounds(config)
    np.testing.assert_allclose(normalize(low), -1.0, atol=1e-6)
    np.testing.assert_allclose(normalize(high), 1.0, atol=1e-6)
    raw, scaled = gymnasium.make(env_id), gymnasium.make(env_id, normalize=True)
    assert scaled.observation_space == gymnasium.spaces.Box(-1.0, 1.0, (SIZE,), np.float32)
    o_raw, _ = raw.reset(seed=4)
    o_scaled, _ = scaled.reset(seed=4)
    for _ in range(500):
        np.testing.assert_array_equal(o_scaled, normalize(o_raw))
        assert scaled.observation_space.contains(o_scaled)
        o_raw, _, term, trunc, _ = raw.step(np.full(1, 0.1, np.float32))
        o_scaled, *_ = scaled.step(np.full(1, 0.1, np.float32))
        if term or trunc:
            break
    gym_check_env(scaled.unwrapped, skip_render_check=True)
    vec_raw, vec_scaled = (
        gymnasium.make_vec(env_id, num_envs=8, vectorization_mode="vector_entry_point", **kw)
        for kw in ({}, {"normalize": True})
    )
    assert vec_scaled.single_observation_space == scaled.observation_space
    o_raw, _ = vec_raw.reset(seed=5)
    o_scaled, _ = vec_scaled.reset(seed=5)
    for _ in range(50):
        np.testing.assert_array_equal(o_scaled, normalize(o_raw))
        assert vec_scaled.observation_space.contains(o_scaled)
        o_raw, *_ = vec_raw.step(np.full((8, 1), 0.1, np.float32))
        o_scaled, *_ = vec_scaled.step(np.full((8, 1), 0.1, np.float32))


def test_normalize_is_the_sb3_adapters_scaling():
    pytest.importorskip("stable_baselines3")
    from twocars.sb3 import BatchedVecEnv

    for learner, cls in (("pursuer_0", PursuerVectorEnv), ("evader_0", EvaderVectorEnv)):
        sb3 = BatchedVecEnv(8, seed=3, learner=learner, scale=True)
        gym_vec = cls(8, normalize=True)
        assert sb3.observation_space == gym_vec.single_observation_space
        np.testing.assert_array_equal(sb3.reset(), gym_vec.reset(seed=3)[0])


def test_any_car_can_be_the_vector_envs_learner():
    env = SingleAgentVectorEnv(4, learner="pursuer_1", n_pursuers=2)
    single = twocars.parallel_env(n_pursuers=2)
    start = {"pursuer_0": (40.0, 40.0, 0.5), "pursuer_1": (200.0, 60.0, 2.5),
             "evader_0": (120.0, 150.0, 0.0)}  # fmt: skip
    obs, info = env.reset(options={"initial_state": start})
    single_obs, _ = single.reset(options={"initial_state": start})
    np.testing.assert_array_equal(obs[0], single_obs["pursuer_1"])
    np.testing.assert_array_equal(info["pose"][0], start["pursuer_1"])
    with pytest.raises(ValueError, match="unknown learner"):
        SingleAgentVectorEnv(2, learner="evader_3")
