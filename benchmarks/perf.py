"""Env-steps per second of the 1v1 parallel env, beside MPE2's ``simple_tag`` when installed.

    python -m benchmarks.perf [--steps 100000] [--repeats 5] [--json out.json]
                              [--batch 4096] [--workers 2] [--evaluate 1000]
                              [--scaling docs/scaling.png]

Both envs are stepped with random actions drawn beforehand (so the timing is the env's, not
the sampler's), resetting whenever a game ends; each figure is the median of ``--repeats``
runs, measured in the same process, and the ratio compares the medians. MPE2's game is its
highest ``simple_tag_v*`` module (``simple_tag_v4`` in mpe2 1.2, ``simple_tag_v3`` before;
named in the result's ``mpe2_module``) with one adversary, one good agent and no obstacles,
continuous actions. ``--batch N`` also times N batched arenas, pymunk's share of their step
alone (the ceiling the physics sets), and VMAS's ``simple_tag`` 1v1 with N envs on one CPU
thread when vmas is installed, and with ``--workers K`` the same arenas split over K
processes (``twocars.workers``); ``--evaluate N`` the evaluation of agents on N starts;
``--scaling PNG`` env-steps/s against the number of arenas (1 to 16384) beside VMAS.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import statistics
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

import twocars
from benchmarks.perf_batched import SCALING_SIZES, batched_figures, plot_scaling, scaling
from twocars.io import write_json_atomic
from twocars.malloc import keep_freed_memory


def steps_per_second(make_env: Callable[[], Any], steps: int, seed: int = 0) -> float:
    """Env-steps per second (one joint action = one env-step) with random actions."""
    env = make_env()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    table = {
        a: rng.uniform(
            env.action_space(a).low, env.action_space(a).high, (1024, *env.action_space(a).shape)
        ).astype(np.float32)
        for a in env.possible_agents
    }
    start = time.perf_counter()
    for k in range(steps):
        if not env.agents:
            env.reset()
        row = k % 1024
        env.step({a: table[a][row] for a in env.agents})
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def mpe2_simple_tag() -> ModuleType | None:
    """MPE2's highest ``simple_tag_v*`` module (v4 in mpe2 1.2, v3 before), or None when
    mpe2 is not installed (or has none)."""
    try:
        import mpe2
    except ImportError:
        return None
    versions = []
    for info in pkgutil.iter_modules(mpe2.__path__):
        match = re.fullmatch(r"simple_tag_v(\d+)", info.name)
        if match:
            versions.append((int(match.group(1)), info.name))
    if not versions:
        return None
    return importlib.import_module(f"mpe2.{max(versions)[1]}")


def mpe2_factory() -> Callable[[], Any] | None:
    """MPE2 simple_tag 1v1 without obstacles, or None when mpe2 is not installed."""
    module = mpe2_simple_tag()
    if module is None:
        return None
    return lambda: module.parallel_env(
        num_good=1, num_adversaries=1, num_obstacles=0, max_cycles=500, continuous_actions=True
    )


def measure(steps: int, repeats: int) -> dict[str, Any]:
    envs: dict[str, Callable[[], Any]] = {"twocars": twocars.parallel_env}
    mpe2 = mpe2_factory()
    if mpe2 is not None:
        envs["mpe2_simple_tag"] = mpe2
    runs: dict[str, list[float]] = {name: [] for name in envs}
    for r in range(repeats):  # interleaved, so that load on the machine hits both alike
        for name, make in envs.items():
            runs[name].append(steps_per_second(make, steps, seed=r))
    result: dict[str, Any] = {
        "steps_per_run": steps,
        "repeats": repeats,
        "median_steps_per_s": {k: statistics.median(v) for k, v in runs.items()},
        "runs": runs,
    }
    if mpe2 is not None:
        med = result["median_steps_per_s"]
        result["ratio_vs_mpe2"] = med["twocars"] / med["mpe2_simple_tag"]
        result["mpe2_module"] = mpe2_simple_tag().__name__  # type: ignore[union-attr]
    return result


EVALUATED = ("facl_improved", "facl_batched", "qlearning", "pn", "pure_pursuit")


def evaluation_seconds(n: int, repeats: int, seed: int = 0) -> dict[str, float]:
    """Seconds (median of ``repeats``) to evaluate each agent of ``EVALUATED`` (untrained:
    their initial tables) against the paper's evader on ``n`` seeded starts of the paper's
    game, with ``benchmarks.evaluate.play`` (batched arenas)."""
    from agents.registry import make_agent
    from benchmarks.evaluate import evaluation_starts, play
    from twocars.policies import Policy, default_evader

    cfg = twocars.make_config()
    starts = evaluation_starts(cfg, n, seed)
    out = {}
    for name in EVALUATED:
        policies: dict[str, Policy] = {
            "pursuer_0": make_agent(name, cfg),
            "evader_0": default_evader(cfg),
        }
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            play(cfg, policies, starts)
            times.append(time.perf_counter() - t0)
        out[name] = statistics.median(times)
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.perf",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--steps", type=int, default=100_000, help="env-steps per run")
    parser.add_argument("--repeats", type=int, default=5, help="runs per env (median)")
    parser.add_argument("--json", help="also write the result to this JSON file")
    parser.add_argument("--batch", type=int, default=0, help="also time this many batched arenas")
    parser.add_argument(
        "--evaluate", type=int, default=0, help="also time evaluating agents on this many starts"
    )
    parser.add_argument(
        "--workers", type=int, default=1, help="also time the batched arenas on this many processes"
    )
    parser.add_argument(
        "--scaling", metavar="PNG", help="also plot env-steps/s against the number of arenas"
    )
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeats < 1 or args.workers < 1:
        parser.error("--steps, --repeats and --workers must be >= 1")
    keep_freed_memory()  # batched arenas' temporaries reuse memory (process-wide: opt-in)
    result = measure(args.steps, args.repeats)
    for name, value in result["median_steps_per_s"].items():
        print(f"{name:>18}: {value:>10,.0f} env-steps/s (median of {args.repeats})")
    if "ratio_vs_mpe2" in result:
        print(f"{'ratio':>18}: {result['ratio_vs_mpe2']:.1f}x MPE2 ({result['mpe2_module']})")
    else:
        print("mpe2 not installed (pip install 'twocars[peers]'): no ratio")
    if args.batch:
        result["batched"] = batched_figures(args.batch, args.steps, args.repeats, args.workers)
    if args.evaluate:
        result["evaluation_s"] = evaluation_seconds(args.evaluate, args.repeats)
        for name, seconds in result["evaluation_s"].items():
            print(f"{name:>18}: {seconds:.2f} s to evaluate on {args.evaluate} starts")
    if args.scaling:
        result["scaling"] = scaling(args.repeats, args.workers, SCALING_SIZES)
        plot_scaling(result["scaling"], args.scaling)
    if args.json:
        write_json_atomic(args.json, result)
    return result


if __name__ == "__main__":
    main()
