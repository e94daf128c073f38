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


@pytest.mark.parametrize("compiled", [False, True])
def test_observing_arenas_out_of_range_is_an_index_error(compiled):
    game = BatchGame(twocars.make_config(), 4, compiled=compiled)
    game.reset(rng=np.random.default_rng(0))
    with pytest.raises(IndexError):
        game.observe([1, 4])
    assert np.array_equal(game.observe([-1]), game.observe([3]))
    mask = np.array([True, False, True, False])
    assert np.array_equal(game.observe(mask), game.observe([0, 2]))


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
