"""The one agent interface that every agent of the benchmark has, and its file format.

An agent drives one car from that car's observation (``twocars.observation``):

- ``act(obs, explore=False) -> float``: the steering delta in [-1, 1];
- ``learn(obs, action, reward, next_obs, terminated, truncated)``: one online update inside
  the game loop (agents that do not learn online leave it a no-op);
- ``begin_game()``: called at every reset (clears per-game state);
- ``train(budget, seed)``: its own training loop, for agents that have one (PPO);
- ``save(path)`` / ``Agent.load(path)``: atomic, and loading checks what it reads.

The project's own agents save an ``.npz`` of arrays plus a JSON header (read with
``allow_pickle=False``: loading never executes code). The header names the agent, its role,
the observation layout it was trained on, its hyper-parameters and the game's config.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from typing import Any, ClassVar

import numpy as np

from twocars.config import GameConfig
from twocars.io import write_bytes_atomic
from twocars.observation import NAMES

FORMAT = "twocars-agent"
FORMAT_VERSION = 1
ROLES = ("pursuer", "evader")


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

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore the learned state from ``arrays`` (validated by the subclass)."""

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
    def load(cls, path: str | os.PathLike[str]) -> Agent:
        """Read an agent saved by ``save``; a corrupt file, another agent's file or another
        observation layout raises ``AgentFileError``."""
        header, arrays = read_agent_file(path)
        if cls is not Agent and header["agent"] != cls.name:
            raise AgentFileError(f"{path} holds a {header['agent']!r} agent, not {cls.name!r}")
        if cls is Agent:
            from agents.registry import agent_class

            cls = agent_class(header["agent"])  # type: ignore[assignment]
        config = GameConfig.from_kwargs(**header["config"])
        agent = cls(config, role=header["role"], **header["hyperparameters"])  # type: ignore[call-arg]
        try:
            agent.load_arrays(arrays)
        except (KeyError, ValueError) as err:
            raise AgentFileError(f"{path}: {err}") from err
        return agent


def read_agent_file(path: str | os.PathLike[str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The header and arrays of an agent file, checked."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise AgentFileError(f"{path} is not a readable agent file: {err}") from err
    if "__header__" not in arrays:
        raise AgentFileError(f"{path} has no twocars agent header")
    try:
        header = json.loads(str(arrays.pop("__header__")))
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
    return header, arrays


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
