"""The single env's referee: ``twocars.rules`` applied to its one arena at game ends, and the
bookkeeping the PettingZoo shell reports (interception points, finished cars kept)."""

from __future__ import annotations

import functools
from typing import Any, NamedTuple

import numpy as np

from twocars import rules
from twocars.arena import Arena, Contacts
from twocars.config import GameConfig
from twocars.observation import SIZE
from twocars.outcomes import CAPTURED

End = tuple[int, tuple[float, float]]  # (outcome code, point) of a car whose game ended
_ONE = np.zeros(1, dtype=np.intp)  # the one arena's row, for twocars.rules


class Verdict(NamedTuple):
    """What the rules decide of one arena's step (``twocars.rules``), per car: the terminal
    rewards to add, the outcome codes (0: still playing), the cars the contacts put out,
    and the step's new captures and arrivals."""

    rewards: tuple[float, ...]
    codes: tuple[int, ...]
    stopped: tuple[int, ...]
    captures: int
    reached: int


Pattern = tuple[
    tuple[int, ...],
    tuple[tuple[int, int], ...],
    tuple[int, ...],
    tuple[int, ...],
    bool,
    bool,
    bool,
]
"""A step's game-end pattern: (cars playing, touching (evader, pursuer) pairs, evaders on the
target, cars outside, any capture before, any arrival before, time limit reached)."""


class Referee:
    """Per game: the capture and arrival tallies, the last interception point, and (with
    ``finished_agents="keep"``) the final infos of the cars that finished.

    A verdict depends only on the step's pattern of events (``Pattern``), and games end in
    few ways (a 1v1 game in six), so the referee keeps the rules' verdict per pattern: the
    rules run on numpy arrays, whose fixed cost per call made each game end cost 33 us
    with n = 1; a known pattern costs 3 us (measured)."""

    def __init__(self, config: GameConfig) -> None:
        self.config = config
        self.names = config.agents
        self._zero_obs = np.zeros(SIZE, dtype=np.float32)
        self._verdict = functools.lru_cache(maxsize=4096)(self._rule)
        self.reset()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_verdict"]  # a cache of the rules' verdicts: rebuilt, not pickled
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._verdict = functools.lru_cache(maxsize=4096)(self._rule)

    def reset(self) -> None:
        self.captures = self.reached = 0
        self.capture_point = (0.0, 0.0)
        self.final: dict[str, dict[str, Any]] = {}

    def _rule(self, pattern: Pattern) -> Verdict:
        """The rules (as the batched arenas apply them) on one arena's pattern of events."""
        playing, pairs, on_target, outside, captured, arrived, late = pattern
        cfg, n = self.config, len(self.names)
        alive = np.zeros((1, n), dtype=bool)
        alive[0, list(playing)] = True
        reward = np.zeros((1, n))
        outcome = np.zeros((1, n), dtype=np.int64)
        captures = np.array([int(captured)])
        reached = np.array([int(arrived)])
        out = rules.settle(
            cfg, alive, np.array(pairs, dtype=np.intp).reshape(-1, 2),
            np.array(on_target, dtype=np.intp), np.array(outside, dtype=np.intp), reward,
            outcome, captures, reached,
        )  # fmt: skip
        if len(out):
            alive.reshape(-1)[out] = False
            rules.decide(cfg, alive, _ONE, captures, reached, outcome)
        if late:  # time limit: truncation, not termination
            rules.time_out(cfg, np.ones(1, np.int64), 1, alive, outcome, reward)
        return Verdict(
            tuple(reward[0].tolist()), tuple(outcome[0].tolist()), tuple(out.tolist()),
            int(captures[0]) - int(captured), int(reached[0]) - int(arrived),
        )  # fmt: skip

    def judge(
        self,
        arena: Arena,
        contacts: Contacts | None,
        playing: list[int],
        rewards: dict[str, float],
        max_cycles: int,
    ) -> tuple[dict[int, End], tuple[int, ...]]:
        """The rules on a step's contacts and the time limit: terminal rewards (added to
        ``rewards``), how the game ended for each car that is out, with its point (a
        capture's is the interception point: the evader's position, also for the pursuers
        of a game decided by it); and the cars the contacts put out, which stop turning."""
        names, n_p = self.names, self.config.n_pursuers
        if contacts is None:
            events: tuple[tuple[Any, ...], ...] = ((), (), ())
        else:
            events = (tuple(contacts.pairs), tuple(contacts.on_target), tuple(contacts.outside))
        late = arena.steps >= max_cycles
        pattern = (tuple(playing), *events, self.captures > 0, self.reached > 0, late)
        verdict = self._verdict(pattern)
        self.captures += verdict.captures
        self.reached += verdict.reached
        for i in verdict.stopped:
            arena.turn[i] = 0.0
        codes, terminal = verdict.codes, verdict.rewards
        for i in playing:
            if terminal[i]:
                rewards[names[i]] += terminal[i]
        caught = [i for i in range(n_p, len(names)) if codes[i] == CAPTURED]
        if caught:
            self.capture_point = (arena.x[caught[-1]], arena.y[caught[-1]])
        ended: dict[int, End] = {}
        for i in playing:
            if codes[i]:
                own = (arena.x[i], arena.y[i])
                point = self.capture_point if codes[i] == CAPTURED and i < n_p else own
                ended[i] = (codes[i], point)
        return ended, verdict.stopped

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
