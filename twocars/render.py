"""Drawing the arena with pygame-ce: walls, target, cars with headings, trails, capture discs.

Imported only when an env renders (``pip install twocars[render]``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from twocars.config import GameConfig

try:
    import pygame
except ImportError as err:  # pragma: no cover - depends on the installation
    raise ImportError(
        "rendering needs pygame-ce: pip install 'twocars[render]' (or pip install pygame-ce)"
    ) from err

SCALE = 3  # screen pixels per arena pixel
MARGIN = 6  # arena pixels around the walls
PURSUER_COLOUR = (200, 40, 40)
EVADER_COLOUR = (30, 90, 200)
TARGET_COLOUR = (40, 160, 60)
WALL_COLOUR = (60, 60, 60)
BACKGROUND = (250, 250, 245)


class Renderer:
    """Keeps the trails and the pygame surface of one env (or of one arena: the ``*_arena``
    methods take any object with the ``twocars.arena.Arena`` attributes ``x``, ``y``,
    ``heading``, ``alive``, ``live``, ``n_cars`` and ``n_pursuers``). ``scale``: screen
    pixels per arena pixel."""

    def __init__(self, config: GameConfig, mode: str, fps: int, scale: float = SCALE) -> None:
        self.config = config
        self.mode = mode
        self.fps = fps
        self.scale = scale
        x0, y0, x1, y1 = config.arena
        self.size = (
            int((x1 - x0 + 2 * MARGIN) * scale),
            int((y1 - y0 + 2 * MARGIN) * scale),
        )
        self.trails: list[list[tuple[float, float]]] = []
        self.window: Any = None
        self.clock: Any = None
        if mode == "human":
            pygame.display.init()
            self.window = pygame.display.set_mode(self.size)
            pygame.display.set_caption("twocars")
            self.clock = pygame.time.Clock()
        self.surface = pygame.Surface(self.size)

    def to_screen(self, x: float, y: float) -> tuple[int, int]:
        x0, _, _, y1 = self.config.arena
        return (round((x - x0 + MARGIN) * self.scale), round((y1 - y + MARGIN) * self.scale))

    def reset(self, env: Any) -> None:
        self.reset_arena(env._arena)

    def record(self, env: Any) -> None:
        self.record_arena(env._arena)

    def draw(self, env: Any) -> np.ndarray | None:
        return self.draw_arena(env._arena)

    def reset_arena(self, arena: Any) -> None:
        """Start the trails at the cars' poses."""
        self.trails = [[(arena.x[i], arena.y[i])] for i in range(arena.n_cars)]

    def record_arena(self, arena: Any) -> None:
        """Extend the trails of the cars in the game."""
        for i in arena.live:
            self.trails[i].append((arena.x[i], arena.y[i]))

    def draw_arena(self, arena: Any) -> np.ndarray | None:
        """Draw the arena; an H x W x 3 uint8 frame in ``rgb_array`` mode, else None."""
        cfg, s, scale = self.config, self.surface, self.scale
        s.fill(BACKGROUND)
        x0, y0, x1, y1 = cfg.arena
        left, top = self.to_screen(x0, y1)
        right, bottom = self.to_screen(x1, y0)
        pygame.draw.rect(s, WALL_COLOUR, (left, top, right - left, bottom - top), width=2)
        if cfg.target is not None:
            pygame.draw.circle(
                s, TARGET_COLOUR, self.to_screen(*cfg.target), round(cfg.target_radius * scale)
            )
        for i in range(arena.n_cars):
            colour = PURSUER_COLOUR if i < arena.n_pursuers else EVADER_COLOUR
            trail = self.trails[i] if i < len(self.trails) else []
            if len(trail) > 1:
                pygame.draw.lines(
                    s, _tint(colour, 0.5), False, [self.to_screen(*p) for p in trail], 2
                )
            centre = self.to_screen(arena.x[i], arena.y[i])
            r = max(1, round(cfg.car_radius * scale))
            if i < arena.n_pursuers:  # capture disc: an evader's centre inside it is captured
                pygame.draw.circle(
                    s, _tint(colour, 0.7), centre, round(cfg.capture_radius * scale), 1
                )
            pygame.draw.circle(s, colour, centre, r, 0 if arena.alive[i] else 2)
            th = arena.heading[i]
            nose = (centre[0] + 2 * r * math.cos(th), centre[1] - 2 * r * math.sin(th))
            pygame.draw.line(s, colour, centre, nose, 3)
        if self.mode == "human":
            self.window.blit(s, (0, 0))
            pygame.event.pump()
            pygame.display.update()
            self.clock.tick(self.fps)
            return None
        return np.transpose(pygame.surfarray.array3d(s), (1, 0, 2)).copy()

    def close(self) -> None:
        if self.window is not None:
            pygame.display.quit()
            self.window = None


def _tint(colour: tuple[int, int, int], white: float) -> tuple[int, int, int]:
    """``colour`` mixed with a fraction ``white`` of white."""
    r, g, b = (round(c + (255 - c) * white) for c in colour)
    return (r, g, b)


def save_png(frame: np.ndarray, path: str) -> None:
    """Write an H x W x 3 uint8 frame as a PNG."""
    surface = pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
    pygame.image.save(surface, path)
