"""Agents by name: the project's own, ``"module:Class"`` specs, and the ``twocars.agents``
entry-point group of installed packages.

    from agents.registry import make_agent, register
    agent = make_agent("facl", config, role="pursuer")

    @register("mine")
    class Mine(Agent): ...

A third-party package plugs in with, in its ``pyproject.toml``::

    [project.entry-points."twocars.agents"]
    mine = "mypackage.agents:Mine"

Naming a class imports its module, which runs that module's code: a plug-in's by design.
An agent file's header is only looked up among registered names and entry points
(``agents.base.Agent.load``), never imported as a ``"module:Class"`` spec.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from agents.base import Agent
from twocars.config import GameConfig

ENTRY_POINT_GROUP = "twocars.agents"
_REGISTRY: dict[str, type[Agent] | str] = {
    "facl": "agents.facl:FACL",
    "facl_improved": "agents.facl:ImprovedFACL",
    "facl_batched": "agents.facl_batched:BatchedFACL",
    "pure_pursuit": "baselines.classical:PurePursuit",
    "pn": "baselines.classical:ProportionalNavigation",
    "optimal": "baselines.optimal:OptimalPursuer",
    "seek_target": "baselines.classical:SeekTarget",
    "swerve": "baselines.classical:SwervingEvader",
    "qlearning": "baselines.qlearning:QLearning",
    "ppo": "baselines.ppo:PPOAgent",
}


def register(name: str) -> Callable[[type[Agent]], type[Agent]]:
    """Class decorator: make an agent class available by ``name``."""

    def decorate(cls: type[Agent]) -> type[Agent]:
        existing = _REGISTRY.get(name)
        if existing is not None and existing is not cls and not isinstance(existing, str):
            raise ValueError(f"agent name {name!r} is already registered to {existing}")
        _REGISTRY[name] = cls
        return cls

    return decorate


def _load_spec(spec: str) -> type[Agent]:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"agent spec {spec!r} must be 'module:Class'")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"cannot import agent {spec!r}: {err}") from err
    if not (isinstance(obj, type) and issubclass(obj, Agent)):
        raise ValueError(f"{spec!r} is not a subclass of agents.base.Agent")
    return obj


def _entry_points() -> dict[str, str]:
    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def available() -> list[str]:
    """Every agent name: the project's, registered ones and installed entry points."""
    return sorted(set(_REGISTRY) | set(_entry_points()))


def agent_class(name: str, specs: bool = True) -> type[Agent]:
    """The class for a registered name, an entry point or (when ``specs``) a
    ``"module:Class"`` spec. ``specs=False`` (agent files' headers) imports only what is
    registered or installed as an entry point."""
    if name in _REGISTRY:
        found = _REGISTRY[name]
        if isinstance(found, str):
            found = _load_spec(found)
            _REGISTRY[name] = found
        return found
    plugins = _entry_points()
    if name in plugins:
        cls = _load_spec(plugins[name])
        _REGISTRY[name] = cls
        return cls
    if ":" in name and specs:
        return _load_spec(name)
    if not specs:
        raise ValueError(f"unknown agent {name!r}; registered agents: {available()}")
    raise ValueError(f"unknown agent {name!r}; valid agents: {available()} or 'module:Class'")


def make_agent(name: str, config: GameConfig, role: str = "pursuer", **kwargs: Any) -> Agent:
    """An agent by name, for ``role`` in the game ``config``."""
    return agent_class(name)(config, role=role, **kwargs)
