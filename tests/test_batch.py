"""Batched arenas: the same game as the single env, as arrays; the vector env."""

from __future__ import annotations

import importlib.util

import gymnasium
import numpy as np
import pytest

import twocars
from benchmarks.evaluate import play_games, play_games_batched
from twocars import batch_numpy, fused
from twocars.batch import BatchGame
from twocars.observation import SIZE
from twocars.policies import pure_pursuit, seek_target
from twocars.starts import sample_poses, sample_start
from twocars.vector import PursuerVectorEnv


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"n_pursuers": 2},
        {"n_pursuers": 3, "n_evaders": 2},
        {"target": None},
        # a variant: a pursuer that turns around in the arena, long steps, a fast evader
        {"pursuer_turn_rate": 0.3, "dt": 0.2, "evader_speed": 20.0, "step_reward_weight": 3.0},
    ],
)
def test_batched_arenas_reproduce_the_single_env(kwargs):
    cfg = twocars.make_config(**kwargs)
    rng = np.random.default_rng(0)
    n = 6
    starts = [sample_start(cfg, rng) for _ in range(n)]
    # the single env's actions are float32: the batch steers by the same numbers
    actions = rng.uniform(-1, 1, (400, n, len(cfg.agents))).astype(np.float32).astype(np.float64)
    game = BatchGame(cfg, n)
    game.reset(starts)
    first = game.observe()
    batched = [game.step(actions[k]) for k in range(400)]
    env = twocars.parallel_env(config=cfg)
    for a in range(n):
        obs, _ = env.reset(options={"initial_state": starts[a]})
        for i, name in enumerate(cfg.agents):
            assert np.allclose(obs[name], first[a, i], rtol=1e-6, atol=1e-4)
        k = 0
        while env.agents:
            step = {
                name: actions[k, a, i : i + 1].astype(np.float32)
                for i, name in enumerate(cfg.agents)
                if name in env.agents
            }
            obs, rewards, terms, truncs, infos = env.step(step)
            b_obs, b_rewards, b_terms, b_truncs, b_outcome = batched[k]
            for i, name in enumerate(cfg.agents):
                if name not in obs:
                    continue
                assert np.allclose(obs[name], b_obs[a, i], rtol=1e-6, atol=1e-4), (a, k, name)
                assert rewards[name] == pytest.approx(b_rewards[a, i], abs=1e-7)
                assert terms[name] == b_terms[a, i] and truncs[name] == b_truncs[a, i]
                if terms[name] or truncs[name]:
                    assert infos[name]["outcome"] == int(b_outcome[a, i])
            k += 1


@pytest.mark.parametrize("compiled", [False, None])
def test_a_car_out_of_the_game_keeps_its_view_of_the_opponent_it_chased(compiled):
    """pursuer_0 drives out of the arena in the step in which evader_1 becomes its nearest
    evader: its last observation is of evader_0, the one it chased in that step, as in the
    single env (found by fuzzing random N-player configs)."""
    cfg = twocars.make_config(n_pursuers=2, n_evaders=2, target=None)
    start = {
        "pursuer_0": (215.0, 113.0, 0.0), "pursuer_1": (30.0, 40.0, -1.0),
        "evader_0": (120.0, 113.0, np.pi - 0.01), "evader_1": (116.45, 150.0, 0.0),
    }  # fmt: skip
    env = twocars.parallel_env(config=cfg)
    env.reset(options={"initial_state": start})
    game = BatchGame(cfg, 1, compiled=compiled)
    game.reset([start])
    while "pursuer_0" in env.agents:
        obs, _, terms, _, infos = env.step({a: np.zeros(1, np.float32) for a in env.agents})
        b_obs, _, b_terms, _, b_outcome = game.step(np.zeros((1, 4)))
    assert terms["pursuer_0"] and b_terms[0, 0] and infos["pursuer_0"]["outcome"] == 3
    d = np.hypot(game.x[0, 2:] - game.x[0, 0], game.y[0, 2:] - game.y[0, 0])
    assert d[1] < d[0]  # evader_1 is now the nearer: the case this test is about
    assert game.opponent[0, 0] == 2  # and pursuer_0 keeps evader_0
    assert np.allclose(obs["pursuer_0"], b_obs[0, 0], rtol=1e-6, atol=1e-4)
    assert obs["pursuer_0"][5] == pytest.approx(d[0], abs=1e-3)


@pytest.mark.parametrize("angles", [False, True])
@pytest.mark.parametrize("kwargs", [{}, {"n_pursuers": 2, "n_evaders": 2}])
def test_mirrored_poses_equal_pymunks_bodies_bit_for_bit(kwargs, angles):
    cfg = twocars.make_config(**kwargs)
    rng = np.random.default_rng(3)
    game = BatchGame(cfg, 50, pymunk_angles=angles)
    game.reset(rng=rng)
    resets = 0
    for _ in range(300):
        game.step(rng.uniform(-1, 1, game.x.shape))
        pose = game.poses()
        assert np.array_equal(pose[..., 0], game._px) and np.array_equal(pose[..., 1], game._py)
        assert np.array_equal(pose[..., 2], game.heading)  # pymunk's angles, if it has them
        assert np.allclose(pose[..., 0] - game.offset[:, :1], game.x, rtol=0, atol=1e-9)
        assert np.allclose(pose[..., 1] - game.offset[:, 1:], game.y, rtol=0, atol=1e-9)
        done = game.over()
        resets += int(done.sum())
        game.reset(mask=done, rng=rng)
    assert resets > 50  # restarted arenas' bodies went where the arrays say


def test_giving_pymunk_the_headings_plays_the_same_game():
    cfg = twocars.make_config()
    games = [BatchGame(cfg, 40, pymunk_angles=angles) for angles in (False, True)]
    rng = np.random.default_rng(8)
    poses = sample_poses(cfg, np.random.default_rng(2), 40)
    for game in games:
        game.reset_poses(poses, np.arange(40))
    finished = 0
    for _ in range(400):
        steering = rng.uniform(-1, 1, (40, 2))
        (o_a, r_a, *_, out_a), (o_b, r_b, *_, out_b) = (g.step(steering) for g in games)
        assert np.array_equal(out_a, out_b) and np.allclose(r_a, r_b, atol=1e-9)
        assert np.allclose(o_a, o_b, rtol=1e-6, atol=1e-5)
        done = games[0].over()
        assert np.array_equal(done, games[1].over())
        finished += int(done.sum())
        starts = sample_poses(cfg, rng, int(done.sum()))
        for game in games:
            game.reset_poses(starts, np.flatnonzero(done))
    assert finished > 20


def test_a_restarted_arena_plays_as_a_fresh_one():
    """A restart reaches pymunk with the next step's velocities: the restarted arena's
    bodies, from wherever the last game left them, land where a fresh arena's do."""
    cfg = twocars.make_config()
    rng = np.random.default_rng(5)
    start = sample_start(cfg, rng)
    played, fresh = BatchGame(cfg, 3), BatchGame(cfg, 1)
    played.reset(rng=rng)
    for _ in range(30):
        played.step(rng.uniform(-1, 1, played.x.shape))
    played.reset([start, start], mask=np.array([False, True, True]))
    fresh.reset([start])
    assert np.array_equal(played.observe([1, 2])[0], fresh.observe()[0])
    actions = rng.uniform(-1, 1, (cfg.max_cycles, 2))
    for k in range(cfg.max_cycles):
        obs, rewards, term, trunc, outcome = played.step(np.vstack([actions[k]] * 3))
        f_obs, f_rewards, f_term, f_trunc, f_outcome = fresh.step(actions[k][None])
        for a in (1, 2):
            body = played.poses()[a] - np.append(played.offset[a], 0.0)
            f_body = fresh.poses()[0] - np.append(fresh.offset[0], 0.0)
            assert np.allclose(body, f_body, rtol=0, atol=1e-9), k
            assert np.allclose(obs[a], f_obs[0], rtol=1e-6, atol=1e-4)
            assert np.array_equal(outcome[a], f_outcome[0])
            assert np.allclose(rewards[a], f_rewards[0])
        if fresh.over()[0]:
            break
    assert played.over()[1] and played.over()[2]


@pytest.mark.parametrize("bound", [1e-12, 1e-5, 0.0103, 0.1])
def test_half_turn_series_are_as_long_as_the_bound_needs(bound):
    from twocars.series import half_turn, series

    half = np.linspace(-bound, bound, 20001)
    cos, sin, sinc = half_turn(half, series(bound))
    assert np.abs(cos - np.cos(half)).max() <= 2.3e-16  # within an ulp of np.cos, np.sin
    assert np.abs(sin - np.sin(half)).max() <= 2.3e-16 * bound
    assert series(0.2) is None  # np.cos beyond the series' range


@pytest.mark.parametrize("turn_rate", [None, 4.0])  # Taylor series / np.cos of the half turns
def test_headings_cos_sin_by_angle_addition_stay_exact(turn_rate):
    kwargs = {} if turn_rate is None else {"pursuer_turn_rate": turn_rate, "evader_turn_rate": 4.0}
    cfg = twocars.make_config(**kwargs)
    rng = np.random.default_rng(4)
    game = BatchGame(cfg, 40)
    game.reset(rng=rng)
    for _ in range(cfg.max_cycles):
        game.step(rng.uniform(-1, 1, game.x.shape), max_cycles=10**6)
        game.alive[:] = True  # keep every car turning, a whole game long
    assert np.abs(game._cos - np.cos(game.heading)).max() < 1e-12
    assert np.abs(game._sin - np.sin(game.heading)).max() < 1e-12


def test_target_test_agrees_with_pymunks_circle_contact_at_the_boundary():
    import pymunk

    cfg = twocars.make_config(n_pursuers=2)
    game = BatchGame(cfg, 600)
    rng = np.random.default_rng(7)
    reach = cfg.car_radius + cfg.target_radius
    # evaders within a few ulps of touching the target, and a few clearly in or out
    angle = rng.uniform(0, 2 * np.pi, game.x.shape)
    gap = reach * (1 + rng.choice([-1e-15, 0.0, 1e-15, -0.1, 0.1], game.x.shape))
    game._px = game._tx + gap * np.cos(angle)
    game._py = game._ty + gap * np.sin(angle)
    playing = np.ones(game.x.shape, dtype=bool)
    playing[::7, 2] = False  # out of the game: never on the target
    ours = set(batch_numpy.evaders_on_target(game, playing).tolist())
    if fused.AVAILABLE:  # the compiled test, on the same numbers
        from twocars.fused.step import _score

        body = np.stack([game._px, game._py, np.zeros(game.x.shape)])
        out = np.zeros((2, game.x.size), dtype=np.intp)
        k = fused.constants(cfg, 1.0, -1.0, 1.0)
        zero = np.zeros(game.x.shape)
        _, n_on = _score(
            zero, zero, zero, zero, True, playing, game.n_p, k, zero, zero, body,
            game._car_offset, np.zeros(game.x.shape), *out,
        )  # fmt: skip
        assert set(out[1, :n_on].tolist()) == ours
    space = pymunk.Space()  # pymunk's own verdict, as the single env's target contact
    body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    car = pymunk.Circle(body, cfg.car_radius)
    expected, near = set(), 0
    for a in range(game.n):
        for i in range(game.n_p, game.n_cars):
            target = (game._tx[a, i], game._ty[a, i])
            disc = pymunk.Circle(space.static_body, cfg.target_radius, target)
            space.add(disc)
            body.position = (game._px[a, i], game._py[a, i])
            car.cache_bb()
            touching = bool(space.shape_query(car))
            space.remove(disc)
            near += abs(gap[a, i] - reach) < 1e-12
            if touching and playing[a, i]:
                expected.add(a * game.n_cars + i)
    assert ours == expected and near > 300 and 0 < len(expected) < game.n


@pytest.mark.parametrize("kwargs", [{}, {"n_pursuers": 2}])
def test_observing_some_arenas_gives_their_rows(kwargs):
    game = BatchGame(twocars.make_config(**kwargs), 12)
    game.reset(rng=np.random.default_rng(0))
    for _ in range(5):
        game.step(np.random.default_rng(1).uniform(-1, 1, game.x.shape))
    which = np.array([0, 3, 4, 11])
    assert np.array_equal(game.observe(which), game.observe()[which])


def test_bad_steering_is_named():
    game = BatchGame(twocars.make_config(), 3)
    game.reset(rng=np.random.default_rng(0))
    steering = np.zeros((3, 2))
    steering[1, 1] = np.nan
    with pytest.raises(ValueError, match="arena 1, evader_0"):
        game.step(steering)
    steering[1, 1] = -np.inf
    with pytest.raises(ValueError, match="arena 1, evader_0"):
        game.step(steering)
    with pytest.raises(ValueError, match="shape"):
        game.step(np.zeros(3))
    game.step(np.full((3, 2), 1e308))  # finite, however large: clipped
    assert np.array_equal(game.turn, game.max_turn * game.alive)
    with pytest.raises(ValueError, match="realism"):
        BatchGame(twocars.make_config("experiment"), 2)


def test_bad_restarts_are_named_and_change_nothing():
    cfg = twocars.make_config()
    game = BatchGame(cfg, 3)
    game.reset(rng=np.random.default_rng(0))
    before = game.observe()
    pose = sample_poses(cfg, np.random.default_rng(1), 2)
    with pytest.raises(ValueError, match=r"shape \(k, 2, 3\)"):
        game.reset_poses(pose, np.array([0]))
    with pytest.raises(ValueError, match=r"in \[0, 3\)"):
        game.reset_poses(pose, np.array([0, 3]))
    bad = pose.copy()
    bad[1, 0, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        game.reset_poses(bad, np.array([0, 1]))
    start = sample_start(cfg, np.random.default_rng(2))
    with pytest.raises(ValueError, match="unknown.*'pursuer_9'"):
        game.reset([{**start, "pursuer_9": (1.0, 1.0, 0.0)}], mask=np.array([1, 0, 0]))
    with pytest.raises(ValueError, match="outside the arena"):
        game.reset([{**start, "evader_0": (-5.0, 50.0, 0.0)}], mask=np.array([1, 0, 0]))
    assert np.array_equal(game.observe(), before)


def test_batched_evaluation_gives_the_same_outcomes():
    cfg = twocars.make_config()
    rng = np.random.default_rng(1)
    starts = [sample_start(cfg, rng) for _ in range(40)]
    policies = {"pursuer_0": pure_pursuit(cfg), "evader_0": seek_target(cfg)}
    single, batched = play_games(cfg, policies, starts), play_games_batched(cfg, policies, starts)
    for s, b in zip(single, batched, strict=True):
        assert s["outcomes"]["evader_0"]["outcome"] == b["outcomes"]["evader_0"]["outcome"]
        assert s["steps"] == b["steps"]
    seen = {s["outcomes"]["evader_0"]["outcome"] for s in single}
    assert {"captured", "reached_target"} <= seen  # both contact kinds were exercised


def test_vector_env_from_make_vec_with_next_step_autoreset():
    env = gymnasium.make_vec(
        "twocars/Pursuer-v0", num_envs=8, vectorization_mode="vector_entry_point"
    )
    assert isinstance(env, PursuerVectorEnv)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8, SIZE) and env.single_observation_space.contains(obs[0])
    ended = np.zeros(8, dtype=bool)
    for _ in range(200):
        obs, reward, term, trunc, info = env.step(np.full((8, 1), -0.3, np.float32))
        assert np.all(reward[ended] == 0.0) and not np.any(term[ended])  # the reset step
        ended = term | trunc
        assert np.all(info["outcome"][ended] > 0)
    env.close()


def test_vector_envs_with_the_same_seed_play_the_same_games():
    actions = np.random.default_rng(0).uniform(-1, 1, (150, 16, 1)).astype(np.float32)

    def play(env, first):  # the first observations, then observations and rewards
        steps = [env.step(a) for a in actions]
        return np.stack([first] + [o for o, *_ in steps]), np.stack([r for _, r, *_ in steps])

    def gym_run(seed):
        env = PursuerVectorEnv(num_envs=16)
        return play(env, env.reset(seed=seed)[0])

    def sb3_run(seed):
        from twocars.sb3 import BatchedVecEnv

        env = BatchedVecEnv(16, seed=seed)
        return play(env, env.reset())

    have_sb3 = importlib.util.find_spec("stable_baselines3") is not None  # the API tests run
    for run in (gym_run, sb3_run) if have_sb3 else (gym_run,):  # on the core packages too
        (obs, rewards), (again, rewards_again) = run(3), run(3)
        assert np.array_equal(obs, again) and np.array_equal(rewards, rewards_again)
        assert not np.array_equal(obs[0], run(4)[0][0])


def test_vector_env_matches_the_single_view():
    vec = PursuerVectorEnv(num_envs=2)
    single = gymnasium.make("twocars/Pursuer-v0")
    o_vec, _ = vec.reset(options={"initial_state": twocars.PAPER_TEST_START})
    o_one, _ = single.reset(options={"initial_state": twocars.PAPER_TEST_START})
    assert np.allclose(o_vec[0], o_one, atol=1e-4)
    for _ in range(60):
        o_vec, r_vec, t_vec, _, _ = vec.step(np.full((2, 1), 0.2, np.float32))
        o_one, r_one, t_one, trunc, _ = single.step(np.array([0.2], np.float32))
        assert np.allclose(o_vec[0], o_one, atol=1e-4) and r_vec[0] == pytest.approx(
            r_one, abs=1e-7
        )
        if t_one or trunc:
            break


def test_sb3_vecenv_adapter_trains_ppo():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from twocars.sb3 import BatchedVecEnv

    env = BatchedVecEnv(16, seed=0)
    obs = env.reset()
    assert obs.shape == (16, SIZE)
    ended = 0
    for _ in range(120):
        obs, rewards, dones, infos = env.step(np.full((16, 1), 0.1, np.float32))
        for done, info in zip(dones, infos, strict=True):
            if done:
                ended += 1
                assert info["terminal_observation"].shape == (SIZE,) and info["outcome"]
    assert ended > 0
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=128, seed=0, device="cpu")
    model.learn(total_timesteps=1024)
    assert model.num_timesteps >= 1024


def test_array_versions_of_the_scripted_laws_match():
    from twocars.policies import flee, pure_pursuit, seek_target

    rng = np.random.default_rng(0)
    obs = np.zeros((3000, SIZE), np.float32)
    obs[:, 10], obs[:, 11] = rng.uniform(11, 223, 3000), rng.uniform(25, 202, 3000)
    obs[:, 12], obs[:, 0] = rng.uniform(-3.14, 3.14, 3000), rng.uniform(-3.1, 3.1, 3000)
    obs[::10, 12] = rng.choice([0.0, np.pi / 2, -np.pi / 2, np.pi], 300)  # axis-aligned headings
    for law in (
        seek_target(twocars.make_config()),
        pure_pursuit(twocars.make_config()),
        flee(twocars.make_config("classic")),
    ):
        assert np.allclose([law(o) for o in obs], law.batch(obs), atol=1e-9)


@pytest.mark.parametrize("radius", [5.0, 49.2, 150.0])  # small, the evader's, arcs leaving
def test_dubins_paths_on_arrays_match_the_scalar_ones(radius):
    from twocars.dubins import best_cs_inside, best_cs_inside_batch

    rng = np.random.default_rng(1)
    rect = twocars.make_config().arena
    x, y = rng.uniform(rect[0], rect[2], 4000), rng.uniform(rect[1], rect[3], 4000)  # inside
    th = rng.uniform(-np.pi, np.pi, 4000)
    th[::8] = rng.choice([0.0, np.pi / 2, -np.pi / 2, np.pi], 500)  # axis-aligned headings
    for tx, ty in ((120.0, 110.0), (20.0, 200.0)):
        batch = best_cs_inside_batch(x, y, th, radius, tx, ty, rect)
        poses = zip(x, y, th, strict=True)
        scalar = np.array([best_cs_inside(*p, radius, tx, ty, rect) for p in poses])
        assert np.array_equal(batch[3], scalar[:, 3].astype(bool))  # inside the arena
        assert np.array_equal(batch[1], scalar[:, 1])  # turning direction
        assert np.allclose(batch[0], scalar[:, 0], rtol=0, atol=1e-9)
        assert np.allclose(batch[2], scalar[:, 2], rtol=0, atol=1e-9)
        assert 0 < batch[3].sum() < len(x)  # both cases met


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"n_pursuers": 2}, {"n_pursuers": 3, "n_evaders": 2}, {"target": None},
     {"capture_radius": 40.0}],  # a capture radius beyond start_min_distance
)  # fmt: skip
def test_bulk_sampler_meets_the_conditions_like_the_scalar_check(kwargs):
    from twocars.starts import conditions_batch, meets_conditions, sample_poses

    cfg = twocars.make_config(**kwargs)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = cfg.arena
    c = len(cfg.agents)
    draws = np.stack(
        [rng.uniform(x0 - 5, x1 + 5, (4000, c)), rng.uniform(y0 - 5, y1 + 5, (4000, c)),
         rng.uniform(-4, 4, (4000, c))], axis=-1,
    )  # fmt: skip
    mask = conditions_batch(cfg, draws)
    expected = [
        meets_conditions(cfg, dict(zip(cfg.agents, map(tuple, d), strict=True))) for d in draws
    ]
    assert mask.tolist() == expected and 0 < mask.sum() < len(mask)
    poses = sample_poses(cfg, np.random.default_rng(5), 50)
    assert poses.shape == (50, c, 3) and conditions_batch(cfg, poses).all()
    assert np.array_equal(poses, sample_poses(cfg, np.random.default_rng(5), 50))
    assert sample_poses(cfg, rng, 0).shape == (0, c, 3)
    gaps = np.hypot(
        *(poses[:, None, cfg.n_pursuers :, :2] - poses[:, : cfg.n_pursuers, None, :2]).T
    )
    assert (gaps > cfg.capture_radius).all()  # no game starts with a capture


def test_start_pool_hands_out_the_same_starts_whatever_the_sizes_taken():
    from twocars.starts import StartPool, conditions_batch

    cfg = twocars.make_config()
    pieces = StartPool(cfg, np.random.default_rng(9), size=64)
    parts = [pieces.take(k) for k in (3, 5, 0, 100, 2, 150)]
    whole = StartPool(cfg, np.random.default_rng(9), size=64).take(260)
    assert np.array_equal(np.concatenate(parts), whole)
    assert conditions_batch(cfg, whole).all() and len(np.unique(whole[:, 0, 0])) == 260
    with pytest.raises(ValueError, match="pool size"):
        StartPool(cfg, np.random.default_rng(), size=0)


def test_malloc_tuning_applies_on_glibc():
    import platform

    from twocars.malloc import keep_freed_memory

    if platform.system() == "Linux" and platform.libc_ver()[0] == "glibc":
        assert keep_freed_memory() is True
