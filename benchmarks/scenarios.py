"""The benchmark's scenarios: a game, the side the benchmarked agent plays, the scripted other
side, and how starts are drawn."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from twocars.config import GameConfig, make_config
from twocars.policies import Policy, default_evader, pure_pursuit
from twocars.starts import StartFilter


@dataclass(frozen=True)
class Scenario:
    """One game of the benchmark."""

    name: str
    description: str
    preset: str = "paper"
    overrides: dict[str, Any] = field(default_factory=dict)
    role: str = "pursuer"
    """The side the benchmarked agent drives (every car of it, shared parameters)."""
    capturable_only: bool = False
    """Draw only starts meeting condition 3 (needs the 1v1 game with a target); then the
    optimal capture time of each evaluation start is known."""
    co_learner: str | None = None
    """An agent that drives the other side and learns at the same time (None: scripted)."""
    robustness: bool = False
    """Also evaluate under each disturbance of ``benchmarks.runner.DISTURBANCES``."""
    independent: bool = False
    """Each car of the agent's side gets a learner of its own (default: shared parameters)."""

    def config(self) -> GameConfig:
        return make_config(self.preset, **self.overrides)

    def start_filter(self) -> StartFilter | None:
        if not self.capturable_only:
            return None
        from baselines.optimal import capturable

        return capturable

    def opponents(self, config: GameConfig) -> dict[str, Policy]:
        """Scripted policies for the side the agent does not drive."""
        other = "evader" if self.role == "pursuer" else "pursuer"
        law = default_evader(config) if other == "evader" else pure_pursuit(config)
        return {a: law for a in config.agents if a.startswith(other)}


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "paper_1v1",
            "the paper's game: one pursuer against the target-seeking evader, capturable starts",
            capturable_only=True,
            robustness=True,
        ),
        Scenario(
            "learning_evader",
            "the paper's game against a fuzzy actor-critic evader learning at the same time",
            capturable_only=True,
            co_learner="facl",
        ),
        Scenario(
            "ppo_self_play",
            "PPO against a PPO evader, alternating: each side trains against the other's policy",
            capturable_only=True,
            co_learner="ppo",
        ),
        Scenario(
            "classic_1v1",
            "the classic game of two cars (no target): the evader flees as long as it can",
            preset="classic",
        ),
        Scenario(
            "pursuit_2v1",
            "two pursuers (shared parameters) against one target-seeking evader",
            overrides={"n_pursuers": 2},
        ),
        Scenario(
            "pursuit_2v1_independent",
            "two pursuers learning independently (a learner each) against one evader",
            overrides={"n_pursuers": 2},
            independent=True,
        ),
        Scenario(
            "pursuit_3v2",
            "three pursuers (shared parameters) against two target-seeking evaders",
            overrides={"n_pursuers": 3, "n_evaders": 2},
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios: {sorted(SCENARIOS)}")
    return SCENARIOS[name]
