"""The game's rules after a batched step, compiled: ``twocars.rules``' ``settle``, ``decide``
and ``time_out`` and ``BatchGame``'s bookkeeping around them (the capture points, the cars
put out, terminated and truncated) in one call.

At 4096 arenas a step has a few dozen contacts, so the numpy rules cost their fixed cost
per call, 2-3 us each after pymunk's step (about 0.2 ms a step, measured): here one pass.
The float operations are ``twocars.rules``' in their order (the pursuers' gains added one
kind after the other, ``0.0`` added where numpy adds it), so the games are the same bit
for bit (``tests/test_fused.py`` plays them both ways). ``twocars.rules`` stays the
reference: the single env and the numpy step use it.
"""

from __future__ import annotations

import numpy as np

from twocars.fused.numbers import jit
from twocars.outcomes import CAPTURED, LEFT, OPPONENTS_OUT, REACHED, TIME_OUT


@jit
def _credit(
    cars: np.ndarray, m: int, code: int, reward: float, tally: np.ndarray,
    playing: np.ndarray, n_pursuers: int, rewards: np.ndarray, outcome: np.ndarray,
) -> None:  # fmt: skip
    """Evaders ``cars[:m]`` (ascending) out by ``code``: each loses ``reward``, every playing
    pursuer of its arena gains it once per such evader, the arena's ``tally`` counts them."""
    c = playing.shape[1]
    several = c - n_pursuers > 1  # rules.settle: gain * count (one evader: gain)
    j = 0
    while j < m:
        a = cars[j] // c
        count = 0
        while j + count < m and cars[j + count] // c == a:
            e = cars[j + count] % c
            outcome[a, e] = code
            rewards[a, e] -= reward
            count += 1
        for p in range(n_pursuers):
            gain = reward if playing[a, p] else 0.0
            rewards[a, p] += gain * count if several else gain
        tally[a] += count
        j += count


@jit
def resolve(
    pairs: np.ndarray, on_target: np.ndarray, outside: np.ndarray, playing: np.ndarray,
    alive: np.ndarray, turn: np.ndarray, x: np.ndarray, y: np.ndarray, steps: np.ndarray,
    limit: int, captures: np.ndarray, reached: np.ndarray, capture_point: np.ndarray,
    rewards: np.ndarray, n_pursuers: int, capture_reward: float, loss_reward: float,
    classic: bool, marked: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """A step's contacts and ends: ``pairs`` (k, 2) the touching (evader, pursuer) cars,
    ``on_target`` the evaders on the target, ``outside`` the cars out of the arena (flat
    indices, ascending) for the cars ``playing`` during the step; ``alive``, ``turn``,
    ``captures``, ``reached``, ``capture_point`` and ``rewards`` updated in place, the
    games of ``limit`` steps timed out. ``marked``: a zeroed scratch mask of the cars, left
    zeroed. Returns (outcome, the flat indices of the cars put out -- captured, at the
    target, outside --, terminated, truncated)."""
    n, c = playing.shape
    flat_playing, flat_alive, flat_turn = playing.reshape(-1), alive.reshape(-1), turn.reshape(-1)
    outcome = np.zeros((n, c), dtype=np.int64)
    out = np.empty(len(pairs) + len(on_target) + len(outside), dtype=np.intp)
    # settle: capture first (each evader once, however many pursuers touch it) ...
    m = 0
    for j in range(len(pairs)):
        e, p = pairs[j, 0], pairs[j, 1]
        if flat_playing[e] and flat_playing[p] and not marked[e]:
            marked[e] = True
            out[m] = e
            m += 1
    out[:m].sort()
    caught = m
    # ... then the target ...
    for j in range(len(on_target)):
        e = on_target[j]
        if flat_playing[e] and not marked[e]:
            marked[e] = True
            out[m] = e
            m += 1
    home = m
    _credit(out, caught, CAPTURED, capture_reward, captures, playing, n_pursuers, rewards, outcome)
    _credit(out[caught:], home - caught, REACHED, loss_reward, reached, playing, n_pursuers,
            rewards, outcome)  # fmt: skip
    # ... then the walls
    for j in range(len(outside)):
        k = outside[j]
        if flat_playing[k] and not marked[k]:
            outcome[k // c, k % c] = LEFT
            rewards[k // c, k % c] += loss_reward
            out[m] = k
            m += 1
    for j in range(home):
        marked[out[j]] = False
    for j in range(caught):  # the interception points (the last evader's, of several at once)
        e = out[j]
        capture_point[e // c, 0], capture_point[e // c, 1] = x[e // c, e % c], y[e // c, e % c]
    for j in range(m):  # out of the game
        flat_alive[out[j]] = False
        flat_turn[out[j]] = 0.0
    # decide: the games where a car went out left with one side only
    last = -1
    for j in range(m):
        a = out[j] // c
        if a == last:
            continue
        last = a  # (an arena met again later has no car left: nothing changes)
        evaders = pursuers = False
        for i in range(c):
            if alive[a, i]:
                if i < n_pursuers:
                    pursuers = True
                else:
                    evaders = True
        if evaders == pursuers:
            continue
        code = OPPONENTS_OUT
        if pursuers:  # no evader left
            code = REACHED if reached[a] > 0 else (CAPTURED if captures[a] > 0 else OPPONENTS_OUT)
        for i in range(c):
            if alive[a, i]:
                outcome[a, i] = code
            alive[a, i] = False
    # time out (a truncation); the classic game's survivors gain capture_reward (Eq. 25)
    for a in range(n):
        if steps[a] >= limit:
            for i in range(c):
                if alive[a, i]:
                    outcome[a, i] = TIME_OUT
                if classic and i >= n_pursuers:
                    rewards[a, i] += capture_reward if alive[a, i] else 0.0
                alive[a, i] = False
    terminated = np.empty((n, c), dtype=np.bool_)
    truncated = np.empty((n, c), dtype=np.bool_)
    for a in range(n):
        for i in range(c):
            code = outcome[a, i]
            terminated[a, i] = playing[a, i] and code > 0 and code != TIME_OUT
            truncated[a, i] = playing[a, i] and code == TIME_OUT
    return outcome, out[:m], terminated, truncated
