"""Robot realism (the ``experiment`` preset; every part off by default): the step's jittered
duration, and what the agents see through the camera and the radio (Sections 5.2, 6, 8)."""

from __future__ import annotations

from typing import Any

import numpy as np

from twocars.config import GameConfig
from twocars.observation import index, rate_bound, relative

_F32 = np.float32
_EPS_DOT = int(index("eps_dot")[0])


def jittered_dt(config: GameConfig, rng: np.random.Generator) -> float:
    """A step's duration: dt plus Gaussian jitter of std ``dt_jitter``, within ``dt_range``
    (Fig. 8: mean 0.09 s, about 0.05-0.19 s)."""
    lo, hi = config.dt_range
    return float(np.clip(config.dt + config.dt_jitter * rng.standard_normal(), lo, hi))


class Camera:
    """The observations the agents get: every car's pose with Gaussian noise (drawn once per
    car and step), eps_dot averaged over the last ``eps_dot_filter`` steps, and, with
    probability ``packet_loss``, the agent's previous observation instead of a new one."""

    def __init__(self, config: GameConfig, names: list[str]) -> None:
        self.config, self.names = config, names
        self._rate_max, self._r = rate_bound(config), config.car_radius
        self.reset()

    def reset(self) -> None:
        """A new game: no previous observation, no eps_dot history."""
        self._last: dict[str, np.ndarray] = {}
        self._history: list[list[float]] = [[] for _ in self.names]

    def observe(
        self,
        arena: Any,
        opponent: list[int],
        playing: list[int],
        raw: list[tuple[float, ...]],
        rng: np.random.Generator,
        fresh: bool = False,
    ) -> dict[str, np.ndarray]:
        """The observations of the ``playing`` cars, from the true ones ``raw`` (``fresh``:
        the game's first, never lost)."""
        cfg, a, names = self.config, arena, self.names
        n = len(names)
        seen = raw
        if cfg.position_noise or cfg.heading_noise:
            ex = cfg.position_noise * rng.standard_normal(n)
            ey = cfg.position_noise * rng.standard_normal(n)
            eh = cfg.heading_noise * rng.standard_normal(n)
            x = [a.x[i] + ex[i] for i in range(n)]
            y = [a.y[i] + ey[i] for i in range(n)]
            h = [a.heading[i] + eh[i] for i in range(n)]
            seen = list(raw)
            for i in playing:
                j = opponent[i]
                seen[i] = relative(
                    x[i], y[i], h[i], a.v[i], a.turn[i], x[j], y[j], h[j], a.v[j],
                    cfg.target, self._rate_max, self._r,
                )  # fmt: skip
        lost = rng.random(n) < cfg.packet_loss if cfg.packet_loss and not fresh else None
        obs = {}
        for i in playing:
            name = names[i]
            if lost is not None and lost[i] and name in self._last:
                obs[name] = self._last[name].copy()  # the packet was lost: act on the last
                continue
            values = np.array(seen[i], dtype=_F32)
            if cfg.eps_dot_filter > 1:  # running average of eps_dot (the experiment's filter)
                history = self._history[i]
                history.append(float(values[_EPS_DOT]))
                del history[: -cfg.eps_dot_filter]
                values[_EPS_DOT] = sum(history) / len(history)
            self._last[name] = values
            obs[name] = values.copy()
        return obs
