"""The config: paper defaults, validation that names the field, presets."""

from __future__ import annotations

import math

import pytest

import twocars
from twocars.config import FIELDS, GameConfig, make_config, parse_overrides


def test_defaults_are_the_papers():
    cfg = GameConfig()
    assert cfg.pursuer_speed == 19.8 and cfg.evader_speed == 11.235
    assert math.isclose(cfg.pursuer_turn_radius, 100.56, rel_tol=1e-3)
    assert math.isclose(cfg.evader_turn_radius, 49.17, rel_tol=1e-3)
    assert cfg.dt == 0.09
    assert cfg.arena == (11.0, 25.0, 223.0, 202.0) and cfg.target == (200.0, 113.0)
    assert cfg.capture_radius == 10.0 and cfg.car_radius == 5.0
    assert cfg.agents == ["pursuer_0", "evader_0"]


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("pursuer_speed", -1.0),
        ("evader_speed", 0.0),
        ("dt", 0.0),
        ("capture_radius", 0.0),
        ("capture_radius", -3.0),
        ("pursuer_turn_rate", float("nan")),
        ("n_pursuers", 0),
        ("n_evaders", 1.5),
        ("max_cycles", 0),
        ("target", (300.0, 113.0)),
        ("target", (11.0, 113.0)),
        ("arena", (10.0, 10.0, 5.0, 50.0)),
        ("dt", 1.0),
    ],
)
def test_invalid_values_name_the_field(key, value):
    with pytest.raises(ValueError, match=key):
        make_config(**{key: value})


@pytest.mark.parametrize(
    "overrides",
    [
        {"dt": 1.0},  # the pursuer, the faster car
        {"pursuer_speed": 10.0, "evader_speed": 30.0, "dt": 0.5, "target": None},
        {"evader_speed": 60.0},  # at the paper's dt, 5.4 px: past the 5 px car radius
        {"dt_jitter": 0.02, "dt_range": (0.05, 0.3)},  # the longest jittered step
    ],
)
def test_a_step_that_could_jump_a_car_past_a_wall_or_another_car_is_refused(overrides):
    # pymunk tests contacts at the end of a step only: a car moving more than its radius in
    # one could pass through a wall, the target or the other car (a fast evader did)
    with pytest.raises(ValueError, match="too long: an? (pursuer|evader) would move"):
        make_config(**overrides)
    make_config(evader_speed=55.0)  # 4.95 px a step: within the radius


def test_unknown_key_is_named():
    with pytest.raises(ValueError, match="pursuer_sped"):
        make_config(pursuer_sped=3.0)
    with pytest.raises(ValueError, match="pursuer_sped"):
        twocars.parallel_env(pursuer_sped=3.0)


def test_unusual_but_legal_games_are_allowed():
    cfg = make_config(pursuer_speed=10.0, evader_speed=12.0)
    assert cfg.pursuer_speed < cfg.evader_speed


def test_presets_and_replace():
    assert make_config("classic").target is None
    with pytest.raises(ValueError, match="unknown preset"):
        make_config("nope")
    cfg = GameConfig().replace(n_pursuers=2)
    assert cfg.n_pursuers == 2 and cfg.agents[:2] == ["pursuer_0", "pursuer_1"]
    assert GameConfig.from_kwargs(**GameConfig().to_dict()) == GameConfig()
    assert set(GameConfig().to_dict()) == set(FIELDS)


def test_command_line_overrides_are_literals_checked_by_field():
    got = parse_overrides(["pursuer_turn_rate=0.3", "arena=(0, 0, 300, 200)", "target=None"])
    assert got == {"pursuer_turn_rate": 0.3, "arena": (0, 0, 300, 200), "target": None}
    assert make_config(**got).arena == (0, 0, 300, 200)
    assert parse_overrides([]) == {}
    with pytest.raises(ValueError, match="not KEY=VALUE"):
        parse_overrides(["pursuer_turn_rate"])
    with pytest.raises(ValueError, match="not a literal"):
        parse_overrides(["dt=__import__('os').getcwd()"])  # no code is run
    with pytest.raises(ValueError, match="unknown config keys"):
        parse_overrides(["pursuer_turn_rat=0.3"])
    with pytest.raises(ValueError, match="pursuer_turn_rate"):
        parse_overrides(["pursuer_turn_rate=-1"])
