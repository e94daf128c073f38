"""The benchmark's two tracks, and what a learner declares for the second.

- **paper**: every learner gets the paper's budget, 100 critic-only + 1000 games (1100 games,
  about 72k env-steps in the paper's game): sample efficiency, as in the paper.
- **converged**: every learner gets the budget it needs to plateau, counted in env-steps
  (one step of one game), with the settings tuned for it. A learner declares both as
  ``Agent.converged``, a ``Converged``; the benchmark builds the agent with its
  ``hyperparameters`` and trains it for ``env_steps`` (``Agent.train(..., env_steps=...)``),
  recording its learning curve against env-steps and wall-clock.

A learner without a declaration (``converged = None``) runs on the paper track only; a
fixed law is the same on both, and runs once (on the paper track).

    @register("mine")
    class Mine(Agent):
        training = "own"
        converged = Converged(
            env_steps=2_000_000,
            hyperparameters={"learning_rate": 1e-3},
            measured="0.98 capture of paper_1v1's held-out starts in 40 s (seed 0)",
        )
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

TRACKS = ("paper", "converged")
"""The benchmark's tracks (``--track``)."""


@dataclass(frozen=True)
class Converged:
    """A learner's converged-track declaration: its budget and its tuned settings."""

    env_steps: int
    """Training budget, env-steps (steps of one game, summed over the games played)."""
    hyperparameters: Mapping[str, Any] = field(default_factory=dict)
    """Constructor arguments (besides config and role) the converged track builds it with:
    plain JSON values, saved in its files' headers like any hyper-parameter."""
    curve_points: int = 10
    """Points of the learning curve (evaluations during training, evenly spaced in env-steps)."""
    measured: str = ""
    """What the settings reached when they were chosen, and how (for the reader)."""

    def __post_init__(self) -> None:
        if isinstance(self.env_steps, bool) or not isinstance(self.env_steps, int):
            raise TypeError(f"Converged.env_steps must be an int, got {self.env_steps!r}")
        if self.env_steps < 1:
            raise ValueError(f"Converged.env_steps must be >= 1, got {self.env_steps}")
        if not isinstance(self.hyperparameters, Mapping):
            raise TypeError(
                f"Converged.hyperparameters must be a mapping, got {self.hyperparameters!r}"
            )
        if isinstance(self.curve_points, bool) or not isinstance(self.curve_points, int):
            raise TypeError(f"Converged.curve_points must be an int, got {self.curve_points!r}")
        if self.curve_points < 0:
            raise ValueError(f"Converged.curve_points must be >= 0, got {self.curve_points}")
        object.__setattr__(self, "hyperparameters", dict(self.hyperparameters))

    @property
    def curve_every(self) -> int:
        """Env-steps between learning-curve points (0: no curve)."""
        return -(-self.env_steps // self.curve_points) if self.curve_points else 0


def check_tracks(where: str, tracks: Any, converged: Any, training: str) -> None:
    """``TypeError`` for an agent class ``where`` declaring its tracks wrongly:
    ``benchmark_tracks`` not a tuple of ``TRACKS``, ``converged`` neither a ``Converged``
    nor None, or a converged budget without a training loop of its own taking env-steps."""
    if not isinstance(tracks, tuple) or not set(tracks) <= set(TRACKS):
        raise TypeError(f"{where}.benchmark_tracks must be a tuple of {TRACKS}, got {tracks!r}")
    if converged is None:
        return
    if not isinstance(converged, Converged):
        raise TypeError(
            f"{where}.converged must be an agents.tracks.Converged or None, got {converged!r}"
        )
    if training != "own":
        raise TypeError(
            f"{where}.converged needs training = 'own' (a train() taking env_steps), "
            f"got training={training!r}"
        )
