"""A ceiling on every pursuer's capture rate against its best response: the starts from which an
open-loop evader escapes every interception the paper's solver knows.

A plan of ``benchmarks.search_evader`` is open loop: the evader's path from a start does not
depend on the pursuer. If the time-optimal interception solver (``baselines.optimal.intercept``,
the paper's condition 3: every CS and CC path of the pursuer, switching on the game's steps,
staying in the arena) finds no capture of that path before it reaches the target (or survives
the game), then no pursuer driving such paths captures that evader from that start -- whatever
it learned. The share of held-out starts with such an escape is therefore an upper bound on a
pursuer's capture rate against its best response (strictly: on the pursuers the solver
models; a pursuer driving other paths is not covered). The plans tried are those the planner
found against the given pursuers; more plans can only lower the bound.

    python -m benchmarks.escape_bound --pursuers pn,pure_pursuit,results/pop/seed0/population_pursuer.npz

A pursuer is named as ``--pursuers`` takes it: a fixed law or learner by name, with
hyper-parameters after colons (``pn:gain=5:pursuit=1``), or a saved agent (``.npz``). The
report also counts the starts every pursuer given loses to its planner: losses shared by
pursuers that steer differently are the start's, not one law's. ``--config KEY=VALUE``
plays a variant of the game (e.g. ``pursuer_turn_rate=0.3``: a pursuer that can turn around
inside the arena), the starts drawn in it.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from agents.base import Agent, AgentFileError
from agents.registry import make_agent
from agents.training import draw_starts
from baselines.optimal import intercept
from benchmarks.exploit import capturable_filter
from benchmarks.population import config_argument, config_overrides
from benchmarks.search_evader import SearchBudget, SearchEvader
from twocars.config import GameConfig, make_config
from twocars.policies import default_evader
from twocars.rules import arc_velocity
from twocars.starts import Start


def plan_path(
    config: GameConfig, pose: tuple[float, float, float], plan: np.ndarray, horizon: int
) -> tuple[np.ndarray, np.ndarray, bool, bool]:
    """The evader's path from ``pose`` steering ``plan`` (its segments over ``horizon``
    steps; float32, as the env's actions), with the game's kinematics (``arc_velocity``,
    integrated as pymunk does): positions up to the step it reaches the target, leaves the
    arena or the game times out, and (reached, left)."""
    dt, w_max, v = config.dt, config.evader_turn_rate, config.evader_speed
    tx, ty = config.target  # type: ignore[misc]
    reach = config.car_radius + config.target_radius
    x0, y0, x1, y1 = config.arena
    seg_len = -(-horizon // len(plan))
    x, y, th = pose
    xs, ys = [x], [y]
    for k in range(config.max_cycles):
        steer = float(np.float32(plan[min(k // seg_len, len(plan) - 1)]))
        w = w_max * min(max(steer, -1.0), 1.0)  # Eqs 19-20
        vx, vy = arc_velocity(v, w, th, dt)  # as evader_path (baselines.optimal) integrates
        x, y, th = x + vx * dt, y + vy * dt, th + w * dt
        xs.append(x)
        ys.append(y)
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            return np.array(xs), np.array(ys), False, True
        if math.hypot(tx - x, ty - y) < reach:
            return np.array(xs), np.array(ys), True, False
    return np.array(xs), np.array(ys), False, False


def escapes(
    config: GameConfig, starts: Sequence[Start], plans: np.ndarray, horizon: int
) -> np.ndarray:
    """Per start, whether its plan (a row of ``plans``; NaN rows: none) is an escape no
    interception of the solver catches: the path stays in the arena and the solver finds no
    capture on it before its end (the target reached, or the game's time out)."""
    out = np.zeros(len(starts), dtype=bool)
    for i, (start, plan) in enumerate(zip(starts, plans, strict=True)):
        if np.isnan(plan).any():
            continue
        xs, ys, reached, left = plan_path(config, start["evader_0"], plan, horizon)
        if left:
            continue
        out[i] = not intercept(config, start["pursuer_0"], (xs, ys, reached)).capturable
    return out


def pursuer(spec: str, config: GameConfig) -> Agent:
    """The pursuer ``spec`` names: a saved agent (``.npz``), or an agent's name (a registered
    one, or ``module:Class``) with its hyper-parameters as numbers after colons
    (``pn:gain=5:pursuit=1``)."""
    if spec.endswith(".npz"):
        return Agent.load(spec)
    parts = spec.split(":")
    first = next((i for i, part in enumerate(parts) if "=" in part), len(parts))
    kwargs: dict[str, Any] = {}
    for pair in parts[first:]:
        key, _, value = pair.partition("=")
        try:
            kwargs[key] = float(value)
        except ValueError:
            key = ""
        if not key:
            raise ValueError(f"pursuer {spec!r}: {pair!r} is not key=number")
    return make_agent(":".join(parts[:first]), config, **kwargs)


def bound(
    pursuers: Sequence[str],
    n_eval: int = 300,
    seed: int = 0,
    search: SearchBudget | None = None,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The planner searched against each of ``pursuers`` on the held-out capturable starts of
    ``benchmarks.population`` (seed 7,000,000); for each, its capture rate against the
    planner; and the share of starts that some plan found escapes every interception of the
    solver: ``1 -`` that share is a ceiling on any (solver-modelled) pursuer's capture rate
    against its best response. ``overrides``: the game's config changed from the paper's."""
    config = make_config(**(overrides or {}))
    held_out = draw_starts(config, n_eval, 7_000_000, capturable_filter())
    scripted = default_evader(config)
    free = np.zeros(n_eval, dtype=bool)
    lost_by_all = np.ones(n_eval, dtype=bool)
    rows = {}
    for name in pursuers:
        planner = SearchEvader(config, pursuer(name, config), scripted, search, seed=seed)
        planner.plan(held_out)
        found = escapes(config, held_out, planner.plans, planner.horizon)
        free |= found
        captured = (planner.scores >= 1.0) & (planner.scores < 2.0)  # by this pursuer
        lost_by_all &= ~captured
        rows[name] = {
            "capture_vs_planner": float(captured.mean()),
            "escapes_all_interceptions": int(found.sum()),
            # a plan this pursuer captured that the solver cannot: the solver's paths do
            # not cover this pursuer (the ceiling does not hold for it)
            "captured_yet_unsolved": int((found & captured).sum()),
        }
        print(f"{name}: captures {captured.mean():.3f} against its planner; "
              f"{int(found.sum())} of the plans escape every interception "
              f"({int((found & captured).sum())} of them captured by {name})")  # fmt: skip
    result = {"n_eval": n_eval, "config": dict(overrides or {}), "pursuers": rows,
              "escape_every_interception": int(free.sum()), "ceiling": float(1.0 - free.mean()),
              "lost_by_every_pursuer": int(lost_by_all.sum())}  # fmt: skip
    print(f"ceiling on the capture rate against a best response: {result['ceiling']:.3f} "
          f"({int(free.sum())} of {n_eval} starts escape every interception); "
          f"{int(lost_by_all.sum())} starts lost by every pursuer given")  # fmt: skip
    return result


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.escape_bound", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--pursuers", default="pn")
    parser.add_argument("--n-eval", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    config_argument(parser)
    args = parser.parse_args(argv)
    overrides = config_overrides(parser, args)
    names = [p.strip() for p in args.pursuers.split(",") if p.strip()]
    if not names or args.n_eval < 1:
        parser.error("--pursuers must name at least one pursuer, and --n-eval be >= 1")
    config = make_config(**overrides)
    for name in names:  # each named pursuer made once here: a bad one is an error naming it
        try:
            pursuer(name, config)
        except (ValueError, AgentFileError) as err:
            parser.error(str(err))
    return bound(names, args.n_eval, args.seed, overrides=overrides)


if __name__ == "__main__":
    main()
