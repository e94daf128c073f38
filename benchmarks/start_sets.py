"""A scenario's start sets, drawn by its seeded sampler and filter and cached on disk with
what they cost (the candidates the filter judged) and, for evaluation sets, the reference
time of every start (``Scenario.reference_times``: with the N-player reference, a game
each), so that every run of a sweep shares them.

A set is cached under what it is drawn from, not the scenario's name (``start_key``): the
game, the start filter, the reference (evaluation sets), the kind, seed and count. Scenarios
that differ only in their agents or opponents (the paper's game against the scripted, a
learning, a swerving evader, or best responses) share one file, drawn once."""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.training import draw_starts
from benchmarks.scenarios import Scenario, function_name, get_scenario
from twocars.io import write_json_atomic
from twocars.starts import Start, validate_start

CACHE_FORMAT = "twocars-starts"
CACHE_VERSION = 2
"""2: the cache keeps how many candidates the start filter judged (``StartDraw.tried``) and
an evaluation set's reference times."""


@dataclass(frozen=True)
class StartDraw:
    """A drawn start set and what its filter cost."""

    starts: list[Start]
    tried: int
    """The candidates meeting conditions 1-2 that the scenario's start filter judged (with
    no filter: the starts drawn). ``len(starts) / tried`` is the share of such starts the
    filter keeps: with the N-player one, the share the reference wins."""
    reference: list[float] | None = None
    """Each start's reference time (s, inf: none) for an evaluation set of a scenario with
    a reference; else None."""

    def summary(self, scenario: Scenario) -> dict[str, Any]:
        """The record's ``starts``: the filter, the candidates it judged and kept."""
        return {
            "filter": function_name(scenario.start_filter),
            "tried": self.tried,
            "kept": len(self.starts),
        }


class _Counted:
    """A start filter counting the candidates it judges."""

    def __init__(self, accept: Any) -> None:
        self.accept, self.calls = accept, 0

    def __call__(self, config: Any, start: Start) -> bool:
        self.calls += 1
        return bool(self.accept(config, start))


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(starts: list[Start]) -> list[dict[str, list[float]]]:
    return [{a: [float(v) for v in pose] for a, pose in s.items()} for s in starts]


def _cache_header(scenario: Scenario, kind: str, seed: int, n: int) -> dict[str, Any]:
    """What a start set is drawn from (the scenario's name is not part of it): a cache
    holding another's is not used."""
    game = {
        "config": scenario.config().to_dict(),
        "start_filter": function_name(scenario.start_filter),
        "reference": function_name(scenario.reference) if kind == "eval" else None,
    }
    return {
        "format": CACHE_FORMAT,
        "version": CACHE_VERSION,
        "kind": kind,
        "seed": seed,
        "n": n,
        "config_hash": _digest(game),
    }


def _read_cache(
    path: Path, header: dict[str, Any], config: Any, expect_reference: bool
) -> StartDraw:
    """The starts of a cache file, checked against ``header``, its hash and the game
    (every start through ``validate_start``); ``ValueError`` saying what is wrong."""
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"unreadable ({type(err).__name__})") from None
    if not isinstance(data, dict):
        raise ValueError(f"not a start-set cache (a {type(data).__name__})")
    for name, value in header.items():
        if data.get(name) != value:
            raise ValueError(f"{name} is {data.get(name)!r}, expected {value!r}")
    starts = data.get("starts")
    if not isinstance(starts, list) or len(starts) != header["n"]:
        count = len(starts) if isinstance(starts, list) else "no"
        raise ValueError(f"holds {count} starts, expected {header['n']}")
    checked = [validate_start(config, s) for s in starts]
    if data.get("starts_hash") != _digest(_plain(checked)):
        raise ValueError("the starts do not match their hash")
    tried = data.get("tried")
    if isinstance(tried, bool) or not isinstance(tried, int) or tried < len(checked):
        raise ValueError(f"tried is {tried!r}, expected an integer >= {len(checked)}")
    times = data.get("reference")
    if times is not None:  # strict JSON: null for an infinite time
        if not isinstance(times, list) or len(times) != len(checked):
            raise ValueError("the reference times are not one per start")
        if not all(t is None or (isinstance(t, int | float) and t > 0) for t in times):
            raise ValueError("the reference times must be > 0 or null")
        times = [math.inf if t is None else float(t) for t in times]
    if (times is not None) != expect_reference:
        raise ValueError("reference times " + ("missing" if expect_reference else "not expected"))
    return StartDraw(checked, tried, times)


def _stem(header: dict[str, Any]) -> str:
    return f"{header['kind']}-seed{header['seed']}-n{header['n']}-{header['config_hash'][:16]}"


def start_key(scenario_name: str, kind: str, seed: int, n: int) -> str:
    """The cache file's stem of a scenario's start set: the same for every scenario whose
    set is drawn from the same game, filter and reference (``_cache_header``)."""
    header = _cache_header(get_scenario(scenario_name), kind, seed, n)
    return _stem(header)


def start_set(scenario_name: str, kind: str, seed: int, n: int, cache: str = "") -> list[Start]:
    """A scenario's training (``kind='train'``) or evaluation starts (``draw_start_set``)."""
    return draw_start_set(scenario_name, kind, seed, n, cache).starts


def draw_start_set(scenario_name: str, kind: str, seed: int, n: int, cache: str = "") -> StartDraw:
    """A scenario's training (``kind='train'``) or evaluation starts (these with their
    reference times when the scenario has a reference), cached on disk. A cache is used
    only if it holds the starts drawn for this scenario's game, kind, seed and count (and
    they match their hash); otherwise it is drawn again, with a warning naming it."""
    scenario = get_scenario(scenario_name)
    config = scenario.config()
    header = _cache_header(scenario, kind, seed, n)
    path = Path(cache) / f"{_stem(header)}.json" if cache else None
    with_reference = kind == "eval" and scenario.reference is not None
    if path is not None and (path.exists() or path.is_symlink()):
        try:
            return _read_cache(path, header, config, with_reference)
        except ValueError as err:
            warnings.warn(f"start cache {path}: {err}; drawing it again", stacklevel=2)
    accept = scenario.filter()
    counted = None if accept is None else _Counted(accept)
    starts = draw_starts(config, n, seed, counted)
    times = scenario.reference_times(starts) if with_reference else None
    drawn = StartDraw(starts, n if counted is None else counted.calls, times)
    if path is not None:
        if path.is_dir():
            raise IsADirectoryError(f"start cache {path} is a directory")
        plain = _plain(drawn.starts)
        write_json_atomic(
            path,
            {**header, "starts_hash": _digest(plain), "tried": drawn.tried,
             "reference": drawn.reference, "starts": plain},
        )  # fmt: skip
    return drawn
