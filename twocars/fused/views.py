"""The Gymnasium vector env's packing of a step (``twocars.vector.SingleAgentVectorEnv``),
compiled: the joint steering put together, the learner's rewards, ends, outcomes and
observations taken out of every car's (the restarted games' zeroed), and its infos, each in
one pass over the games with the numpy version's numbers (at 4096 games each of these was a
dozen numpy calls, 0.05-0.13 ms: measured)."""

from __future__ import annotations

import numpy as np

from twocars.fused.numbers import jit
from twocars.outcomes import CAPTURED


@jit
def joint_steering(
    learner: np.ndarray, others: np.ndarray, car: int, rest: np.ndarray, done: np.ndarray,
    steering: np.ndarray,
) -> None:  # fmt: skip
    """Each game's steering (n, cars): the learner's (float64) in column ``car``, the
    scripted laws' ``others`` in columns ``rest``, 0 in the games that ended (``done``: they
    restart instead)."""
    for a in range(len(learner)):
        if done[a]:
            steering[a, :] = 0.0
            continue
        steering[a, car] = learner[a]
        for j in range(len(rest)):
            steering[a, rest[j]] = others[a, j]


@jit
def learner_outputs(
    obs: np.ndarray, rewards: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
    outcome: np.ndarray, car: int, fresh: np.ndarray, view: np.ndarray, reward: np.ndarray,
    term: np.ndarray, trunc: np.ndarray, code: np.ndarray,
) -> None:  # fmt: skip
    """Car ``car``'s observations into ``view`` (n, SIZE), and its reward, ends and outcome;
    those of the ``fresh`` games (restarted this step) 0, False and 0 (the reset's)."""
    for a in range(len(fresh)):
        for k in range(obs.shape[2]):
            view[a, k] = obs[a, car, k]
        if fresh[a]:
            reward[a], term[a], trunc[a], code[a] = 0.0, False, False, 0
        else:
            reward[a], code[a] = rewards[a, car], outcome[a, car]
            term[a], trunc[a] = terminated[a, car], truncated[a, car]


@jit
def learner_infos(
    x: np.ndarray, y: np.ndarray, heading: np.ndarray, steps: np.ndarray,
    capture_point: np.ndarray, code: np.ndarray, car: int, pursuer: bool, dt: float,
    pose: np.ndarray, point: np.ndarray, outcome: np.ndarray, time: np.ndarray,
) -> None:  # fmt: skip
    """The Gymnasium vector env's infos of car ``car`` in every arena in one pass
    (``twocars.vector``, its numpy version's numbers): its pose; the capture point where a
    ``pursuer``'s ``code`` is a capture, else its own position; the outcome codes; the game
    time, steps x dt."""
    for a in range(len(code)):
        px, py = x[a, car], y[a, car]
        pose[a, 0], pose[a, 1], pose[a, 2] = px, py, heading[a, car]
        if pursuer and code[a] == CAPTURED:
            px, py = capture_point[a, 0], capture_point[a, 1]
        point[a, 0], point[a, 1] = px, py
        outcome[a] = code[a]
        time[a] = steps[a] * dt
