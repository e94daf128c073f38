"""The compiled scripted laws against their numpy versions: the evader's Dubins paths
(``twocars.fused.dubins``) and its steering settled without libm (``twocars.fused.seek``),
read in place from the game's observations, the classic game's wall-aware evader
(``twocars.fused.evasion``): the same steering, bit for bit, and the same games."""

from __future__ import annotations

import numpy as np
import pytest

import twocars
from twocars import fused
from twocars.batch import BatchGame
from twocars.observation import SIZE
from twocars.policies import seek_target, steer_many

pytestmark = pytest.mark.skipif(not fused.AVAILABLE, reason="numba is not installed")


@pytest.mark.parametrize("scale", [0.5, 1.0, 3.0])
def test_compiled_dubins_paths_are_numpys(scale):
    from twocars.dubins import best_cs_inside_batch

    cfg = twocars.make_config()
    rng = np.random.default_rng(11)
    x0, y0, x1, y1 = cfg.arena
    n = 20000
    x, y = rng.uniform(x0 - 5, x1 + 5, n), rng.uniform(y0 - 5, y1 + 5, n)
    theta = rng.uniform(-4.0, 4.0, n)
    x[:5], y[:5] = cfg.target  # on the target: the turning circles' degenerate cases
    x[5:10], y[5:10] = x0 + 1.0, y0 + 1.0  # in a corner: arcs that leave the arena
    radius = scale * cfg.evader_speed / cfg.evader_turn_rate
    paths = [
        best_cs_inside_batch(x, y, theta, radius, *cfg.target, cfg.arena, compiled=c)
        for c in (False, True)
    ]
    for a, b in zip(*paths, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert 0 < paths[0][3].sum() < n and (paths[0][1] < 0).any() and (paths[0][1] > 0).any()


@pytest.mark.parametrize("scale", [0.5, 1.0, 2.5])
def test_the_compiled_exact_steering_is_numpys(scale):
    """``fused.dubins.exact_steering`` (libm's functions, some rows of the poses) steers as
    numpy's exact paths do: bit for bit where numpy's trigonometry is libm's (as on machines
    without AVX-512), else within a few ulps of the in-between steering; a full turn, none
    or a NaN exactly as numpy's everywhere."""
    import math

    from twocars.dubins import best_cs_inside_batch
    from twocars.fused import dubins as fused_dubins
    from twocars.policies import seek_target

    cfg = twocars.make_config()
    law = seek_target(cfg)
    radius, step = scale * law.speed / law.turn_rate, law.turn_rate * law.dt
    rng = np.random.default_rng(17)
    x0, y0, x1, y1 = cfg.arena
    n = 50_000
    x, y = rng.uniform(x0 - 10, x1 + 10, n), rng.uniform(y0 - 10, y1 + 10, n)
    theta = rng.uniform(-4.0, 4.0, n)
    x[:5], y[:5] = cfg.target  # on the target
    x[5], theta[6], y[7] = np.nan, np.inf, -np.inf  # not finite
    with np.errstate(invalid="ignore"):
        _, sigma, alpha, _ = best_cs_inside_batch(x, y, theta, radius, *cfg.target, cfg.arena,
                                                  compiled=False)  # fmt: skip
        numpys = np.where(alpha < 1e-6, 0.0, sigma * np.minimum(alpha / step, 1.0))
    rows = np.flatnonzero(rng.random(n) < 0.3)  # some rows, in order, as fused.seek leaves them
    rows = np.concatenate([np.arange(8), rows[rows >= 8]])
    out = np.full(n, 7.0)
    rect = np.array(cfg.arena, dtype=np.float64)
    fused_dubins.exact_steering(x, y, theta, rows, radius, *cfg.target, rect, step, out)
    others = np.setdiff1d(np.arange(n), rows)
    assert (out[others] == 7.0).all()  # only the rows written
    got, want = out[rows], numpys[rows]
    assert np.array_equal(np.isnan(got), np.isnan(want)) and np.isnan(want).sum() >= 2
    finite = ~np.isnan(want)
    partial = finite & (np.abs(want) < 1) & (want != 0)
    assert 50 < partial.sum() < finite.sum()  # the in-between steering is exercised
    assert np.array_equal(got[finite & ~partial], want[finite & ~partial])
    sample, u = theta[rows[finite]][:2000], rng.uniform(-1.0, 1.0, (2, 2000))
    libm = all(np.sin(v) == math.sin(v) and np.cos(v) == math.cos(v) for v in sample) and all(
        np.arccos(a) == math.acos(a) and np.arctan2(a, b) == math.atan2(a, b) for a, b in u.T
    )
    if libm:
        assert np.array_equal(got[finite], want[finite])
    else:  # numpy's own SIMD functions: within their last bits
        assert np.allclose(got[partial], want[partial], rtol=0, atol=1e-12)
    assert np.array_equal(law._exact(x[rows], y[rows], theta[rows], radius, step), out[rows],
                          equal_nan=True)  # fmt: skip


def test_compiled_wall_aware_evader_is_the_law_row_by_row():
    from twocars.evasion import evade
    from twocars.observation import index

    cfg = twocars.make_config(target=None)
    law = evade(cfg)
    rng = np.random.default_rng(5)
    game = BatchGame(cfg, 64)
    game.reset(rng=rng)
    rows = []
    for _ in range(150):
        rows.append(game.observe()[:, 1].copy())
        game.step(rng.uniform(-1, 1, game.x.shape))
        done = game.over()
        if done.any():
            game.reset(mask=done, rng=rng)
    obs = np.concatenate(rows)
    near = obs[:1500].copy()  # poses by the walls: the law's fallback steerings
    x, heading = (int(i) for i in index("x", "heading"))
    near[:, x] = rng.uniform(cfg.arena[0] + 3, cfg.arena[0] + 40, len(near))
    near[:, heading] = rng.uniform(-np.pi, np.pi, len(near))
    obs = np.concatenate([obs, near])
    expected = np.array([law.steer(row) for row in obs])  # the law in Python
    assert np.array_equal(law.batch(obs), expected)
    assert [law(row) for row in obs[:300]] == expected[:300].tolist()  # one at a time too
    fallback = np.isin(expected, [-0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75])  # STEERINGS
    assert len(np.unique(expected)) > 10 and fallback.any() and (np.abs(expected) == 1.0).any()


def test_compiled_laws_refuse_what_they_would_read_past():
    from twocars.dubins import best_cs_inside_batch
    from twocars.evasion import evade

    law = evade(twocars.make_config(target=None))
    with pytest.raises(ValueError, match="rows of 14 entries"):
        law.batch(np.zeros((3, 5), np.float32))
    cfg = twocars.make_config()
    with pytest.raises(ValueError, match="broadcast"):
        best_cs_inside_batch(np.zeros(3), np.zeros(2), np.zeros(3), 50.0, *cfg.target, cfg.arena)
    one = best_cs_inside_batch(np.array([100.0, 200.0]), 150.0, 0.3, 50.0, *cfg.target, cfg.arena)
    both = best_cs_inside_batch(
        np.array([100.0, 200.0]), np.full(2, 150.0), np.full(2, 0.3), 50.0, *cfg.target, cfg.arena
    )
    assert all(np.array_equal(a, b) for a, b in zip(one, both, strict=True))


def _evader_poses(cfg, games: int = 12) -> np.ndarray:
    """The scripted evader's (x, y, heading) rows, float32 as it sees them, over games
    against random pursuers: turns, straights, the last step of a turn, captures."""
    from twocars.observation import index

    cols = [int(k) for k in index("x", "y", "heading")]
    env = twocars.parallel_env(config=cfg)
    evader = env.possible_agents[-1]
    rng = np.random.default_rng(2)
    rows = []
    for g in range(games):
        obs, _ = env.reset(seed=g)
        while env.agents:
            rows.append(obs[evader][cols])
            actions = {a: rng.uniform(-1, 1, 1).astype(np.float32) for a in env.agents}
            obs, *_ = env.step(actions)
    return np.array(rows, dtype=np.float32)


@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_the_settled_evader_steering_is_the_exact_paths(scale):
    """``twocars.fused.seek``: wherever it settles a pose, its steering is the exact paths'
    (``SeekPoint._exact``), at random, along the evader's games, with the target within a
    hair of a turning circle, and with arcs grazing the walls; it settles nearly all."""
    from twocars.fused import seek
    from twocars.policies import seek_target

    cfg = twocars.make_config()
    law = seek_target(cfg)
    radius, step = scale * law.speed / law.turn_rate, law.turn_rate * law.dt
    rng = np.random.default_rng(13)
    x0, y0, x1, y1 = cfg.arena
    tx, ty = cfg.target
    n = 100_000
    pose = np.stack(
        [rng.uniform(x0 - 10, x1 + 10, n), rng.uniform(y0 - 10, y1 + 10, n),
         rng.uniform(-np.pi, np.pi, n)], axis=1,
    ).astype(np.float32)  # fmt: skip
    games = _evader_poses(cfg)
    # the target on a turning circle, or a hair off it: the pose's circle centre at R (1 + d)
    d = np.repeat([0.0, 1e-13, 1e-10, 1e-7, 1e-6, 1e-4], 200)
    phi, th = rng.uniform(-np.pi, np.pi, len(d)), rng.uniform(-np.pi, np.pi, len(d))
    cx, cy = tx + radius * (1 + d) * np.cos(phi), ty + radius * (1 + d) * np.sin(phi)
    near = np.stack([cx + radius * np.sin(th), cy - radius * np.cos(th), th], axis=1)
    # an arc's extreme point on a wall, or a hair off it (the left turn's rightmost point)
    e = np.repeat([0.0, 1e-12, 1e-9, 1e-6], 300)
    th2 = rng.uniform(-np.pi, np.pi, len(e))
    wall_x = x1 - radius + e - (-radius * np.sin(th2))  # cx + R = x1 + e
    graze = np.stack([wall_x, rng.uniform(y0, y1, len(e)), th2], axis=1)
    for rows, most in ((pose, 0.98), (games, 0.9), (near, 0.0), (graze, 0.0)):
        x, y, theta = (np.ascontiguousarray(rows[:, k], dtype=np.float64) for k in range(3))
        exact = law._exact(x, y, theta, radius, step)
        out = np.empty(len(x))
        alive = np.ones(len(x), dtype=bool)
        unsettled = seek.steer(x, y, theta, alive, radius, tx, ty, np.array(cfg.arena), step, out)
        settled = ~np.isnan(out)
        assert np.array_equal(unsettled, np.flatnonzero(~settled)) and settled.mean() >= most
        assert np.array_equal(out[settled], exact[settled])
        assert set(np.unique(out[settled])) <= {-1.0, 0.0, 1.0}
    law_scaled = type(law)(law.point, law.turn_rate, law.speed * scale, law.dt, law.arena)
    obs = np.zeros((len(games), twocars.observation.SIZE), dtype=np.float32)
    from twocars.observation import index

    obs[:, [int(k) for k in index("x", "y", "heading")]] = games
    x, y, theta = (obs[:, int(k)].astype(np.float64) for k in index("x", "y", "heading"))
    exact = law_scaled._exact(x, y, theta, radius, step)
    assert np.array_equal(law_scaled.batch(obs), exact)  # the law: settled and exact rows


def test_the_vector_envs_games_are_the_same_with_the_evader_settled_or_exact(monkeypatch):
    """The Gymnasium vector env's games with ``twocars.fused.seek`` and with every evader
    pose sent to the exact paths: the same observations, rewards and ends, bit for bit."""
    import gymnasium

    from twocars.fused import seek

    def play() -> list:
        env = gymnasium.make_vec(
            "twocars/Pursuer-v0", num_envs=64, vectorization_mode="vector_entry_point"
        )
        obs, _ = env.reset(seed=4)
        rng = np.random.default_rng(4)
        record = [obs]
        for _ in range(400):
            obs, reward, term, trunc, _ = env.step(rng.uniform(-1, 1, (64, 1)).astype(np.float32))
            record += [obs, reward, term, trunc]
        env.close()
        return record

    settled = play()

    def unsettled(x, y, theta, alive, radius, tx, ty, rect, step, out):
        out[:] = np.where(alive, np.nan, 0.0)
        return np.flatnonzero(alive)

    monkeypatch.setattr(seek, "steer", unsettled)
    exact = play()
    assert all(np.array_equal(a, b) for a, b in zip(settled, exact, strict=True))


def test_the_evader_read_in_place_is_its_batch_of_the_rows_alive(monkeypatch):
    """``batch_alive`` on a strided column of the game's observations, with cars out of
    their games: ``batch`` of the rows alive, 0 for the others, compiled and with numpy."""
    cfg = twocars.make_config()
    law = seek_target(cfg)
    rng = np.random.default_rng(3)
    x0, y0, x1, y1 = cfg.arena
    n = 3000
    obs = rng.uniform(-1.0, 1.0, (n, 2, SIZE)).astype(np.float32)
    from twocars.observation import index

    columns = [int(k) for k in index("x", "y", "heading")]
    obs[:, 1, columns[0]] = rng.uniform(x0, x1, n)
    obs[:, 1, columns[1]] = rng.uniform(y0, y1, n)
    obs[:, 1, columns[2]] = rng.uniform(-np.pi, np.pi, n)
    obs[:5, 1, columns[0]] = np.nan  # a car out of its game keeps whatever it last saw
    alive = rng.random((n, 2)) < 0.9
    alive[:5, 1] = False
    rows = np.flatnonzero(alive[:, 1])
    expected = np.zeros(n)
    expected[rows] = law.batch(obs[rows, 1])
    assert 0.0 < np.mean(expected != 0.0) < 1.0
    for enabled in (True, False):
        monkeypatch.setattr(fused, "ENABLED", enabled)
        assert np.array_equal(law.batch_alive(obs[:, 1], alive[:, 1]), expected)
        assert np.array_equal(steer_many([law], obs[:, 1:], alive[:, 1:])[:, 0], expected)
