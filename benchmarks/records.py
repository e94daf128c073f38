"""A run's JSON record: its key, reading one from disk, and checking it against the schema.

A record is what ``benchmarks.runner.execute`` returns::

    {"run_id": str, "key": str, "spec": {RunSpec's fields}, "status": "ok" | "failed",
     "wall_time_s": number,
     # status "ok":
     "metrics": {"capture_rate": number | null, ... every column of the report},
     "training": null | {"games": int, "env_steps": int, "wall_time_s": number,
                         "curve": [{"games": int, "capture_rate": number | null, ...}]},
     "robustness": {label: {"capture_rate": number | null, ...}},  # scenario.robustness
     "test_start": {"paths": {car: [[x, y], ...]}, "outcome": str,  # scenario.test_start
                    "time": number | null, "point": [x, y]},       # (pursuer_0's ending)
     "reference": {"solver": str | null, "agent": str | null, "note": str},
     "starts": {"filter": str | null, "tried": int, "kept": int},  # the evaluation starts
     "agent_files": [str],  # --save-agents: the trained agents, in <out>/agents/
     # status "failed":
     "error": str, "traceback": str}

``null`` is a missing figure (written for NaN: the files are strict JSON), e.g.
``mean_time_ratio`` in a scenario without a reference. ``spec.scenario`` is a scenario's
name or its plug-in spec (``"module:name"``).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

SPEC_FIELDS: dict[str, type] = {
    "agent": str,
    "scenario": str,
    "seed": int,
    "budget": int,
    "n_eval": int,
    "curve_every": int,
    "curve_games": int,
    "cache": str,
    "track": str,
}
"""RunSpec's fields and their types."""

METRICS = (
    "capture_rate",
    "escape_rate",
    "mean_capture_time",
    "mean_time_ratio",
    "train_wall_time_s",
    "env_steps",
)
"""The figures every ok record has (number, or null when missing)."""
OPTIONAL_METRICS = ("exploitability", "br_capture_rate")
"""The figures of some scenarios' records only (``Scenario.best_response``)."""

RATES = ("capture_rate", "escape_rate", "br_capture_rate")


def run_key(spec: Mapping[str, Any]) -> str:
    """What a run computes, as a hash: its spec without the start cache's folder (where
    the shared starts are kept changes nothing, the starts themselves are checked). A
    paper-track spec hashes without its track: records written before there were tracks
    keep their keys (and resume)."""
    content = {k: v for k, v in spec.items() if k != "cache"}
    if content.get("track") == "paper":
        del content["track"]
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class RecordError(ValueError):
    """A record that does not follow the schema."""


def _number(value: Any, where: str, missing_ok: bool = True) -> None:
    if value is None and missing_ok:
        return
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RecordError(
            f"{where} must be a number{' or null' if missing_ok else ''}, got {value!r}"
        )
    if not math.isfinite(value):
        raise RecordError(f"{where} must be finite, got {value!r}")


def _integer(value: Any, where: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise RecordError(f"{where} must be an integer, got {value!r}")


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise RecordError(f"{where} must be an object, got {type(value).__name__}")
    return value


def _rate(value: Any, where: str) -> None:
    _number(value, where)
    if value is not None and not 0.0 <= value <= 1.0:
        raise RecordError(f"{where} must be in [0, 1], got {value!r}")


def _figures(figures: Any, where: str, required: tuple[str, ...]) -> None:
    figures = _mapping(figures, where)
    for name in required:
        if name not in figures:
            raise RecordError(f"{where} has no {name!r}")
    for name, value in figures.items():
        (_rate if name in RATES else _number)(value, f"{where}.{name}")


def validate_record(record: Any) -> dict[str, Any]:
    """``record`` if it follows the schema (see the module's docstring); else ``RecordError``
    saying what is wrong."""
    record = _mapping(record, "the record")
    for name in ("run_id", "spec", "status", "wall_time_s"):
        if name not in record:
            raise RecordError(f"the record has no {name!r}")
    if not isinstance(record["run_id"], str):
        raise RecordError(f"run_id must be a string, got {record['run_id']!r}")
    spec = _mapping(record["spec"], "spec")
    if "track" not in spec:  # written before there were tracks: the paper's
        spec = record["spec"] = {**spec, "track": "paper"}
    if set(spec) != set(SPEC_FIELDS):
        raise RecordError(f"spec must have exactly the fields {sorted(SPEC_FIELDS)}")
    for name, kind in SPEC_FIELDS.items():
        if kind is int:
            _integer(spec[name], f"spec.{name}")
        elif not isinstance(spec[name], kind):
            raise RecordError(f"spec.{name} must be a {kind.__name__}, got {spec[name]!r}")
    if "key" in record and record["key"] != run_key(spec):
        raise RecordError("key does not match the spec")
    _number(record["wall_time_s"], "wall_time_s", missing_ok=False)
    status = record["status"]
    if status == "failed":
        if not isinstance(record.get("error"), str):
            raise RecordError("a failed record needs its error (a string)")
        return record
    if status != "ok":
        raise RecordError(f"status must be 'ok' or 'failed', got {status!r}")
    if "metrics" not in record:
        raise RecordError("an ok record has no 'metrics'")
    _figures(record["metrics"], "metrics", METRICS)
    training = record.get("training")
    if training is not None:
        training = _mapping(training, "training")
        for name in ("games", "env_steps"):
            _integer(training.get(name), f"training.{name}")
        _number(training.get("wall_time_s"), "training.wall_time_s", missing_ok=False)
        curve = training.get("curve")
        if not isinstance(curve, list):
            raise RecordError("training.curve must be a list")
        for k, point in enumerate(curve):
            _figures(point, f"training.curve[{k}]", ("games", "capture_rate"))
    if spec["track"] not in ("paper", "converged"):
        raise RecordError(f"spec.track must be 'paper' or 'converged', got {spec['track']!r}")
    files = record.get("agent_files", [])
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        raise RecordError(f"agent_files must be a list of file names, got {files!r}")
    if "robustness" in record:
        for label, figures in _mapping(record["robustness"], "robustness").items():
            _figures(figures, f"robustness[{label!r}]", ("capture_rate",))
    if "test_start" in record:
        _test_start(_mapping(record["test_start"], "test_start"))
    if "reference" in record:  # (records written before references were named have none)
        reference = _mapping(record["reference"], "reference")
        for name in ("solver", "agent", "note"):
            value = reference.get(name)
            if not (isinstance(value, str) or (value is None and name != "note")):
                raise RecordError(f"reference.{name} must be a string, got {value!r}")
    if "starts" in record:
        starts = _mapping(record["starts"], "starts")
        if not (starts.get("filter") is None or isinstance(starts.get("filter"), str)):
            raise RecordError(f"starts.filter must be a string or null, got {starts['filter']!r}")
        for name in ("tried", "kept"):
            _integer(starts.get(name), f"starts.{name}")
        if not 0 <= starts["kept"] <= starts["tried"]:
            raise RecordError(f"starts must have 0 <= kept <= tried, got {starts}")
    return record


def _test_start(test: dict[str, Any]) -> None:
    if not isinstance(test.get("outcome"), str):
        raise RecordError("test_start.outcome must be a string")
    _number(test.get("time"), "test_start.time")
    if not isinstance(test.get("point"), list) or len(test["point"]) != 2:
        raise RecordError("test_start.point must be [x, y]")
    for v in test["point"]:
        _number(v, "test_start.point", missing_ok=False)
    paths = _mapping(test.get("paths"), "test_start.paths")
    for car in ("pursuer_0", "evader_0"):  # every game has them; the plot draws them
        if car not in paths:
            raise RecordError(f"test_start.paths has no {car!r}")
    for car, path in paths.items():
        if not isinstance(path, list) or not path:
            raise RecordError(f"test_start.paths[{car!r}] must be a list of [x, y]")
        for p in path:
            if not isinstance(p, list) or len(p) != 2:
                raise RecordError(f"test_start.paths[{car!r}] must be a list of [x, y]")
            for v in p:
                _number(v, f"test_start.paths[{car!r}]", missing_ok=False)


def read_record(path: Path) -> dict[str, Any]:
    """The record in ``path``, checked; ``RecordError`` if it cannot be read or is invalid
    (a directory, not UTF-8, not JSON, not following the schema). Bare ``NaN`` tokens of
    older records are read as ``null``."""
    try:
        if path.is_dir():
            raise RecordError("is a directory")
        text = path.read_bytes().decode("utf-8")
        record = json.loads(text, parse_constant=lambda _: None)
    except UnicodeDecodeError as err:
        raise RecordError(f"is not UTF-8 ({err.reason} at byte {err.start})") from None
    except json.JSONDecodeError as err:
        raise RecordError(f"is not JSON ({err.msg}, line {err.lineno})") from None
    except OSError as err:
        raise RecordError(f"cannot be read ({err.strerror or err})") from None
    return validate_record(record)


def figure(value: Any) -> float:
    """A record's figure as a float: ``null`` (or anything not a number) is missing, NaN."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return float("nan")
    return float(value)
