"""How a car's game ended, as the integer codes every info, vector env and batched arena uses.

``OUTCOMES[code]`` names a code; ``PLAYING`` (0) is a car still in the game.
"""

from __future__ import annotations

PLAYING, CAPTURED, REACHED, LEFT, TIME_OUT, OPPONENTS_OUT = range(6)
OUTCOMES: tuple[str, ...] = (
    "playing",  # 0: the car is still in the game
    "captured",  # 1: an evader captured; a pursuer whose game ended with a capture
    "reached_target",  # 2: an evader at the target; a pursuer whose game ended so
    "left_arena",  # 3: the car's centre left the arena
    "time_out",  # 4: max_cycles steps (a truncation)
    "opponents_out",  # 5: no car of the other side is left
)
"""Outcome names by code."""


def outcome_code(name: str) -> int:
    """The code of an outcome's name; an unknown name raises ``ValueError``."""
    try:
        return OUTCOMES.index(name)
    except ValueError:
        raise ValueError(f"unknown outcome {name!r}; outcomes are {OUTCOMES}") from None
