"""The one agent interface that every agent of the benchmark has, and its file format.

An agent drives one car from that car's observation (``twocars.observation``):

- ``act(obs, explore=False) -> float``: the steering delta in [-1, 1];
- ``learn(obs, action, reward, next_obs, terminated, truncated)``: one online update inside
  the game loop (agents that do not learn online leave it a no-op);
- ``begin_game()``: called at every reset (clears per-game state);
- ``train(budget, seed)``: its own training loop, for agents that have one (PPO);
- ``save(path)`` / ``Agent.load(path)``: atomic, and loading checks what it reads.

The project's own agents (PPO too) save an ``.npz`` of plain arrays plus a JSON header, read
without pickle: loading never executes code from the file. The header names the agent, its
role, the observation layout it was trained on, its hyper-parameters and the game's config;
it may name only a registered agent or an installed ``twocars.agents`` entry point (a
plug-in's module runs its own code when imported: that is by design), anything else needs
the class passed explicitly. Every member's declared name, dtype, shape and size is checked
against what the agent expects before its data is read.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import types
import typing
import zipfile
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from twocars.config import GameConfig
from twocars.io import write_bytes_atomic
from twocars.observation import NAMES

FORMAT = "twocars-agent"
FORMAT_VERSION = 1
ROLES = ("pursuer", "evader")
MAX_FILE_BYTES = 256 * 2**20
"""Cap on the arrays' total declared size in an agent file."""
MAX_HEADER_BYTES = 2**20
"""Cap on the JSON header's declared size."""
MAX_MEMBERS = 4096
"""Cap on the number of arrays in an agent file."""
ArraySpec = tuple[tuple[int, ...], str]
"""An expected array: its shape and the dtype kinds accepted (``"f"``, ``"iu"``...)."""
_JSON_NAMES = {str: "a string", dict: "an object"}


class AgentFileError(ValueError):
    """A saved agent that cannot be loaded: corrupt, another agent's, another layout."""


class Agent:
    """Base class: subclasses set ``name`` and implement ``act`` (and ``learn``)."""

    name: ClassVar[str] = "agent"
    learns: ClassVar[bool] = False
    """Whether ``learn`` does anything (the benchmark trains only agents that learn)."""

    def __init__(self, config: GameConfig, role: str = "pursuer") -> None:
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}; valid roles: {ROLES}")
        self.config = config
        self.role = role

    # ---- acting and learning --------------------------------------------------------------
    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        raise NotImplementedError

    def __call__(self, obs: np.ndarray) -> float:
        """Greedy action: an agent is a policy (``twocars.policies.Policy``)."""
        return self.act(obs, explore=False)

    def begin_game(self) -> None:
        """Called at the start of every game."""

    def learn(
        self,
        obs: np.ndarray,
        action: float,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> None:
        """One online update from a transition."""

    def seed(self, seed: int | None) -> None:
        """Seed the agent's own random generator (exploration)."""

    def set_budget(self, games: int) -> None:
        """Fit the agent's own training schedule to a budget of ``games`` games."""

    @classmethod
    def unsupported(cls, config: GameConfig, role: str) -> str | None:
        """Why this agent cannot play ``role`` in ``config`` (None: it can)."""
        return None

    # ---- saving ---------------------------------------------------------------------------
    def hyperparameters(self) -> dict[str, Any]:
        """JSON-serialisable constructor arguments (besides config and role)."""
        return {}

    def arrays(self) -> dict[str, np.ndarray]:
        """The learned state as named arrays."""
        return {}

    def array_specs(self) -> dict[str, ArraySpec]:
        """The arrays a file of this agent holds: name -> (shape, accepted dtype kinds).
        Loading checks a file's members against them before reading any data. By default
        the names, shapes and kinds of this (freshly built) agent's ``arrays()``."""
        return {k: (a.shape, array_kinds(a.dtype)) for k, a in self.arrays().items()}

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore the learned state from ``arrays`` (names and shapes are already those of
        ``array_specs``; the values are validated by the subclass)."""

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the agent to ``path`` (.npz) atomically."""
        header = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "agent": self.name,
            "role": self.role,
            "observation": list(NAMES),
            "hyperparameters": self.hyperparameters(),
            "config": self.config.to_dict(),
        }
        buffer = io.BytesIO()
        np.savez(buffer, __header__=np.array(json.dumps(header)), **self.arrays())
        write_bytes_atomic(path, buffer.getvalue())

    @classmethod
    def load(
        owner,  # noqa: N804 - ``cls`` is the keyword naming the class to build
        path: str | os.PathLike[str],
        cls: type[Agent] | None = None,
    ) -> Agent:
        """Read an agent saved by ``save``. ``Agent.load(path)`` builds the class the header
        names, which must be a registered agent or an installed ``twocars.agents`` entry
        point; ``Mine.load(path)`` or ``Agent.load(path, cls=Mine)`` builds ``Mine``. A
        corrupt or malformed file, another agent's file or another observation layout raises
        ``AgentFileError``; no code from the file runs (no pickle, no import it chooses)."""
        target = cls if cls is not None else (None if owner is Agent else owner)
        if target is not None and not (isinstance(target, type) and issubclass(target, Agent)):
            raise TypeError(f"cls must be a subclass of agents.base.Agent, got {target!r}")
        with AgentFile(path) as file:
            header = file.header
            name = header["agent"]
            if target is None:
                target = _header_class(name, path)
            elif name not in (target.name, class_spec(target)):
                raise AgentFileError(f"{path} holds a {name!r} agent, not {target.name!r}")
            try:
                config = GameConfig.from_kwargs(**header["config"])
            except (TypeError, ValueError) as err:
                raise AgentFileError(f"{path}: the header's config is invalid: {err}") from err
            try:
                agent = target(config, role=header["role"], **header["hyperparameters"])  # type: ignore[call-arg]
            except (TypeError, ValueError) as err:
                raise AgentFileError(
                    f"{path}: the header's hyperparameters do not fit {target.__name__}: {err}"
                ) from err
            try:
                specs = agent.array_specs()
            except (TypeError, ValueError) as err:
                raise AgentFileError(f"{path}: {err}") from err
            arrays = file.arrays(specs)
        try:
            agent.load_arrays(arrays)
        except (KeyError, TypeError, ValueError) as err:
            raise AgentFileError(f"{path}: {err}") from err
        return agent


def class_spec(cls: type) -> str:
    """``"module:Class"`` naming ``cls``."""
    return f"{cls.__module__}:{cls.__qualname__}"


def _header_class(name: str, path: str | os.PathLike[str]) -> type[Agent]:
    """The class a header names: a registered agent or an installed entry point only."""
    from agents.registry import agent_class

    try:
        return agent_class(name, specs=False)
    except ValueError as err:
        raise AgentFileError(
            f"{path} names the agent {name!r}, which is neither registered nor an installed "
            f"'twocars.agents' entry point ({err}); a file never chooses a module to import: "
            "pass the class, Mine.load(path) or Agent.load(path, cls=Mine)"
        ) from err


def array_kinds(dtype: np.dtype) -> str:
    """The dtype kinds a saved array may have in place of one of ``dtype``."""
    return {"f": "f", "i": "iu", "u": "iu", "b": "b"}.get(dtype.kind, dtype.kind)


def read_agent_file(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The header and arrays of an agent file, checked (every array numeric, its declared
    size within the file cap; ``Agent.load`` also checks them against the agent)."""
    with AgentFile(path) as file:
        return file.header, file.arrays(None)


class AgentFile:
    """An agent file open for reading: the zip's members and the header are checked on
    opening; ``arrays(specs)`` checks each member's declared name, dtype, shape and size
    against ``specs`` before reading its data (nothing is unpickled)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = path
        try:
            self._zip = zipfile.ZipFile(path)
        except FileNotFoundError:
            raise
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
            raise AgentFileError(f"{path} is not a readable agent file: {err}") from err
        try:
            self.members = self._check_members()
            self.header = self._read_header()
        except BaseException:
            self._zip.close()
            raise

    def __enter__(self) -> AgentFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self._zip.close()

    def _check_members(self) -> dict[str, zipfile.ZipInfo]:
        infos = self._zip.infolist()
        names = {info.filename for info in infos}
        if "data" in names and ("policy.pth" in names or "_stable_baselines3_version" in names):
            raise AgentFileError(
                f"{self.path} is a Stable-Baselines3 zip, whose 'data' entry is cloudpickle "
                "(loading it can run any code): it is not loaded. To convert a file you "
                "trust: PPOAgent.from_sb3_zip(path, trust=True).save(new_path)"
            )
        if len(infos) > MAX_MEMBERS:
            raise AgentFileError(f"{self.path} has {len(infos)} members (at most {MAX_MEMBERS})")
        total = sum(info.file_size for info in infos)
        if total > MAX_FILE_BYTES:
            raise AgentFileError(
                f"{self.path} declares {total} bytes of arrays (at most {MAX_FILE_BYTES})"
            )
        members: dict[str, zipfile.ZipInfo] = {}
        for info in infos:
            if not info.filename.endswith(".npy") or info.filename[:-4] in members:
                raise AgentFileError(f"{self.path} has an unexpected member {info.filename!r}")
            members[info.filename[:-4]] = info
        return members

    def _read_header(self) -> dict[str, Any]:
        path = self.path
        if "__header__" not in self.members:
            raise AgentFileError(f"{path} has no twocars agent header")
        raw = self._read("__header__", ((), "U"), MAX_HEADER_BYTES)
        try:
            header = json.loads(str(raw))
        except json.JSONDecodeError as err:
            raise AgentFileError(f"{path} has a corrupt header: {err}") from err
        if not isinstance(header, dict) or header.get("format") != FORMAT:
            raise AgentFileError(f"{path} is not a twocars agent file")
        if header.get("version") != FORMAT_VERSION:
            raise AgentFileError(f"{path} has format version {header.get('version')}, expected 1")
        if header.get("observation") != list(NAMES):
            raise AgentFileError(
                f"{path} was saved for the observation layout {header.get('observation')}, "
                f"not this version's {list(NAMES)}"
            )
        for key, kind in (("agent", str), ("role", str), ("config", dict)):
            if key not in header:
                raise AgentFileError(f"{path}: the header has no {key!r}")
            if not isinstance(header[key], kind):
                raise AgentFileError(
                    f"{path}: the header's {key!r} must be {_JSON_NAMES[kind]}, "
                    f"got {type(header[key]).__name__} {header[key]!r}"
                )
        if "hyperparameters" not in header:
            raise AgentFileError(f"{path}: the header has no 'hyperparameters'")
        if not isinstance(header["hyperparameters"], dict):
            raise AgentFileError(
                f"{path}: the header's 'hyperparameters' must be an object, "
                f"got {type(header['hyperparameters']).__name__}"
            )
        if header["role"] not in ROLES:
            raise AgentFileError(f"{path}: unknown role {header['role']!r}; valid: {ROLES}")
        if not header["agent"]:
            raise AgentFileError(f"{path}: the header's 'agent' is empty")
        return header

    def arrays(self, specs: Mapping[str, ArraySpec] | None) -> dict[str, np.ndarray]:
        """The arrays, each checked against ``specs`` (name: (shape, dtype kinds)) before
        it is read: a missing or unexpected name, another dtype or shape raises
        ``AgentFileError``. ``specs=None``: any numeric arrays (within the size cap)."""
        names = sorted(set(self.members) - {"__header__"})
        if specs is not None:
            missing = sorted(set(specs) - set(names))
            if missing:
                raise AgentFileError(
                    f"{self.path} holds a {self.header['agent']!r} agent without its arrays "
                    f"{missing}"
                )
            unexpected = sorted(set(names) - set(specs))
            if unexpected:
                raise AgentFileError(
                    f"{self.path} has arrays a {self.header['agent']!r} agent does not have: "
                    f"{unexpected}"
                )
        return {
            name: self._read(name, None if specs is None else specs[name], MAX_FILE_BYTES)
            for name in names
        }

    def _read(self, name: str, spec: ArraySpec | None, cap: int) -> np.ndarray:
        """One member: its .npy header checked against ``spec``, then its data."""
        path, info = self.path, self.members[name]
        if info.file_size > cap:
            raise AgentFileError(f"{path}: {name} declares {info.file_size} bytes (cap {cap})")
        try:
            with self._zip.open(info) as f:
                version = np.lib.format.read_magic(f)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
                elif version == (2, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
                else:
                    raise ValueError(f"unsupported .npy version {version}")
                kinds = "biuf" if spec is None else spec[1]
                if dtype.hasobject or dtype.kind not in kinds or dtype.fields is not None:
                    raise AgentFileError(
                        f"{path}: {name} must be an array of kind {kinds!r}, got dtype {dtype}"
                    )
                if spec is not None and tuple(shape) != tuple(spec[0]):
                    raise AgentFileError(
                        f"{path}: {name} must have shape {tuple(spec[0])}, got {tuple(shape)}"
                    )
                count = math.prod(shape)
                nbytes, stored = count * dtype.itemsize, info.file_size - f.tell()
                if nbytes != stored:
                    raise AgentFileError(
                        f"{path}: {name} declares shape {tuple(shape)} of {dtype} ({nbytes} "
                        f"bytes) with {stored} bytes of data"
                    )
                data = f.read(nbytes)
        except AgentFileError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
            raise AgentFileError(f"{path}: {name} is not a readable array: {err}") from err
        if len(data) != nbytes:
            raise AgentFileError(f"{path}: {name} is truncated")
        array = np.frombuffer(data, dtype=dtype, count=count)
        if fortran:
            return array.reshape(shape[::-1]).transpose().copy()
        return array.reshape(shape).copy()


class PolicyAgent(Agent):
    """An agent that applies a fixed steering law (``twocars.policies``-style callable)."""

    def __init__(self, config: GameConfig, role: str = "pursuer") -> None:
        super().__init__(config, role)
        self.policy = self.make_policy(config)
        if hasattr(self.policy, "batch"):  # the law's array version (batched arenas use it)
            self.batch = self.policy.batch

    def make_policy(self, config: GameConfig) -> Any:
        raise NotImplementedError

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        return self.policy(obs)


def check_types(params: Any) -> None:
    """Raise ``TypeError`` naming the first field of the dataclass instance ``params`` whose
    value does not have its annotated type (int, float, str, bool, tuples of them; a bool
    is not a number, an int is a float)."""
    hints = typing.get_type_hints(type(params))
    for field in dataclasses.fields(params):
        value = getattr(params, field.name)
        if not _has_type(value, hints[field.name]):
            raise TypeError(f"{field.name} must be {_type_name(hints[field.name])}, got {value!r}")


def _has_type(value: Any, hint: Any) -> bool:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return True
    if hint is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_has_type(v, args[0]) for v in value)
        return len(value) == len(args) and all(map(_has_type, value, args))
    if origin in (typing.Union, types.UnionType):
        return any(_has_type(value, a) for a in args)
    return isinstance(value, hint)


def _type_name(hint: Any) -> str:
    plain = typing.get_origin(hint) is None and isinstance(hint, type)
    return hint.__name__ if plain else str(hint)


def check_counter(name: str, value: np.ndarray) -> int:
    """A saved counter: a non-negative integer scalar (``ValueError`` otherwise)."""
    value = np.asarray(value)
    if value.shape != () or value.dtype.kind not in "iu":
        raise ValueError(f"{name} must be an integer scalar, got {value.dtype} {value.shape}")
    if int(value) < 0:
        raise ValueError(f"{name} must be >= 0, got {int(value)}")
    return int(value)
