"""The agent file format: an ``.npz`` of plain arrays plus a JSON header, read without pickle.

The header names the agent, its role, the observation layout it was trained on, its
hyper-parameters and the game's config. ``AgentFile`` checks the zip's members and the
header on opening, and every member's declared name, dtype, shape and size against what
the agent expects before its data is read (``agents.base.Agent.load`` builds the agent).
"""

from __future__ import annotations

import json
import math
import os
import tokenize
import zipfile
from collections.abc import Mapping
from typing import Any

import numpy as np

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
        except (
            OSError,
            ValueError,
            EOFError,
            SyntaxError,
            tokenize.TokenError,
            zipfile.BadZipFile,
        ) as err:  # (numpy parses the header's text as Python)
            raise AgentFileError(f"{path}: {name} is not a readable array: {err}") from err
        if len(data) != nbytes:
            raise AgentFileError(f"{path}: {name} is truncated")
        array = np.frombuffer(data, dtype=dtype, count=count)
        if fortran:
            return array.reshape(shape[::-1]).transpose().copy()
        return array.reshape(shape).copy()
