"""The benchmark: agents x scenarios x seeds, evaluated on fixed seeded starts.

python -m benchmarks.run [--suite quick|default|paper] [--games N] [--seed S]
"""

from __future__ import annotations

import argparse
import time

import twocars
from benchmarks.evaluate import evaluation_starts, play_games, summarise
from twocars.policies import default_evader, pure_pursuit

SUITES = {"quick": 50, "default": 500, "paper": 500}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--suite", default="default", help=f"one of {sorted(SUITES)}")
    parser.add_argument("--games", type=int, help="evaluation starts (default: the suite's)")
    parser.add_argument("--seed", type=int, default=2010)
    args = parser.parse_args(argv)
    if args.suite not in SUITES:
        parser.error(f"unknown suite {args.suite!r}; valid suites: {sorted(SUITES)}")
    n = args.games or SUITES[args.suite]
    config = twocars.make_config()
    t0 = time.perf_counter()
    starts = evaluation_starts(config, n, args.seed)
    policies = {"pursuer_0": pure_pursuit(config), "evader_0": default_evader(config)}
    result = summarise(play_games(config, policies, starts), ["evader_0"])
    result["wall_time_s"] = time.perf_counter() - t0
    print("| agent | capture rate | escape rate | mean capture time (s) |\n|---|---|---|---|")
    print(
        f"| pure_pursuit | {result['capture_rate']:.3f} | {result['escape_rate']:.3f} "
        f"| {result['mean_capture_time']:.2f} |"
    )
    return result


if __name__ == "__main__":
    main()
