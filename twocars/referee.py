"""The single env's referee: ``twocars.rules`` applied to its one arena at game ends, and the
bookkeeping the PettingZoo shell reports (interception points, finished cars kept)."""

from __future__ import annotations

from typing import Any

import numpy as np

from twocars import rules
from twocars.arena import Arena, Contacts
from twocars.config import GameConfig
from twocars.observation import SIZE
from twocars.outcomes import CAPTURED

End = tuple[int, tuple[float, float]]  # (outcome code, point) of a car whose game ended
_ONE = np.zeros(1, dtype=np.intp)  # the one arena's row, for twocars.rules


class Referee:
    """Per game: the capture and arrival tallies, the last interception point, and (with
    ``finished_agents="keep"``) the final infos of the cars that finished."""

    def __init__(self, config: GameConfig) -> None:
        self.config = config
        self.names = config.agents
        self._zero_obs = np.zeros(SIZE, dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        self.captures, self.reached = np.zeros(1, np.int64), np.zeros(1, np.int64)
        self.capture_point = (0.0, 0.0)
        self.final: dict[str, dict[str, Any]] = {}

    def judge(
        self,
        arena: Arena,
        contacts: Contacts | None,
        playing: list[int],
        rewards: dict[str, float],
        max_cycles: int,
    ) -> tuple[dict[int, End], list[int]]:
        """The rules (as the batched arenas apply them) on a step's contacts and the time
        limit: terminal rewards (into ``rewards``), how the game ended for each car that is
        out, with its point (a capture's is the interception point: the evader's position,
        also for the pursuers of a game decided by it); and the cars the contacts put out,
        which stop turning."""
        cfg, names, n, n_p = self.config, self.names, len(self.names), self.config.n_pursuers
        alive = np.zeros((1, n), dtype=bool)
        alive[0, playing] = True
        reward = np.zeros((1, n))
        for i in playing:
            reward[0, i] = rewards[names[i]]
        outcome = np.zeros((1, n), dtype=np.int64)
        stopped: list[int] = []
        if contacts is not None:
            out = rules.settle(
                cfg, alive, np.array(contacts.pairs, dtype=np.intp).reshape(-1, 2),
                np.array(contacts.on_target, dtype=np.intp),
                np.array(contacts.outside, dtype=np.intp), reward, outcome, self.captures,
                self.reached,
            )  # fmt: skip
            if len(out):
                stopped = out.tolist()
                for i in stopped:
                    arena.turn[i] = 0.0
                alive.reshape(-1)[out] = False
                rules.decide(cfg, alive, _ONE, self.captures, self.reached, outcome)
        if arena.steps >= max_cycles:  # time limit: truncation, not termination
            rules.time_out(cfg, np.array([arena.steps]), max_cycles, alive, outcome, reward)
        for i in playing:
            rewards[names[i]] = float(reward[0, i])
        codes = outcome[0].tolist()
        caught = [i for i in range(n_p, n) if codes[i] == CAPTURED]
        if caught:
            self.capture_point = (arena.x[caught[-1]], arena.y[caught[-1]])
        ended: dict[int, End] = {}
        for i in playing:
            if codes[i]:
                own = (arena.x[i], arena.y[i])
                point = self.capture_point if codes[i] == CAPTURED and i < n_p else own
                ended[i] = (codes[i], point)
        return ended, stopped

    def keep(
        self,
        over: bool,
        ended: dict[int, End],
        obs: dict[str, np.ndarray],
        rewards: dict[str, float],
        terminations: dict[str, bool],
        truncations: dict[str, bool],
        infos: dict[str, dict[str, Any]],
    ) -> None:
        """``finished_agents="keep"``: every car stays in the game until it is ``over``. A car
        that finished gets its step's result with done flags held back, then a zero
        observation, zero reward and its final info; at the game's end every car gets the
        same done flag: truncated if the game timed out, else terminated (so that wrappers
        that end an episode when all agents agree, as RLlib's, see it end)."""
        names, final = self.names, self.final
        for i in ended:
            final[names[i]] = infos[names[i]]
        timed_out = over and any(truncations.values())
        for name, info in final.items():
            if name not in obs:  # finished in an earlier step
                obs[name] = self._zero_obs.copy()
                rewards[name] = 0.0
                infos[name] = info
        for name in names:
            terminations[name] = over and not timed_out
            truncations[name] = timed_out
