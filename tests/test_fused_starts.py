"""The start sampler compiled (``twocars.fused.starts``) against numpy's: the same starts
in the same order, and the same conditions on their edges."""

from __future__ import annotations

import math

import numpy as np
import pytest

import twocars
from twocars import fused
from twocars.starts import sample_poses

pytestmark = pytest.mark.skipif(not fused.AVAILABLE, reason="needs numba")


@pytest.mark.parametrize(
    "kwargs",
    [{}, {"n_pursuers": 2}, {"n_pursuers": 3, "n_evaders": 2}, {"target": None},
     {"capture_radius": 40.0}, {"start_min_distance": 0.0}],
)  # fmt: skip
def test_compiled_start_draws_are_numpys(kwargs, monkeypatch):
    """The same starts, in the same order, from the same generator, whichever computes the
    conditions; and the generator left in the same state."""
    cfg = twocars.make_config(**kwargs)
    monkeypatch.setattr(fused, "ENABLED", True)
    rng = np.random.default_rng(11)
    compiled, after = sample_poses(cfg, rng, 3000), rng.random()
    monkeypatch.setattr(fused, "ENABLED", False)
    rng = np.random.default_rng(11)
    assert np.array_equal(compiled, sample_poses(cfg, rng, 3000)) and after == rng.random()


@pytest.mark.parametrize("kwargs", [{}, {"n_pursuers": 2}, {"target": None}])
def test_compiled_start_conditions_on_their_edges_are_numpys(kwargs):
    """Candidates on the edges the compiled test settles by libm (a distance equal to the
    least allowed, a pursuer as far from the target as the evader, an evader square to its
    pursuer's heading) and a hair off them: ``conditions_batch``'s mask."""
    from twocars.starts import conditions_batch

    cfg = twocars.make_config(**kwargs)
    rng = np.random.default_rng(8)
    x0, y0, x1, y1 = cfg.arena
    m, c, n_p = cfg.start_margin, len(cfg.agents), cfg.n_pursuers
    k = 6000
    pose = np.stack(
        [rng.uniform(x0 + m, x1 - m, (k, c)), rng.uniform(y0 + m, y1 - m, (k, c)),
         rng.uniform(-np.pi, np.pi, (k, c))], axis=-1,
    )  # fmt: skip
    hair = rng.choice([0.0, 1e-15, -1e-15, 1e-12, -1e-12, 1e-9, -1e-9], k)
    third = k // 3
    # the first evader at the least distance (times 1 + hair) straight ahead of pursuer 0
    d = cfg.start_min_distance * (1.0 + hair[:third])
    pose[:third, n_p, 0] = pose[:third, 0, 0] + d * np.cos(pose[:third, 0, 2])
    pose[:third, n_p, 1] = pose[:third, 0, 1] + d * np.sin(pose[:third, 0, 2])
    # square to pursuer 0's heading, a hair in front or behind
    side = slice(third, 2 * third)
    h = pose[side, 0, 2]
    along = 60.0 * hair[side]
    pose[side, n_p, 0] = pose[side, 0, 0] - 60.0 * np.sin(h) + along * np.cos(h)
    pose[side, n_p, 1] = pose[side, 0, 1] + 60.0 * np.cos(h) + along * np.sin(h)
    if cfg.target is not None:  # pursuer 0 mirrored through the target's vertical
        tx, ty = cfg.target
        rest = slice(2 * third, k)
        pose[rest, 0, 0] = 2 * tx - pose[rest, n_p, 0] * (1.0 + hair[rest])
        pose[rest, 0, 1] = pose[rest, n_p, 1]
    bounds = np.array([x0 + m, y0 + m, x1 - m, y1 - m])
    tx, ty = cfg.target or (0.0, 0.0)
    kept = np.empty_like(pose)  # the candidates as drawn: 0 + 1 * pose is pose exactly
    found = fused.draw_starts(
        pose, np.zeros(3), np.ones(3), n_p, bounds, cfg.start_min_distance,
        cfg.capture_radius, cfg.target is not None, tx, ty,
        cfg.car_radius + cfg.target_radius + m, kept,
    )  # fmt: skip
    expected = conditions_batch(cfg, pose)
    ok = np.zeros(k, dtype=bool)  # the kept candidates' rows (they are kept in order)
    rows = {row.tobytes(): j for j, row in enumerate(pose)}
    ok[[rows[row.tobytes()] for row in kept[:found]]] = True
    heads = pose[:, :n_p, 2].ravel()[:3000]
    if all(np.cos(v) == math.cos(v) and np.sin(v) == math.sin(v) for v in heads):
        assert np.array_equal(ok, expected)
    else:  # numpy's own SIMD cosine and sine (AVX-512): equal but on condition 2's edge
        a = pose[:, n_p:, None, 0] - pose[:, None, :n_p, 0]  # (k, evaders, pursuers)
        b = pose[:, n_p:, None, 1] - pose[:, None, :n_p, 1]
        h = pose[:, None, :n_p, 2]
        dot = a * np.cos(h) + b * np.sin(h)
        edge = (np.abs(dot) < 1e-12 * (np.abs(a) + np.abs(b))).any(axis=(1, 2))
        assert np.array_equal(ok[~edge], expected[~edge])
    assert 0 < expected[:third].sum() < third and 0 < expected[side].sum() < third
