"""Draw the README's picture: pure pursuit against the paper's evader from the test start.

python -m benchmarks.picture [--out docs/paper_test_start.png]
"""

from __future__ import annotations

import argparse
import os

import twocars
from agents.loop import play_game
from twocars.policies import pure_pursuit, seek_target


def draw(path: str) -> str:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    from twocars.render import save_png

    env = twocars.parallel_env(render_mode="rgb_array")
    policies = {"pursuer_0": pure_pursuit(env.config), "evader_0": seek_target(env.config)}
    play_game(env, policies, "paper_test")
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    frame = env.render()
    assert frame is not None  # rgb_array mode
    save_png(frame, path)
    env.close()
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.picture", description=__doc__)
    parser.add_argument("--out", default="docs/paper_test_start.png")
    print(draw(parser.parse_args(argv).out))


if __name__ == "__main__":
    main()
