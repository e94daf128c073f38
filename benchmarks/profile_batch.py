"""Where a batched step's time goes: the batched arenas and the Gymnasium vector env, under
``cProfile``, per step, by the functions that do the work.

    python -m benchmarks.profile_batch [--arenas 4096] [--steps 300]

The loop is ``benchmarks.perf``'s (random actions drawn beforehand, finished arenas
restarted from a pool of starts); the vector env's is ``make_vec("twocars/Pursuer-v0",
vectorization_mode="vector_entry_point")`` with its scripted evader. cProfile adds a small
cost per Python call, so the shares are what to read; ``benchmarks.perf`` gives the speeds.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
from typing import Any

import numpy as np

import twocars
from twocars.malloc import keep_freed_memory

COMMON_PARTS = {
    "pymunk (space.step and the records)": ("grid.py", "step"),
    "pymunk's contacts (arbiters out)": ("grid.py", "contacts"),
    "restarts (reset_poses)": ("batch.py", "reset_poses"),
}
COMPILED_PARTS = {
    "the move into pymunk's records (fused.move)": ("step.py", "move"),
    "after the physics: poses, observation, rewards, walls (fused.after_physics)": (
        "step.py",
        "after_physics",
    ),
    "the observation's two arctangents (fused.bearings)": ("observe.py", "bearings"),
    "the rules: contacts, ends, time out (fused.resolve, pymunk's contacts included)": (
        "batch_fused.py",
        "resolve",
    ),
}
NUMPY_PARTS = {
    "rules: contacts, target, walls, settle": ("batch.py", "_resolve"),
    "rules: decided games, time out": ("batch.py", "_end"),
    "observation kernel": ("batch_numpy.py", "kernel"),
    "packing the observations (float32)": ("batch_numpy.py", "pack"),
    "half-turn series (kinematics)": ("series.py", "half_turn"),
    "rewards (Eq. 45, progress)": ("rewards.py", "reinforcement"),
    "restarted bodies moved (jump)": ("batch_numpy.py", "jump"),
}
VECTOR_PARTS = {
    "the batched step (BatchGame.step)": ("batch.py", "step"),
    "scripted evader (steer_many)": ("policies.py", "steer_many"),
    "its steering settled without libm (fused.seek.steer)": ("seek.py", "steer"),
    "its exact Dubins paths, the rest (best_cs_inside_batch)": (
        "dubins.py",
        "best_cs_inside_batch",
    ),
    "restarts (reset_poses)": ("batch.py", "reset_poses"),
    "infos": ("vector.py", "_infos"),
}


def _profile(play: Any, steps: int) -> pstats.Stats:
    profiler = cProfile.Profile()
    profiler.enable()
    play(steps)
    profiler.disable()
    return pstats.Stats(profiler)


def _table(
    stats: pstats.Stats, parts: dict[str, tuple[str, str]], top: tuple[str, str], steps: int
) -> str:
    times: dict[tuple[str, str], float] = {}
    for (path, _, name), (_, _, _, cumulative, _) in stats.stats.items():  # type: ignore[attr-defined]
        key = (path.rsplit("/", 1)[-1], name)
        times[key] = times.get(key, 0.0) + cumulative
    total = times.get(top, float("nan"))
    lines = [f"| part | us per step | share of {top[1]} |", "|---|---|---|"]
    lines.append(f"| whole ({top[0]}:{top[1]}) | {total / steps * 1e6:,.0f} | 100% |")
    for label, key in parts.items():
        if key == top:
            continue
        t = times.get(key, 0.0)
        lines.append(f"| {label} | {t / steps * 1e6:,.0f} | {t / total:.0%} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, str]:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.profile_batch", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--arenas", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument(
        "--numpy", action="store_true", help="the numpy step (default: numba's where installed)"
    )
    args = parser.parse_args(argv)
    if args.arenas < 1 or args.steps < 1:
        parser.error("--arenas and --steps must be >= 1")
    keep_freed_memory()
    from twocars.batch import BatchGame
    from twocars.starts import sample_poses

    n, cfg = args.arenas, twocars.make_config()
    rng = np.random.default_rng(0)
    pool = sample_poses(cfg, rng, 256)
    actions = rng.uniform(-1.0, 1.0, (8, n, 2))
    game = BatchGame(cfg, n, compiled=False if args.numpy else None)
    game.reset_poses(pool[np.arange(n) % 256], np.arange(n))
    parts = {**COMMON_PARTS, **(COMPILED_PARTS if game.compiled else NUMPY_PARTS)}

    def play_batch(steps: int) -> None:
        for k in range(steps):
            game.step(actions[k % 8])
            done = np.flatnonzero(game.over())
            game.reset_poses(pool[(k + np.arange(len(done))) % 256], done)

    def step_batch(steps: int) -> None:  # the loop as one function, for its total
        play_batch(steps)

    play_batch(20)
    batch = _table(
        _profile(step_batch, args.steps),
        parts,
        ("profile_batch.py", "step_batch"),
        args.steps,
    )

    import gymnasium

    env = gymnasium.make_vec(
        "twocars/Pursuer-v0", num_envs=n, vectorization_mode="vector_entry_point"
    )
    env.reset(seed=0)
    vector_actions = rng.uniform(-1.0, 1.0, (8, n, 1)).astype(np.float32)

    def step_vector(steps: int) -> None:
        for k in range(steps):
            env.step(vector_actions[k % 8])

    step_vector(20)
    vector = _table(
        _profile(step_vector, args.steps),
        VECTOR_PARTS,
        ("profile_batch.py", "step_vector"),
        args.steps,
    )
    print(
        f"## {n} batched arenas ({'numba' if game.compiled else 'numpy'}), random actions\n\n{batch}\n"
    )
    print(f"## the vector env, {n} games, its scripted evader\n\n{vector}")
    return {"batch": batch, "vector": vector}


if __name__ == "__main__":
    main()
