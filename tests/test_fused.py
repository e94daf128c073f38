"""The compiled batched step (``twocars.fused``, numba) against the numpy one: the same games,
bit for bit; its checks refuse what the numpy path refuses."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import twocars
from twocars import fused
from twocars.batch import BatchGame
from twocars.starts import sample_poses

pytestmark = pytest.mark.skipif(not fused.AVAILABLE, reason="numba is not installed")

GAMES = [
    {},
    {"n_pursuers": 2},
    {"n_pursuers": 3, "n_evaders": 2},
    {"target": None},
    {"step_reward_weight": 0.5, "reward_far": 300.0},
    {"n_pursuers": 2, "n_evaders": 2, "target": None},
]


def _play(cfg, compiled: bool, angles: bool, steps: int = 500, n: int = 48) -> list:
    """A record of everything a game hands out or keeps, over ``steps`` random steps with
    the finished arenas restarted (some with headings that need wrapping) and some arenas
    observed on their own."""
    rng = np.random.default_rng(7)
    game = BatchGame(cfg, n, compiled=compiled, pymunk_angles=angles)
    assert game.compiled == compiled
    game.reset(rng=np.random.default_rng(3))
    record: list = [game.observe()]
    for k in range(steps):
        steering = rng.uniform(-1.3, 1.3, game.x.shape)
        record.extend(game.step(steering))
        record.extend([game.x.copy(), game.y.copy(), game.heading.copy(), game.turn.copy()])
        record.extend([game.alive.copy(), game.steps.copy(), game.capture_point.copy()])
        done = np.flatnonzero(game.over())
        if len(done):
            pose = sample_poses(cfg, rng, len(done))
            if k % 3 == 0:
                pose[..., 2] += 2 * np.pi  # to be wrapped: the numpy path's restart
            game.reset_poses(pose, done)
            record.append(game.observe(done))
        if k % 50 == 0:
            record.append(game.observe(np.array([n - 1, 0, 5])))
    record.append(game.poses())
    return record


@pytest.mark.parametrize("angles", [False, True])
@pytest.mark.parametrize("kwargs", GAMES)
def test_compiled_step_plays_the_numpy_games_bit_for_bit(kwargs, angles):
    cfg = twocars.make_config(**kwargs)
    numpy_record, compiled_record = (_play(cfg, c, angles) for c in (False, True))
    assert len(numpy_record) == len(compiled_record)
    for k, (a, b) in enumerate(zip(numpy_record, compiled_record, strict=True)):
        assert a.dtype == b.dtype and a.shape == b.shape, k
        assert np.array_equal(a, b, equal_nan=True), k


@pytest.mark.parametrize("kwargs", [{}, {"n_pursuers": 2}])
def test_the_numpy_steps_angles_are_libms_where_its_arctan2_is_not(kwargs, monkeypatch):
    """On AVX-512 machines numpy's ``arctan2`` is SIMD code a few ulps from libm's; the
    numpy step recomputes by libm the angles whose float32 it could change
    (``batch_numpy.libm_angles``). Played with an ``arctan2`` off by 1e-10 (relative), which
    changes a float32 angle in about 1% of calls, and the bound widened to match, the numpy
    step still plays the compiled step's games bit for bit."""
    from twocars import batch_numpy
    from twocars.observation import ARRAY

    def off(y: np.ndarray, x: np.ndarray) -> np.ndarray:
        a = np.arctan2(y, x)
        return a * (1.0 + 2.0**-33 * np.sign(np.sin(1e4 * a)))  # +-1.2e-10, deterministic

    cfg = twocars.make_config(**kwargs)
    compiled = _play(cfg, True, False, steps=300)
    monkeypatch.setattr(batch_numpy, "ARRAY", ARRAY._replace(atan2=off))
    monkeypatch.setattr(batch_numpy, "ARCTAN2_ULPS", 2**21)
    numpy_record = _play(cfg, False, False, steps=300)
    for k, (a, b) in enumerate(zip(numpy_record, compiled, strict=True)):
        assert np.array_equal(a, b, equal_nan=True), k


def test_compiled_step_refuses_non_finite_steering_and_keeps_the_state():
    game = BatchGame(twocars.make_config(), 4, compiled=True)
    game.reset(rng=np.random.default_rng(0))
    game.step(np.zeros((4, 2)))
    state = [a.copy() for a in (game.x, game.heading, game.turn, game.steps, game._cos)]
    steering = np.full((4, 2), 0.5)
    steering[2, 0] = np.nan
    with pytest.raises(ValueError, match="arena 2, pursuer_0 is not finite"):
        game.step(steering)
    after = (game.x, game.heading, game.turn, game.steps, game._cos)
    assert all(np.array_equal(a, b) for a, b in zip(state, after, strict=True))
    twin = BatchGame(twocars.make_config(), 4, compiled=False)
    twin.reset(rng=np.random.default_rng(0))
    twin.step(np.zeros((4, 2)))
    steering[2, 0] = 0.5
    assert np.array_equal(game.step(steering)[0], twin.step(steering)[0])


def test_compiled_restarts_refuse_what_the_checks_refuse():
    cfg = twocars.make_config()
    game = BatchGame(cfg, 3, compiled=True)
    game.reset(rng=np.random.default_rng(0))
    game.step(np.zeros((3, 2)))  # the restart kernel's path: after a step
    before = game.observe()
    pose = sample_poses(cfg, np.random.default_rng(1), 2)
    with pytest.raises(ValueError, match="distinct"):
        game.reset_poses(pose, [1, 1])
    with pytest.raises(ValueError, match=r"in \[0, 3\)"):
        game.reset_poses(pose, [0, 3])
    with pytest.raises(ValueError, match=r"in \[0, 3\)"):
        game.reset_poses(pose, [-1, 0])
    for entry, value, match in [
        (0, 500.0, "outside"),
        (2, np.nan, "finite"),
        (1, np.inf, "finite"),
    ]:
        bad = pose.copy()
        bad[1, 1, entry] = value
        with pytest.raises(ValueError, match=match):
            game.reset_poses(bad, [0, 2])
    assert np.array_equal(game.observe(), before)
    assert not game._fused.seen.any()  # the scratch mask is left clean
    game.reset_poses(pose, [2, 0])  # and a good restart goes through
    assert np.array_equal(game.x[[2, 0]], pose[..., 0])


def test_half_turns_beyond_the_series_take_numpys_step():
    cfg = twocars.make_config(pursuer_turn_rate=30.0)  # a half turn of 1.5 rad per step
    assert not BatchGame(cfg, 2).compiled


def test_the_numba_switch_and_its_absence():
    code = "from twocars.batch import BatchGame; import twocars; print(BatchGame(twocars.make_config(), 2).compiled)"
    env = {**os.environ, "TWOCARS_NUMBA": "0"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr


def test_compiled_needs_numba(monkeypatch):
    monkeypatch.setattr(fused, "AVAILABLE", False)
    with pytest.raises(ValueError, match=r"numba: pip install 'twocars\[fast\]'"):
        BatchGame(twocars.make_config(), 2, compiled=True)


def test_series_longer_than_the_kernels_take_are_refused():
    with pytest.raises(ValueError, match="up to 6"):
        fused.coefficients([1.0] * 7)
    assert fused.coefficients([1.0, 0.5]).tolist() == [1.0, 0.5, 0.0, 0.0, 0.0, 0.0]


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


def test_the_kernels_cache_is_keyed_by_their_sources(monkeypatch, tmp_path):
    """numba checks a cached kernel against its own file only: the cache's folder is named
    by the hash of every kernel source, so an edit of an inlined part elsewhere recompiles."""
    from twocars.fused import numbers

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    folder = numbers._cache_dir()
    assert folder is not None and folder.startswith(str(tmp_path / "twocars" / "numba"))
    package, sources = tmp_path / "copy", tmp_path / "copy" / "fused"
    sources.mkdir(parents=True)
    here = Path(numbers.__file__).parent
    for path in here.glob("*.py"):
        (sources / path.name).write_bytes(path.read_bytes())
    for name in ("outcomes.py", "observation.py"):  # their numbers are compiled in
        (package / name).write_bytes((here.parent / name).read_bytes())
    monkeypatch.setattr(numbers, "__file__", str(sources / "numbers.py"))
    assert numbers._cache_dir() == folder  # the same sources, the same folder
    (sources / "observe.py").write_text((sources / "observe.py").read_text() + "\n# edited\n")
    edited = numbers._cache_dir()
    assert edited != folder
    (package / "outcomes.py").write_text((package / "outcomes.py").read_text() + "\n# edited\n")
    assert numbers._cache_dir() not in (folder, edited)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert numbers._cache_dir() is None  # the user's own choice: numba's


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


@pytest.mark.parametrize("compiled", [False, True])
def test_observing_arenas_out_of_range_is_an_index_error(compiled):
    game = BatchGame(twocars.make_config(), 4, compiled=compiled)
    game.reset(rng=np.random.default_rng(0))
    with pytest.raises(IndexError):
        game.observe([1, 4])
    assert np.array_equal(game.observe([-1]), game.observe([3]))
    mask = np.array([True, False, True, False])
    assert np.array_equal(game.observe(mask), game.observe([0, 2]))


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


@pytest.mark.parametrize("kwargs", GAMES)
def test_compiled_rules_settle_crafted_contacts_as_the_numpy_rules(kwargs, monkeypatch):
    """``fused.resolve`` against ``twocars.rules`` (through the numpy step's ``_resolve`` and
    ``_end``) on contacts random games rarely make: several evaders of an arena caught at
    once, a capture, a target and a wall in one step, cars already out, time outs."""
    cfg = twocars.make_config(**kwargs)
    n, rng = 12, np.random.default_rng(11)
    games = [BatchGame(cfg, n, compiled=c) for c in (False, True)]
    c, n_p = games[0].n_cars, cfg.n_pursuers
    evaders = np.array([a * c + i for a in range(n) for i in range(n_p, c)])
    every = np.arange(n * c)
    for trial in range(150):
        playing = rng.random((n, c)) < 0.85
        steps = rng.integers(cfg.max_cycles - 3, cfg.max_cycles + 1, n)
        rewards = rng.normal(size=(n, c))
        k = rng.integers(0, 3 * n)
        pairs = np.stack([rng.choice(evaders, k), rng.choice(n_p, k)], axis=1)
        pairs[:, 1] += pairs[:, 0] // c * c  # a pursuer of the evader's arena
        on_target = np.sort(rng.choice(evaders, rng.integers(0, n), replace=False))
        outside = np.sort(rng.choice(every, rng.integers(0, n), replace=False))
        if cfg.target is None:
            on_target = on_target[:0]
        captures, reached = rng.integers(0, 2, (2, n))  # earlier tallies
        results = []
        for game in games:
            game.alive[:], game.steps[:], game.turn[:] = playing, steps, 1.0
            game._captures[:], game._reached[:], game.capture_point[:] = captures, reached, np.nan
            monkeypatch.setattr(game.grid, "contacts", lambda pairs=pairs: pairs.copy())
            r = rewards.copy()
            if game.compiled:
                outcome, out, terminated, truncated = game._fused.resolve(
                    playing.copy(), r, outside, on_target, cfg.max_cycles
                )
            else:
                outcome = np.zeros((n, c), dtype=np.int64)
                out = game._resolve(playing.copy(), outcome, r, outside, on_target)
                game._end(out, outcome, r, cfg.max_cycles)
                terminated = playing & (outcome > 0) & (outcome != 4)
                truncated = playing & (outcome == 4)
            results.append([outcome, out, terminated, truncated, r, game.alive, game.turn,
                            game._captures, game._reached, game.capture_point])  # fmt: skip
        for a, b in zip(*results, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"trial {trial}")
        assert not games[1]._fused.marked.any()  # the scratch mask left zeroed


def _libm(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    import math

    return np.array([math.atan2(a, b) for a, b in zip(y.tolist(), x.tolist(), strict=True)])


def test_the_observations_arctangents_are_libms_rounded_to_float32():
    """``twocars.fused.arctan``: the series stays well within its bound; eps and the
    target's angle are float32(math.atan2) bit for bit, at random, on the cases the bound
    sends to libm (values next to a float32's rounding edge) and at zeros and non-finite
    numbers."""
    from twocars.fused import arctan
    from twocars.observation import wrap_array

    rng = np.random.default_rng(5)
    n = 200_000
    y = rng.normal(size=n) * 10.0 ** rng.uniform(-9, 4, n)
    x = rng.normal(size=n) * 10.0 ** rng.uniform(-9, 4, n)
    # angles half-way between two float32s: the float64 value's rounding is on the edge
    edge = rng.uniform(-np.pi, np.pi, 20_000).astype(np.float32).astype(np.float64)
    edge = edge + np.spacing(edge.astype(np.float32)).astype(np.float64) / 2
    special = np.array([0.0, -0.0, 1.0, -1.0, 5e-324, -1e-310, 1e308, np.inf, -np.inf, np.nan])
    sy, sx = (a.ravel() for a in np.meshgrid(special, special))
    y = np.concatenate([y, np.sin(edge), sy])
    x = np.concatenate([x, np.cos(edge), sx])
    exact = _libm(y, x)

    series = np.empty(len(y))
    arctan.atan2_series(y, x, series)
    finite = np.isfinite(exact) & ((x != 0) | (y != 0)) & np.isfinite(x) & np.isfinite(y)
    rel = np.abs(series[finite] - exact[finite]) / np.maximum(np.abs(exact[finite]), 1e-300)
    assert rel.max() < arctan.ERROR / 100
    assert np.isnan(series[~finite]).all()  # what the bound cannot settle goes to libm

    # through the step's own kernel (``fused.bearings``): one car per row, eps of (y, x)
    # and the target's angle of the same (y, x) from a random heading
    from twocars.fused.observe import EPS, T_ANGLE

    heading = rng.uniform(-3 * np.pi, 3 * np.pi, len(y))
    heading[:1000] = exact[:1000] + np.pi  # wrap's edge: heading - atan2 near +-pi
    args = np.empty((6, len(y), 1))
    args[0, :, 0], args[1, :, 0], args[2, :, 0], args[3, :, 0] = y, y, x, x
    obs = np.zeros((len(y), 1, twocars.observation.SIZE), dtype=np.float32)
    fused.bearings(np.arange(len(y)), heading[:, None], True, obs, args)
    eps, angle = obs[:, 0, EPS], obs[:, 0, T_ANGLE]
    assert np.array_equal(eps.view(np.int32), exact.astype(np.float32).view(np.int32))
    want = wrap_array(heading - exact).astype(np.float32)
    assert np.array_equal(angle.view(np.int32), want.view(np.int32))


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

    def unsettled(x, y, theta, alive, step, paths, flags, out, rows):
        out[:] = np.where(alive, np.nan, 0.0)
        rows[: alive.sum()] = np.flatnonzero(alive)
        return int(alive.sum())

    monkeypatch.setattr(seek, "_choose", unsettled)
    exact = play()
    assert all(np.array_equal(a, b) for a, b in zip(settled, exact, strict=True))
