"""The game's rules, written once, on (arenas, cars) arrays with cars in ``config.agents`` order.

The physics (``twocars.arena`` for one game, ``twocars.batch`` for many) moves the cars and
reports what touched what; these functions decide what that means. ``BatchGame`` calls them
on every step; the single env calls them (with one arena) only on the steps where its arena
reported a contact or the time limit was hit, so its scalar hot path keeps its speed.

- ``car_constants``: each car's speed and maximum turn rate (Eqs 19-20, Section 7).
- ``arc_velocity``: the kinematics of Eqs 19-20 over one step of constant steering.
- ``settle``: a step's contacts in order -- capture, then the target, then the walls -- with
  their terminal rewards, outcomes and tallies.
- ``decide``: games left with one side only: the outcome of the cars still in them.
- ``time_out``: the time limit (a truncation) and the classic game's survival reward.
- ``assign``: each pursuer chases its nearest live evader, each evader watches its nearest
  live pursuer.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from twocars.config import GameConfig
from twocars.outcomes import CAPTURED, LEFT, OPPONENTS_OUT, REACHED, TIME_OUT

NO_CARS = np.zeros(0, dtype=np.intp)
"""An empty array of flat car indices."""


def car_constants(config: GameConfig) -> tuple[list[float], list[float]]:
    """Each car's forward speed V (px/s) and maximum turn rate V/R (rad/s), pursuers first."""
    n_p, n_e = config.n_pursuers, config.n_evaders
    speed = [config.pursuer_speed] * n_p + [config.evader_speed] * n_e
    max_turn = [config.pursuer_turn_rate] * n_p + [config.evader_turn_rate] * n_e
    return speed, max_turn


def arc_velocities(
    speed: Sequence[float],
    turn: Sequence[float],
    heading: Sequence[float],
    dt: float,
    cars: Iterable[int],
) -> list[list[float]]:
    """The velocities (vx, vy) that move ``cars`` along the exact arcs of Eqs 19-20 in one step: a
    car at ``heading`` turning at ``turn`` (rad/s) for ``dt`` travels the chord of its arc,
    at the chord's heading (mid-arc), with length V dt sin(h)/h for the half turn
    h = turn dt / 2. pymunk integrates a kinematic body as p + v dt, so the body lands on
    the arc's end. (One call per step, not per car: the single env's hot path. The batched
    arenas compute the same on arrays with series for sin and cos, ``twocars.series``: 10x
    cheaper than numpy's, measured.)"""
    sin, cos = math.sin, math.cos
    out = []
    for i in cars:
        half = 0.5 * turn[i] * dt
        v = speed[i] * sin(half) / half if half != 0.0 else speed[i]
        chord = heading[i] + half
        out.append([v * cos(chord), v * sin(chord)])  # lists: cffi takes them 30% faster
    return out


def arc_velocity(speed: float, turn: float, heading: float, dt: float) -> tuple[float, float]:
    """``arc_velocities`` of one car."""
    vx, vy = arc_velocities((speed,), (turn,), (heading,), dt, (0,))[0]
    return vx, vy


def settle(
    config: GameConfig,
    playing: np.ndarray,
    pairs: np.ndarray,
    on_target: np.ndarray,
    outside: np.ndarray,
    rewards: np.ndarray,
    outcome: np.ndarray,
    captures: np.ndarray,
    reached: np.ndarray,
) -> np.ndarray:
    """Apply a step's contacts, in the game's order: capture first, then the target, then the
    walls (a car out of the game by one is not counted again by the next).

    ``playing`` (arenas, cars) are the cars in the game during the step; ``pairs`` (k, 2)
    the touching (evader, pursuer) pairs, ``on_target`` the evaders touching the target and
    ``outside`` the cars whose centre left the arena, as flat indices (arena * cars + car).
    A captured evader loses ``capture_reward`` and every playing pursuer of its arena gains
    it (Eq. 45's terminal terms); an evader at the target gains ``-loss_reward`` and every
    playing pursuer ``loss_reward``; a car outside gets ``loss_reward``. ``rewards``,
    ``outcome`` (codes of ``twocars.outcomes``) and the per-arena tallies ``captures`` and
    ``reached`` are updated in place. Returns the flat indices of the cars put out.
    """
    n_p, c = config.n_pursuers, playing.shape[1]
    flat_playing = playing.reshape(-1)
    out = np.zeros(playing.size, dtype=bool)
    caught = home = left = NO_CARS  # (each empty kind skipped: the single env's ends are rare
    if len(pairs):  # and small, where numpy's fixed cost per call dominates)
        pairs = pairs[flat_playing[pairs[:, 0]] & flat_playing[pairs[:, 1]]]
        out[pairs[:, 0]] = True
        caught = np.flatnonzero(out)  # each evader once, however many pursuers touch it
    if len(on_target):
        home = on_target[flat_playing[on_target] & ~out[on_target]]
        out[home] = True
    flat_outcome, flat_rewards = outcome.reshape(-1), rewards.reshape(-1)
    for cars, code, reward, tally in (
        (caught, CAPTURED, config.capture_reward, captures),
        (home, REACHED, config.loss_reward, reached),
    ):
        if len(cars):  # the evader loses the reward, every playing pursuer gains it
            flat_outcome[cars] = code
            flat_rewards[cars] -= reward
            count: int | np.ndarray
            arenas, count = cars // c, 1  # one evader: each arena at most once
            if c - n_p > 1:
                arenas, count = np.unique(arenas, return_counts=True)
            gain = np.where(playing[arenas, :n_p], reward, 0.0)
            rewards[arenas, :n_p] += gain if isinstance(count, int) else gain * count[:, None]
            tally[arenas] += count
    if len(outside):
        left = outside[flat_playing[outside] & ~out[outside]]
        flat_outcome[left] = LEFT
        flat_rewards[left] += config.loss_reward
    return np.concatenate([caught, home, left])


def decide(
    config: GameConfig,
    alive: np.ndarray,
    rows: np.ndarray,
    captures: np.ndarray,
    reached: np.ndarray,
    outcome: np.ndarray,
) -> None:
    """The games of arenas ``rows`` (indices) left with cars of one side only are decided:
    with no evader left, the pursuers' outcome is ``reached_target`` if any evader reached
    the target, else ``captured`` if any was captured, else ``opponents_out``; with no
    pursuer left, the evaders' is ``opponents_out``. Those cars leave the game (``alive``)."""
    n_p = config.n_pursuers
    still = alive[rows]
    evaders, pursuers = any_car(still[:, n_p:]), any_car(still[:, :n_p])
    over = evaders != pursuers  # one side left (both gone: decided before)
    ended, no_evader = rows[over], pursuers[over]
    decided = np.where(
        reached[ended] > 0, REACHED, np.where(captures[ended] > 0, CAPTURED, OPPONENTS_OUT)
    )
    code = np.where(no_evader, decided, OPPONENTS_OUT)[:, None]
    outcome[ended] = np.where(still[over], code, outcome[ended])
    alive[ended] = False


def time_out(
    config: GameConfig,
    steps: np.ndarray,
    limit: int,
    alive: np.ndarray,
    outcome: np.ndarray,
    rewards: np.ndarray,
) -> None:
    """The games that have played ``limit`` steps end for every car still in them: outcome
    ``time_out`` (a truncation, not a termination); in the classic game (no target) a
    surviving evader gains ``capture_reward`` (Eq. 25)."""
    late = np.flatnonzero(steps >= limit)
    if len(late):
        timed = alive[late]
        outcome[late] = np.where(timed, TIME_OUT, outcome[late])
        if config.target is None:
            n_p = config.n_pursuers
            rewards[late, n_p:] += np.where(timed[:, n_p:], config.capture_reward, 0.0)
        alive[late] = False


def assign(x: np.ndarray, y: np.ndarray, alive: np.ndarray, n_p: int, opponent: np.ndarray) -> None:
    """Each live pursuer chases its nearest live evader; each live evader watches its
    nearest live pursuer (the first on ties); a car with no live opponent keeps its last
    one, and so does a car out of the game (its last view is of the opponent it had in its
    last step). Updates ``opponent`` (arenas, cars) in place."""
    d = np.hypot(x[:, None, n_p:] - x[:, :n_p, None], y[:, None, n_p:] - y[:, :n_p, None])
    d_e = np.where(alive[:, None, n_p:], d, np.inf)  # (arenas, pursuers, evaders)
    d_p = np.where(alive[:, :n_p, None], d, np.inf)
    has_e = any_car(alive[:, n_p:])[:, None]
    has_p = any_car(alive[:, :n_p])[:, None]
    opponent[:, :n_p] = np.where(
        has_e & alive[:, :n_p], n_p + d_e.argmin(axis=2), opponent[:, :n_p]
    )
    opponent[:, n_p:] = np.where(has_p & alive[:, n_p:], d_p.argmin(axis=1), opponent[:, n_p:])


def any_car(mask: np.ndarray) -> np.ndarray:
    """``mask.any(axis=1)`` for (arenas, cars) masks, column by column: numpy's reduction
    over a short axis costs 10x more (measured)."""
    out = mask[:, 0].copy()
    for k in range(1, mask.shape[1]):
        out |= mask[:, k]
    return out
