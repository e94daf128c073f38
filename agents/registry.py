"""Agents by name: the ``@register`` decorator (the one way an agent is registered),
``"module:Class"`` specs, and the ``twocars.agents`` entry-point group of installed packages.

    from agents.registry import make_agent, register
    agent = make_agent("facl", config, role="pursuer")

    @register("mine")            # or bare @register: the class's own ``name``
    class Mine(Agent):
        name = "mine"
        benchmark_roles = ("pursuer",)   # the benchmark's suites then run it
        ...

The project's own agents are the registered classes of the modules of ``PACKAGES``
(``agents`` and ``baselines``), imported the first time a name is looked up or listed: a new
agent is one module there with a ``@register``-ed class. A third-party package plugs in
with, in its ``pyproject.toml``::

    [project.entry-points."twocars.agents"]
    mine = "mypackage.agents:Mine"

Naming a class imports its module, which runs that module's code: a plug-in's by design.
An agent file's header is only looked up among registered names and entry points
(``agents.base.Agent.load``), never imported as a ``"module:Class"`` spec.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any, overload

from agents.base import Agent
from twocars.config import GameConfig

ENTRY_POINT_GROUP = "twocars.agents"
PACKAGES = ("agents", "baselines")
"""The packages whose modules hold the project's own agents."""
_REGISTRY: dict[str, type[Agent]] = {}
_MODULES: list[str] = []
_BROKEN: dict[str, str] = {}
"""Modules of ``PACKAGES`` that failed to import (a missing optional dependency): the error."""


@overload
def register(name: type[Agent]) -> type[Agent]: ...
@overload
def register(name: str | None = None) -> Callable[[type[Agent]], type[Agent]]: ...
def register(name: str | type[Agent] | None = None) -> Any:
    """Class decorator: make an agent class available by ``name`` (default: its ``name``).
    ``@register`` and ``@register("mine")`` both work; the name must be the class's own
    (what its files' headers say), and a name is registered to one class only."""
    if isinstance(name, type):
        return register()(name)

    def decorate(cls: type[Agent]) -> type[Agent]:
        if not (isinstance(cls, type) and issubclass(cls, Agent)):
            raise TypeError(f"@register takes a subclass of agents.base.Agent, got {cls!r}")
        key = cls.name if name is None else name
        if key == Agent.name:
            raise ValueError(f"{cls.__qualname__} has no name: set its name or @register(name)")
        if cls.name == Agent.name:  # no name of its own: the registered one
            cls.name = key
        if cls.name != key:
            raise ValueError(
                f"@register({key!r}) on {cls.__qualname__}, whose name is {cls.name!r}"
            )
        existing = _REGISTRY.get(key)
        if existing is not None and existing is not cls:
            raise ValueError(f"agent name {key!r} is already registered to {existing}")
        _REGISTRY[key] = cls
        cls._registered_as = key  # type: ignore[attr-defined]  # what _discover finds again
        return cls

    return decorate


def _modules() -> list[str]:
    """The modules of ``PACKAGES`` (listed once)."""
    if not _MODULES:
        for package_name in PACKAGES:
            package = importlib.import_module(package_name)
            for info in pkgutil.iter_modules(package.__path__, f"{package_name}."):
                if not info.name.rpartition(".")[2].startswith("_"):
                    _MODULES.append(info.name)
    return _MODULES


def _discover() -> None:
    """Import every module of ``PACKAGES`` (their ``@register`` fills the registry) and make
    sure each class they registered is there; a module that fails to import (a missing
    optional dependency) is noted in ``_BROKEN`` and named in unknown-agent errors."""
    for module_name in _modules():
        if module_name in _BROKEN:
            continue
        try:
            module = importlib.import_module(module_name)
        except ImportError as err:
            _BROKEN[module_name] = f"{type(err).__name__}: {err}"
            continue
        for obj in vars(module).values():
            key = vars(obj).get("_registered_as") if isinstance(obj, type) else None
            if key is not None:
                _REGISTRY.setdefault(key, obj)


def import_spec(spec: str, what: str) -> Any:
    """The object a ``"module:attr"`` spec names (``what`` names it in errors: "agent",
    "scenario"); a malformed or broken spec raises ``ValueError``."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"{what} spec {spec!r} must be 'module:name'")
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"cannot import {what} {spec!r}: {err}") from err
    return obj


def entry_point_specs(group: str) -> dict[str, str]:
    """The ``name -> "module:attr"`` specs installed packages declare in entry-point ``group``."""
    return {ep.name: ep.value for ep in entry_points(group=group)}


def _load_spec(spec: str) -> type[Agent]:
    obj = import_spec(spec, "agent")
    if not (isinstance(obj, type) and issubclass(obj, Agent)):
        raise ValueError(f"{spec!r} is not a subclass of agents.base.Agent")
    return obj


def _entry_points() -> dict[str, str]:
    return entry_point_specs(ENTRY_POINT_GROUP)


def available() -> list[str]:
    """Every agent name: the registered ones (the project's included) and entry points."""
    _discover()
    return sorted(set(_REGISTRY) | set(_entry_points()))


def agent_class(name: str, specs: bool = True) -> type[Agent]:
    """The class for a registered name, an entry point or (when ``specs``) a
    ``"module:Class"`` spec. ``specs=False`` (agent files' headers) imports only what is
    registered or installed as an entry point."""
    if name not in _REGISTRY:
        _discover()
    if name in _REGISTRY:
        return _REGISTRY[name]
    plugins = _entry_points()
    if name in plugins:
        cls = _load_spec(plugins[name])
        _REGISTRY.setdefault(name, cls)
        return cls
    if ":" in name and specs:
        return _load_spec(name)
    broken = f" (not imported: {_BROKEN})" if _BROKEN else ""
    if not specs:
        raise ValueError(f"unknown agent {name!r}; registered agents: {available()}{broken}")
    raise ValueError(
        f"unknown agent {name!r}; valid agents: {available()} or 'module:Class'{broken}"
    )


def benchmarked(role: str) -> list[str]:
    """The agents the benchmark's suites play on ``role``: every registered agent (entry
    points included) whose class declares ``role`` in ``benchmark_roles``, by name."""
    return [n for n in available() if role in agent_class(n).benchmark_roles]


def make_agent(name: str, config: GameConfig, role: str = "pursuer", **kwargs: Any) -> Agent:
    """An agent by name, for ``role`` in the game ``config``, with hyper-parameters
    ``kwargs``: one its class does not take is a ``ValueError`` naming those it does."""
    cls = agent_class(name)
    parameters = inspect.signature(cls.__init__).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in parameters.values()):
        valid = [k for k in parameters if k not in ("self", "config", "role")]
        unknown = sorted(set(kwargs) - set(valid))
        if unknown:
            raise ValueError(
                f"unknown hyper-parameters of agent {name!r}: {unknown}; valid: {valid}"
            )
    return cls(config, role=role, **kwargs)
