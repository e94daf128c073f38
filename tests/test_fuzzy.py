"""Fuzzy inference against an independent computation by hand."""

from __future__ import annotations

import numpy as np
import pytest

from agents.facl import FACL, TABLE_3
from agents.fuzzy import FuzzySystem, Partition, Triangle
from twocars.config import GameConfig
from twocars.observation import SIZE, index


def test_triangle_by_hand():
    t = Triangle(-1.0, 0.0, 2.0)
    assert t(-1.0) == 0.0 and t(0.0) == 1.0 and t(2.0) == 0.0
    assert t(-0.5) == pytest.approx(0.5) and t(1.0) == pytest.approx(0.5) and t(5.0) == 0.0
    shoulder = Triangle(1.0, 2.0, 3.0, right_shoulder=True)
    assert shoulder(10.0) == 1.0 and shoulder(1.5) == pytest.approx(0.5)


@pytest.mark.parametrize(("a", "b", "c"), [(1.0, 0.0, 2.0), (0.0, 3.0, 2.0), (0.0, 0.0, 0.0)])
def test_triangle_validation_names_the_problem(a, b, c):
    with pytest.raises(ValueError, match="a <= b <= c|zero width"):
        Triangle(a, b, c)
    with pytest.raises(ValueError, match="finite"):
        Triangle(float("nan"), 0.0, 1.0)


def test_partition_is_ruspini_and_matches_the_fast_path():
    part = Partition(-2.0, 2.0, 5)
    xs = np.linspace(-3, 3, 121)
    mu = part.memberships(xs)
    assert np.allclose(mu.sum(axis=1), 1.0)
    for x, row in zip(xs, mu, strict=True):
        k, w = part.locate(float(x))
        fast = np.zeros(5)
        fast[k] += 1 - w
        fast[k + 1] += w
        assert np.allclose(fast, row)
    ks, ws = part.locate_many(xs)
    assert [(int(k), float(w)) for k, w in zip(ks, ws, strict=True)] == [
        part.locate(float(x)) for x in xs
    ]
    # Fig. 18: NB peaks at -2 and saturates to the left; ZE is 0.5 at +-0.5
    assert mu[0, 0] == 1.0 and part.memberships(0.5)[2] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="low < high"):
        Partition(1.0, -1.0)


def test_tsk_output_by_hand():
    sys = FuzzySystem([Partition(-2, 2), Partition(-1.5, 1.5)], TABLE_3)
    # eps = -1.5: NB 0.5, NS 0.5; eps_dot = 0.375: ZE 0.5, PS 0.5
    phi = sys.strengths(np.array([-1.5, 0.375]))
    expected = np.zeros((5, 5))
    expected[0:2, 2:4] = 0.25
    assert np.allclose(phi.reshape(5, 5), expected)
    by_hand = 0.25 * (TABLE_3[0, 2] + TABLE_3[0, 3] + TABLE_3[1, 2] + TABLE_3[1, 3])
    assert sys(np.array([-1.5, 0.375])) == pytest.approx(by_hand)
    batch = np.array([[-1.5, 0.375], [0.0, 0.0], [9.0, -9.0]])
    out = sys(batch)
    assert (
        out.shape == (3,)
        and out[1] == pytest.approx(0.0)
        and out[2] == pytest.approx(TABLE_3[4, 0])
    )
    g0, g1, surface = sys.surface(n=11)
    assert surface.shape == (11, 11)


def test_facl_fast_path_equals_the_general_system():
    agent = FACL(GameConfig())
    rng = np.random.default_rng(0)
    system = agent.actor_system()
    i = index(*agent.params.inputs)
    for _ in range(200):
        obs = np.zeros(SIZE, np.float32)
        obs[i] = rng.uniform([-3, -2], [3, 2])
        assert agent.output(obs) == pytest.approx(float(system(obs[i].astype(np.float64))))
