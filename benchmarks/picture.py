"""Draw the README's picture: pure pursuit against the paper's evader from the test start.

python -m benchmarks.picture [--out docs/paper_test_start.png]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

import twocars
from twocars.policies import pure_pursuit, seek_target


def draw(path: str) -> str:
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    from twocars.render import save_png

    env = twocars.parallel_env(render_mode="rgb_array")
    obs, _ = env.reset(options={"initial_state": "paper_test"})
    policies = {"pursuer_0": pure_pursuit(env.config), "evader_0": seek_target(env.config)}
    while env.agents:
        actions = {a: np.array([policies[a](obs[a])], np.float32) for a in env.agents}
        obs, *_ = env.step(actions)
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    save_png(env.render(), path)
    env.close()
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="docs/paper_test_start.png")
    print(draw(parser.parse_args(argv).out))


if __name__ == "__main__":
    main()
