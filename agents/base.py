"""The one agent interface of the benchmark: what every agent does and declares.

An agent drives one car from that car's observation (``twocars.observation``):

- ``act(obs, explore=False) -> float``: the steering delta in [-1, 1]; an agent is also a
  policy, ``agent(obs)`` being its greedy ``act``;
- ``batch(obs) -> ndarray``: the greedy steering for each row of a (k, SIZE) array;
- ``begin_game()`` at every reset, ``end_game()`` after every training game;
- ``learn(obs, action, reward, next_obs, terminated, truncated)``: one online update;
- ``train(games, opponents, starts=(), seed=0, progress=False) -> TrainingReport``: its
  own training loop, for agents that have one;
- ``seed(seed)``, ``set_budget(games)``, ``unsupported(config, role)``;
- ``save(path)`` / ``Agent.load(path)``: atomic, and loading checks what it reads.

What an agent can do is declared, as class attributes checked when the class is defined
(``check_declarations``), never probed for: ``training`` (``"none"``, ``"online"``: ``learn``
inside the game loop, or ``"own"``: ``train``), ``batched`` (``batch`` is an array version of
``act``), ``needs_opponent`` (``"any"`` or ``"scripted"``), ``benchmark_roles`` (the sides
the benchmark's suites play it on), ``sees_state`` (it plans on the game's global state,
handed to ``see_state``) and its tracks (``agents.tracks``). ``agents.registry.register``
makes a class available by name, the only way an agent is registered.

Saved agents are an ``.npz`` of plain arrays plus a JSON header (``agents.files``), read
without pickle: loading never executes code from the file. The header may name only a
registered agent or an installed ``twocars.agents`` entry point (a plug-in's module runs its
own code when imported: that is by design), anything else needs the class passed
explicitly. Every member's declared name, dtype, shape and size is checked against what the
agent expects before its data is read.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from agents.files import (
    FORMAT,
    FORMAT_VERSION,
    MAX_FILE_BYTES,
    MAX_HEADER_BYTES,
    MAX_MEMBERS,
    ROLES,
    AgentFile,
    AgentFileError,
    ArraySpec,
    array_kinds,
    read_agent_file,
)
from agents.tracks import TRACKS, Converged, check_tracks
from twocars.config import GameConfig
from twocars.io import write_bytes_atomic
from twocars.observation import NAMES

if TYPE_CHECKING:
    from agents.training import TrainingReport
    from twocars.policies import Policy
    from twocars.starts import Start

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MAX_FILE_BYTES",
    "MAX_HEADER_BYTES",
    "MAX_MEMBERS",
    "OPPONENT_NEEDS",
    "ROLES",
    "TRAINING",
    "Agent",
    "AgentFile",
    "AgentFileError",
    "ArraySpec",
    "PolicyAgent",
    "array_kinds",
    "check_counter",
    "check_declarations",
    "check_types",
    "class_spec",
    "read_agent_file",
]

TRAINING = ("none", "online", "own")
"""How an agent trains (``Agent.training``)."""
OPPONENT_NEEDS = ("any", "scripted")
"""What an agent needs of the other side (``Agent.needs_opponent``)."""


class Agent:
    """Base class: subclasses set ``name``, implement ``act`` and declare their capabilities
    (the class attributes below; ``learn`` for online training, ``train`` for their own
    loop, ``batch`` when ``batched``)."""

    name: ClassVar[str] = "agent"
    training: ClassVar[str] = "none"
    """How it trains: ``"none"`` (a fixed law), ``"online"`` (``learn`` on every transition
    inside the game loop, ``agents.training.train_online``, ``end_game`` after each game) or
    ``"own"`` (its own loop, ``train``)."""
    batched: ClassVar[bool] = False
    """Whether ``batch`` is an array version of the greedy ``act``: the same steering for
    every row, keeping no state between calls, so that its games can be played on batched
    arenas all at once (``benchmarks.evaluate.play``). Otherwise ``batch`` acts row by row."""
    needs_opponent: ClassVar[str] = "any"
    """What it needs of the other side: ``"any"``, or ``"scripted"``, a fixed law (it plans
    against the opponent's predicted path; a learning opponent is not what it predicts)."""
    benchmark_roles: ClassVar[tuple[str, ...]] = ()
    """The sides the benchmark's suites play it on: a scenario benchmarking one of them runs
    every registered agent declaring it. ``()``: benchmarked only when named (``--agents``)."""
    sees_state: ClassVar[bool] = False
    """Whether it plans on the whole game, not only its cars' observations (a centralised
    planner): the game loop (``agents.loop.play_game``) hands it ``env.state()`` through
    ``see_state`` after the reset and after every step, before the cars act. The batched
    arenas hand no state, so such an agent is not ``batched``."""
    benchmark_tracks: ClassVar[tuple[str, ...]] = TRACKS
    """The tracks the benchmark's suites play it on (``agents.tracks.TRACKS``)."""
    converged: ClassVar[Converged | None] = None
    """Its converged-track budget and settings (``agents.tracks.Converged``), or None."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        check_declarations(cls)

    def __init__(self, config: GameConfig, role: str = "pursuer") -> None:
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}; valid roles: {ROLES}")
        self.config = config
        self.role = role

    # ---- acting -----------------------------------------------------------------------------
    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        """The steering delta in [-1, 1] for ``obs``; ``explore``: with exploration noise."""
        raise NotImplementedError

    def __call__(self, obs: np.ndarray) -> float:
        """Greedy action: an agent is a policy (``twocars.policies.Policy``)."""
        return self.act(obs, explore=False)

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """The greedy steering for each row of ``obs`` (k, SIZE). A ``batched`` agent computes
        it on arrays; by default it is ``act(row)`` for each row, in order."""
        return np.array([self.act(row) for row in obs], dtype=np.float64)

    def begin_game(self) -> None:
        """Called at the start of every game."""

    def see_state(self, state: np.ndarray) -> None:
        """The game's global state (``twocars.schema.state_vector``: every car's x, y,
        heading and alive flag in agent order, then the target), for agents declaring
        ``sees_state``: after the reset (and ``begin_game``) and after every step."""

    # ---- training ---------------------------------------------------------------------------
    def learn(
        self,
        obs: np.ndarray,
        action: float,
        reward: float,
        next_obs: np.ndarray,
        terminated: bool,
        truncated: bool,
    ) -> None:
        """One online update from a transition (``training = "online"``)."""

    def end_game(self) -> None:
        """Called after every training game of the online loop (e.g. a schedule's clock)."""

    def train(
        self,
        games: int,
        opponents: Mapping[str, Policy],
        starts: Sequence[Start] = (),
        seed: int = 0,
        progress: bool = False,
        *,
        env_steps: int | None = None,
        evaluate: Callable[[Agent], dict[str, Any]] | None = None,
        evaluate_every: int = 0,
    ) -> TrainingReport:
        """Train in the agent's own loop (``training = "own"``) for ``games`` games, driving
        every car of its role against ``opponents`` (car -> policy: a scripted law or another
        agent, which acts greedily), from ``starts`` in order, then from a sampler seeded with
        ``seed`` (or by the agent's own seed); a progress bar if ``progress``. Returns what it
        cost and how its games ended (``agents.training.TrainingReport``). ``env_steps``: the
        budget in env-steps instead; ``evaluate(agent)`` every ``evaluate_every`` env-steps
        adds a learning-curve point (evaluations excluded from its ``wall_time_s``)."""
        raise NotImplementedError(
            f"{self.name} has no training loop of its own (training={self.training!r})"
        )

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
        arrays: dict[str, Any] = self.arrays()  # (numpy's stub: one might be allow_pickle)
        np.savez(buffer, __header__=np.array(json.dumps(header)), **arrays)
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
                agent = target(config, role=header["role"], **header["hyperparameters"])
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


def check_declarations(cls: type[Agent]) -> None:
    """``TypeError`` naming the first capability ``cls`` declares wrongly: an unknown value,
    or a capability without its method (``"online"`` needs ``learn``, ``"own"`` ``train``,
    ``batched`` ``batch``)."""
    where = f"{cls.__module__}.{cls.__qualname__}"
    if not isinstance(cls.name, str) or not cls.name:
        raise TypeError(f"{where}.name must be a non-empty string, got {cls.name!r}")
    if cls.training not in TRAINING:
        raise TypeError(f"{where}.training must be one of {TRAINING}, got {cls.training!r}")
    if cls.needs_opponent not in OPPONENT_NEEDS:
        raise TypeError(
            f"{where}.needs_opponent must be one of {OPPONENT_NEEDS}, got {cls.needs_opponent!r}"
        )
    if not isinstance(cls.batched, bool):
        raise TypeError(f"{where}.batched must be a bool, got {cls.batched!r}")
    roles = cls.benchmark_roles
    if not isinstance(roles, tuple) or not set(roles) <= set(ROLES):
        raise TypeError(f"{where}.benchmark_roles must be a tuple of {ROLES}, got {roles!r}")
    if not isinstance(cls.sees_state, bool):
        raise TypeError(f"{where}.sees_state must be a bool, got {cls.sees_state!r}")
    if cls.sees_state and cls.batched:
        raise TypeError(
            f"{where} declares sees_state and batched: the batched arenas hand no state"
        )
    check_tracks(where, cls.benchmark_tracks, cls.converged, cls.training)
    for declared, method in (
        (cls.training == "online", "learn"),
        (cls.training == "own", "train"),
        (cls.batched, "batch"),
        (cls.sees_state, "see_state"),
    ):
        if declared and getattr(cls, method) is getattr(Agent, method):
            raise TypeError(f"{where} declares {method!r} but does not implement it")


class PolicyAgent(Agent):
    """An agent that applies a fixed steering law (a ``twocars.policies``-style callable;
    a ``batched`` one's law has the array version ``batch``)."""

    def __init__(self, config: GameConfig, role: str = "pursuer") -> None:
        super().__init__(config, role)
        self.policy = self.make_policy(config)

    def make_policy(self, config: GameConfig) -> Any:
        raise NotImplementedError

    def act(self, obs: np.ndarray, explore: bool = False) -> float:
        return self.policy(obs)

    def batch(self, obs: np.ndarray) -> np.ndarray:
        if self.batched:
            return self.policy.batch(obs)  # the law's array version
        return super().batch(obs)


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
