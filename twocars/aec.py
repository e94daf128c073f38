"""The AEC env: PettingZoo's ``parallel_to_aec``, checking each action on its agent's turn."""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from twocars.actions import steering_value
from twocars.env import PursuitEvasionEnv


class CheckedParallelToAEC(parallel_to_aec_wrapper):
    """``parallel_to_aec_wrapper`` that refuses a bad action when it is given.

    PettingZoo's conversion buffers the actions of a cycle and steps the parallel env at the
    last agent's turn: a NaN from ``pursuer_0`` would raise only at ``evader_0``'s turn, and
    stay in the buffer for every later step. Here each action is checked on its own agent's
    turn; a bad one raises ``ValueError`` and leaves the env as it was (the same agent to act).
    """

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if action is not None and not (self.terminations[agent] or self.truncations[agent]):
            steering_value(agent, action)
        super().step(action)


def aec_env(parallel: PursuitEvasionEnv) -> OrderEnforcingWrapper:
    """The AEC version of a parallel env (PettingZoo's order-enforcing wrapper outside)."""
    return OrderEnforcingWrapper(CheckedParallelToAEC(parallel))
