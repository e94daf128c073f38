"""Batched arenas on several cores (``twocars.workers``): the games of one core, bit for bit."""

import numpy as np
import pytest

import twocars
from twocars.batch import BatchGame
from twocars.starts import sample_poses
from twocars.workers import ShardedBatchGame


@pytest.mark.parametrize(
    ("overrides", "n", "workers"),
    [({}, 23, 2), ({"n_pursuers": 3, "n_evaders": 2}, 17, 3), ({"target": None}, 9, 2)],
)
def test_shards_play_the_games_of_one_batch_bit_for_bit(overrides, n, workers):
    cfg = twocars.make_config(**overrides)
    rng = np.random.default_rng(3)
    pool = sample_poses(cfg, rng, 32)
    actions = rng.uniform(-1.0, 1.0, (8, n, len(cfg.agents)))
    one = BatchGame(cfg, n)
    with ShardedBatchGame(cfg, n, workers=workers) as many:
        for game in (one, many):
            game.reset_poses(pool[np.arange(n) % 32], np.arange(n))
        assert one.observe().tobytes() == many.observe().tobytes()
        restarted = 0
        for k in range(250):
            for a, b in zip(one.step(actions[k % 8]), many.step(actions[k % 8]), strict=True):
                assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), k
            done = np.flatnonzero(one.over())
            assert np.array_equal(done, np.flatnonzero(many.over()))
            poses = pool[(k + np.arange(len(done))) % 32]
            one.reset_poses(poses, done)
            many.reset_poses(poses, done)
            restarted += len(done)
        assert restarted > n  # the restarts were played too
        for name in ("x", "y", "heading", "alive", "steps"):
            assert np.array_equal(getattr(one, name), getattr(many, name)), name


def test_seeded_resets_draw_as_one_batch():
    cfg = twocars.make_config()
    one = BatchGame(cfg, 6)
    with ShardedBatchGame(cfg, 6, workers=2) as many:
        one.reset(rng=np.random.default_rng(5))
        many.reset(rng=np.random.default_rng(5))
        assert np.array_equal(one.observe(), many.observe())


def test_errors_name_the_problem():
    cfg = twocars.make_config()
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        ShardedBatchGame(cfg, 4, workers=0)
    with ShardedBatchGame(cfg, 4, workers=2) as game:
        with pytest.raises(RuntimeError, match=r"step\(\) before reset\(\)"):
            game.step(np.zeros((4, 2)))
        game.reset(rng=np.random.default_rng(0))
        with pytest.raises(ValueError, match="not finite"):
            game.step(np.full((4, 2), np.nan))
        with pytest.raises(ValueError, match="must have shape"):
            game.step(np.zeros((3, 2)))
        with pytest.raises(ValueError, match="inside the arena|arena indices"):
            game.reset_poses(np.zeros((1, 2, 3)), np.array([7]))
        game.step(np.zeros((4, 2)))  # still usable after the errors
    game.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        game.step(np.zeros((4, 2)))


@pytest.mark.parametrize("spin", [0.0, 0.001])
def test_sleeping_workers_wake_to_each_command(spin):
    """Workers that sleep at once (spin 0) or after an idle while are woken by the next
    command, and the games are still one batch's."""
    import time

    cfg = twocars.make_config()
    one = BatchGame(cfg, 8)
    with ShardedBatchGame(cfg, 8, workers=3, spin=spin) as many:
        for game in (one, many):
            game.reset(rng=np.random.default_rng(4))
        for k in range(30):
            if k % 10 == 0:
                time.sleep(0.02)  # longer than the spin: the workers go to sleep
            steering = np.full((8, 2), 0.3 * (-1) ** k)
            for a, b in zip(one.step(steering), many.step(steering), strict=True):
                assert a.tobytes() == b.tobytes(), k
    with pytest.raises(ValueError, match="spin must be a number of seconds >= 0"):
        ShardedBatchGame(cfg, 4, workers=2, spin=-1.0)
