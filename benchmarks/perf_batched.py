"""The batched arenas' figures of ``benchmarks.perf``: ``BatchGame`` at n arenas, pymunk's
part alone (the ceiling the physics sets), the arenas on several processes, the Gymnasium
vector env and VMAS's ``simple_tag`` at the same sizes, and the scaling plot."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

import twocars

WARMUP = 20
"""Untimed steps before each batched run (and VMAS's)."""


def vector_env_steps_per_second(n: int, steps: int, seed: int = 0) -> float:
    """Env-steps per second of the Gymnasium vector env (``gymnasium.make_vec(
    "twocars/Pursuer-v0", vectorization_mode="vector_entry_point")``) with ``n`` games and
    its scripted evader, random actions drawn beforehand, after ``WARMUP`` untimed steps."""
    import gymnasium

    env = gymnasium.make_vec(
        "twocars/Pursuer-v0", num_envs=n, vectorization_mode="vector_entry_point"
    )
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, (8, n, 1)).astype(np.float32)
    for k in range(WARMUP):  # untimed: the first steps fault in fresh memory
        env.step(actions[k % 8])
    start = time.perf_counter()
    for k in range(steps):
        env.step(actions[k % 8])
    return n * steps / (time.perf_counter() - start)


def play(arenas: Any, actions: np.ndarray, pool: np.ndarray, first: int, count: int) -> None:
    """Steps ``first`` .. ``first + count - 1`` of batched ``arenas`` (a ``BatchGame`` or
    ``ShardedBatchGame``): step k steers by ``actions[k % 8]``, and the arenas it finishes
    restart from ``pool``'s starts, in turn from k."""
    for k in range(first, first + count):
        arenas.step(actions[k % 8])
        done = np.flatnonzero(arenas.over())
        arenas.reset_poses(pool[(k + np.arange(len(done))) % 256], done)


def batched_steps_per_second(
    n: int, steps: int, seed: int = 0, workers: int = 1
) -> tuple[float, float]:
    """Env-steps per second of ``n`` batched arenas (``twocars.batch``) stepped with random
    actions, observations and rewards included, finished arenas restarted (in the timing)
    from a pool of starts drawn beforehand, after ``WARMUP`` untimed steps; and, for reference, pymunk's part alone (the
    velocities set and ``space.step``, repeated on the same space afterwards with the cars
    at rest: a lower bound, its cache undisturbed by the rest of the step) in seconds per
    step. With ``workers`` > 1 the arenas are split over that many processes
    (``twocars.workers``) and pymunk's part is not timed (NaN)."""
    from twocars.batch import BatchGame
    from twocars.starts import sample_poses
    from twocars.workers import ShardedBatchGame

    cfg = twocars.make_config()
    rng = np.random.default_rng(seed)
    pool = sample_poses(cfg, rng, 256)  # (256, cars, 3)
    game: Any = BatchGame(cfg, n) if workers == 1 else ShardedBatchGame(cfg, n, workers=workers)
    game.reset_poses(pool[np.arange(n) % 256], np.arange(n))
    actions = rng.uniform(-1.0, 1.0, (8, n, game.n_cars))

    play(game, actions, pool, 0, WARMUP)  # untimed: the first steps fault in fresh memory
    start = time.perf_counter()
    play(game, actions, pool, WARMUP, steps)
    rate = n * steps / (time.perf_counter() - start)
    if workers > 1:
        game.close()
        return rate, float("nan")
    game.stop_cars()  # the cars stay in their arenas (the work is the same)
    start = time.perf_counter()
    for _ in range(steps):
        game.step_physics()
    return rate, (time.perf_counter() - start) / steps


def interleaved_shares(
    n: int, steps: int, seed: int = 0, block: int = 10, workers: int = 1
) -> dict[str, float]:
    """The vector env, pymunk's part alone and (``workers`` > 1) the arenas on that many
    processes against the batched arenas on one core, all live in one process and timed in
    alternating blocks of ``block`` steps (as ``batched_steps_per_second`` and
    ``vector_env_steps_per_second`` step them; pymunk's part on a second ``BatchGame``
    whose cars are at rest), ``steps`` steps each: the machine's drift, which spreads the
    ratio of runs timed one after the other by 30% on a shared 2-core VM (measured), falls
    on all of them alike. Returns ``vector_env_share`` (the vector env's env-steps/s over
    the batched arenas'), ``ceiling_share`` (the batched arenas' over pymunk's alone) and
    ``multicore_speedup`` (the processes' over one core's; with ``workers`` > 1)."""
    import gymnasium

    from twocars.batch import BatchGame
    from twocars.starts import sample_poses
    from twocars.workers import ShardedBatchGame

    cfg = twocars.make_config()
    rng = np.random.default_rng(seed)
    pool = sample_poses(cfg, rng, 256)
    games: list[Any] = [BatchGame(cfg, n), BatchGame(cfg, n)]
    if workers > 1:
        games.append(ShardedBatchGame(cfg, n, workers=workers))
    for g in games:
        g.reset_poses(pool[np.arange(n) % 256], np.arange(n))
    game, physics = games[:2]
    actions = rng.uniform(-1.0, 1.0, (8, n, game.n_cars))
    physics.step(actions[0])
    physics.stop_cars()
    env = gymnasium.make_vec(
        "twocars/Pursuer-v0", num_envs=n, vectorization_mode="vector_entry_point"
    )
    env.reset(seed=seed)
    learner = rng.uniform(-1.0, 1.0, (8, n, 1)).astype(np.float32)
    count = [1]  # the next step's number, shared by the batched arenas and the processes

    def stepper(arenas: Any) -> Any:
        def part(m: int) -> None:
            play(arenas, actions, pool, count[0], m)
            count[0] += m

        return part

    def vector(m: int) -> None:
        for k in range(m):
            env.step(learner[k % 8])

    def alone(m: int) -> None:
        for _ in range(m):
            physics.step_physics()

    parts = [stepper(game), vector, alone] + ([stepper(games[2])] if workers > 1 else [])
    spent = [0.0] * len(parts)
    for part in parts:  # untimed: the first steps fault in fresh memory
        part(WARMUP)
    for _ in range(max(1, steps // block)):
        for j, part in enumerate(parts):
            start = time.perf_counter()
            part(block)
            spent[j] += time.perf_counter() - start
    env.close()
    if workers > 1:
        games[2].close()
    out = {"vector_env_share": spent[0] / spent[1], "ceiling_share": spent[2] / spent[0]}
    if workers > 1:
        out["multicore_speedup"] = spent[0] / spent[3]
    return out


def vmas_steps_per_second(n: int, steps: int) -> float | None:
    """VMAS ``simple_tag`` (1 adversary, 1 good agent) on the CPU, if vmas is installed."""
    try:
        import torch
        import vmas
    except ImportError:
        return None
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one core, as the batched arenas
    env = vmas.make_env("simple_tag", num_envs=n, device="cpu", continuous_actions=True,
                        num_good_agents=1, num_adversaries=1, num_landmarks=0)  # fmt: skip
    env.reset()
    for _ in range(WARMUP):
        env.step([torch.rand(n, 2) * 2 - 1 for _ in env.agents])
    start = time.perf_counter()
    for _ in range(steps):
        env.step([torch.rand(n, 2) * 2 - 1 for _ in env.agents])
    rate = n * steps / (time.perf_counter() - start)
    torch.set_num_threads(threads)
    return rate


SCALING_SIZES = (1, 4, 16, 64, 256, 1024, 4096, 16384)
"""The numbers of arenas of ``--scaling``."""
SCALING_ENV_STEPS = 200_000
"""Env-steps per run and size of the scaling plot (at least 50 steps, at most 2000)."""


def scaling(repeats: int, workers: int, sizes: tuple[int, ...] = SCALING_SIZES) -> dict[str, Any]:
    """Env-steps per second against the number of arenas: the batched arenas on one core
    (and on ``workers`` processes if > 1) and VMAS's ``simple_tag`` on one thread, each the
    median of ``repeats`` runs of about ``SCALING_ENV_STEPS`` env-steps (at least 50 steps,
    at most 2000) per size."""
    rows = []
    for n in sizes:
        steps = max(50, min(2000, SCALING_ENV_STEPS // n))
        row: dict[str, Any] = {"arenas": n, "steps": steps}
        row["batched"] = statistics.median(
            batched_steps_per_second(n, steps, seed=r)[0] for r in range(repeats)
        )
        if workers > 1:
            row["multicore"] = statistics.median(
                batched_steps_per_second(n, steps, seed=r, workers=workers)[0]
                for r in range(repeats)
            )
        vmas = [vmas_steps_per_second(n, steps) for _ in range(repeats)]
        row["vmas"] = None if vmas[0] is None else statistics.median(v for v in vmas if v)
        rows.append(row)
        print(f"{n:>6} arenas: " + ", ".join(
            f"{k} {v:,.0f}/s" for k, v in row.items() if k in ("batched", "multicore", "vmas") and v
        ))  # fmt: skip
    return {"workers": workers, "repeats": repeats, "rows": rows}


def plot_scaling(result: dict[str, Any], path: str) -> None:
    """The ``scaling`` result as a log-log figure (PNG, written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from benchmarks.figures import save_figure

    rows = result["rows"]
    arenas = [r["arenas"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lines = [("batched", "twocars BatchGame, 1 core", "tab:blue", "o")]
    if result["workers"] > 1:
        lines.append(("multicore", f"twocars, {result['workers']} processes", "tab:green", "s"))
    lines.append(("vmas", "VMAS simple_tag 1v1, CPU, 1 thread", "tab:red", "^"))
    for key, label, color, marker in lines:
        points = [(a, r[key]) for a, r in zip(arenas, rows, strict=True) if r.get(key)]
        if points:
            ax.plot(*zip(*points, strict=True), marker=marker, color=color, label=label)
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("parallel arenas (envs)")
    ax.set_ylabel("env-steps per second")
    ax.set_title("Env-steps per second against the number of arenas (random actions)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, Path(path))
    plt.close(fig)


def batched_figures(n: int, steps: int, repeats: int, workers: int) -> dict[str, Any]:
    """The batched figures at ``n`` arenas, ``repeats`` rounds interleaved (each round: the
    shares timed in alternating blocks (``interleaved_shares``), the batched arenas with
    pymunk's part alone after them, the ``workers`` processes, the vector env, VMAS): each
    figure the median of its runs, each ratio the median of the rounds' ratios (the same
    round's numbers, so the machine's drift between rounds cancels; within a round, only
    the alternating blocks' shares are free of it). Printed."""
    batch_steps = max(200, steps // n)
    rounds: dict[str, list[float]] = {
        k: []
        for k in ("batched", "pymunk", "multi", "vector", "vmas", "vshare", "cshare", "mshare")
    }
    for r in range(repeats):
        shares = interleaved_shares(n, 2 * batch_steps, seed=r, workers=workers)
        rounds["vshare"].append(shares["vector_env_share"])
        rounds["cshare"].append(shares["ceiling_share"])
        if workers > 1:
            rounds["mshare"].append(shares["multicore_speedup"])
        rate, physics = batched_steps_per_second(n, batch_steps, seed=r)
        rounds["batched"].append(rate)
        rounds["pymunk"].append(physics)
        if workers > 1:
            rounds["multi"].append(batched_steps_per_second(n, batch_steps, r, workers)[0])
        rounds["vector"].append(vector_env_steps_per_second(n, batch_steps, seed=r))
        vmas = vmas_steps_per_second(n, batch_steps)
        if vmas is not None:
            rounds["vmas"].append(vmas)
    med = {k: statistics.median(v) for k, v in rounds.items() if v}

    def ratio(key: str, inverse: bool = False) -> float:
        pairs = zip(rounds[key], rounds["batched"], strict=True)
        return statistics.median((b / a) if inverse else (a / b) for a, b in pairs)

    out: dict[str, Any] = {
        "arenas": n,
        "median_steps_per_s": med["batched"],
        "runs": rounds["batched"],
        "pymunk_step_s": med["pymunk"],
        "pymunk_runs": rounds["pymunk"],
        "ceiling_share": statistics.median(
            b * p / n for b, p in zip(rounds["batched"], rounds["pymunk"], strict=True)
        ),
        "vector_env_steps_per_s": med["vector"],
        "vector_env_runs": rounds["vector"],
        "vector_env_share": ratio("vector"),
        "interleaved": {  # the same shares, timed in alternating blocks (interleaved_shares)
            "vector_env_share": statistics.median(rounds["vshare"]),
            "vector_env_share_runs": rounds["vshare"],
            "ceiling_share": statistics.median(rounds["cshare"]),
            "ceiling_share_runs": rounds["cshare"],
        },
    }
    print(
        f"{'batched':>18}: {med['batched']:>10,.0f} env-steps/s at {n} arenas (median of {repeats})"
    )
    print(
        f"{'pymunk alone':>18}: {med['pymunk'] * 1e6:>10,.0f} us per step of the {n} arenas "
        f"(a ceiling of {n / med['pymunk']:,.0f} env-steps/s; the batched: "
        f"{out['ceiling_share']:.0%} of it)"
    )
    if workers > 1:
        out["interleaved"].update(
            multicore_speedup=statistics.median(rounds["mshare"]),
            multicore_speedup_runs=rounds["mshare"],
        )
        out.update(
            workers=workers,
            multicore_steps_per_s=med["multi"],
            multicore_runs=rounds["multi"],
            multicore_speedup=ratio("multi"),
        )
        print(
            f"{'multicore':>18}: {med['multi']:>10,.0f} env-steps/s on {workers} processes "
            f"({out['multicore_speedup']:.2f}x one core; "
            f"{out['interleaved']['multicore_speedup']:.2f}x timed in alternating blocks)"
        )
    inter = out["interleaved"]
    print(
        f"{'vector env':>18}: {med['vector']:>10,.0f} env-steps/s ({out['vector_env_share']:.0%} "
        f"of the batched; {inter['vector_env_share']:.0%} timed in alternating blocks)"
    )
    print(
        f"{'interleaved':>18}: the batched arenas at {inter['ceiling_share']:.0%} of pymunk's "
        "part alone, timed in alternating blocks"
    )
    if "vmas" in med:
        out.update(
            vmas_steps_per_s=med["vmas"],
            vmas_runs=rounds["vmas"],
            ratio_vs_vmas=ratio("vmas", True),
        )
        print(
            f"{'vmas simple_tag':>18}: {med['vmas']:>10,.0f} env-steps/s ({out['ratio_vs_vmas']:.2f}x)"
        )
    else:
        print("vmas not installed: no batched comparison")
    return out
