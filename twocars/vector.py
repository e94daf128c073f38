"""Gymnasium ``VectorEnv``s of one car's view on batched arenas (``twocars.batch``).

``gymnasium.make_vec("twocars/Pursuer-v0", num_envs=4096,
vectorization_mode="vector_entry_point")`` returns a ``PursuerVectorEnv``, and
``"twocars/Evader-v0"`` an ``EvaderVectorEnv``: ``num_envs`` games in one pymunk space, the
learner being each game's ``pursuer_0`` (``evader_0``) and every other car following the
scripted laws of ``twocars.single_agent`` (the paper's evader, pure-pursuit pursuers; or
the ``policies`` given), applied to every game at once (``twocars.batch.steer_many``).
``SingleAgentVectorEnv(num_envs, learner=...)`` takes any car as the learner.

Autoreset mode: next step (Gymnasium's default): the step after a game ends resets it,
ignoring that step's action, and returns its first observation with reward 0.

``infos`` follow the single view's schema, stacked as Gymnasium's ``sync`` mode stacks them:
``pose`` (n, 3) float64 (x, y, heading), ``outcome`` (n,) int (``twocars.OUTCOMES``, 0 while
playing), ``time`` (n,) float64 (s of game time), ``point`` (n, 2) float64 (the interception
point of a capture, else the car's own position, as the single env's), each with its mask
``_pose``, ``_outcome``, ... (all True: every game has every key). On an autoreset step the
info is the reset one (outcome 0, time 0, the start position).

Options: ``max_episode_steps`` (which ``make_vec`` passes: the registered 500 unless given)
caps the games' ``max_cycles``, so that a game is truncated by the game itself (outcome
``time_out``) after ``min(max_cycles, max_episode_steps)`` steps, as long as ``sync`` mode's
episodes (-1 or None: no cap). ``normalize=True`` maps the observations from their bounds to
[-1, 1] (``twocars.observation.Normalizer``). ``render_mode="rgb_array"``: ``render()``
returns one RGB image of the first arenas (up to ``RENDERED``, on a grid of up to 4 x 4),
drawn by ``twocars.render`` (pygame-ce).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from twocars import fused
from twocars.batch import BatchGame
from twocars.config import GameConfig, is_integer, make_config
from twocars.env import PursuitEvasionEnv
from twocars.observation import Normalizer, bounds
from twocars.outcomes import CAPTURED
from twocars.policies import Policy, steer_many
from twocars.single_agent import scripted_policies
from twocars.starts import StartPool

RENDERED = 16
"""How many arenas ``render()`` draws at most (the first ones)."""


def episode_limit(config: GameConfig, max_episode_steps: int | None) -> GameConfig:
    """``config`` with ``max_cycles`` capped at ``max_episode_steps`` (None or -1: no cap;
    anything else must be a positive integer)."""
    if max_episode_steps is None or (is_integer(max_episode_steps) and max_episode_steps == -1):
        return config
    if not is_integer(max_episode_steps) or max_episode_steps < 1:
        raise ValueError(
            f"max_episode_steps must be a positive integer (or None, -1: no limit), "
            f"got {max_episode_steps!r}"
        )
    if max_episode_steps < config.max_cycles:
        return config.replace(max_cycles=int(max_episode_steps))
    return config


class _ArenaRow:
    """One batched arena seen as a ``twocars.arena.Arena`` by the renderer."""

    def __init__(self, game: BatchGame, a: int) -> None:
        self.x, self.y, self.heading = game.x[a], game.y[a], game.heading[a]
        self.alive = game.alive[a]
        self.live = np.flatnonzero(self.alive).tolist()
        self.n_cars, self.n_pursuers = game.n_cars, game.n_p


class SingleAgentVectorEnv(VectorEnv):
    """``num_envs`` games on batched arenas seen by one car, ``learner``."""

    metadata: dict[str, Any] = {  # noqa: RUF012 - as gymnasium declares it (per instance)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": PursuitEvasionEnv.metadata["render_fps"],
    }

    def __init__(
        self,
        num_envs: int = 1,
        config: GameConfig | None = None,
        *,
        learner: str = "pursuer_0",
        policies: Mapping[str, Policy] | None = None,
        render_mode: str | None = None,
        normalize: bool = False,
        max_episode_steps: int | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r} for the vector env; valid: "
                f"{self.metadata['render_modes']} (or None)"
            )
        if config is None:
            config = make_config(**overrides)
        elif overrides:
            config = config.replace(**overrides)
        self.config = episode_limit(config, max_episode_steps)
        self.learner = learner
        others = scripted_policies(self.config, learner, policies)
        self._car = self.config.agents.index(learner)
        rest = [k for k, a in enumerate(self.config.agents) if a != learner]
        self._laws = [others[self.config.agents[k]] for k in rest]
        # the other cars' columns: a slice where they are consecutive (views, not copies)
        contiguous = rest == list(range(rest[0], rest[-1] + 1)) if rest else False
        self._rest: list[int] | slice = slice(rest[0], rest[-1] + 1) if contiguous else rest
        self._rest_index = np.array(rest, dtype=np.intp)
        self.num_envs = int(num_envs)
        self.game = BatchGame(self.config, self.num_envs)
        low, high = bounds(self.config)
        self._normalize = Normalizer(low, high) if normalize else None
        if normalize:
            self.single_observation_space = spaces.Box(-1.0, 1.0, low.shape, dtype=np.float32)
        else:
            self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self._renderers: list[Any] = []
        if render_mode is not None:
            from twocars.render import Renderer  # pygame only when rendering

            shown = min(self.num_envs, RENDERED)
            scale = {1: 3, 2: 2}.get(math.ceil(math.sqrt(shown)), 1)
            fps = self.metadata["render_fps"]
            self._renderers = [Renderer(self.config, render_mode, fps, scale) for _ in range(shown)]
        self._starts = StartPool(self.config, np.random.default_rng(), max(self.num_envs, 1024))
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._reset_done = False
        self._obs = np.zeros((self.num_envs, self.game.n_cars, len(low)), np.float32)

    # ---- the Gymnasium API --------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._starts = StartPool(self.config, np.random.default_rng(seed), self._starts.size)
        starts = (options or {}).get("initial_state")
        everyone = np.arange(self.num_envs)
        if starts is None:
            self.game.reset_poses(self._starts.take(self.num_envs), everyone)
        else:  # one start (a dict or a named one) for every game, or a list of one per game
            one = isinstance(starts, str | Mapping)
            starts = [starts] * self.num_envs if one else list(starts)
            self.game.reset(starts)
        self._reset_done = True
        self._done[:] = False
        self._obs = self.game.observe()
        for a, renderer in enumerate(self._renderers):
            renderer.reset_arena(_ArenaRow(self.game, a))
        return self._view(self._obs), self._infos(np.zeros(self.num_envs, dtype=np.int64))

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._reset_done:
            raise RuntimeError("step() before reset(): call reset() first")
        actions = np.asarray(actions)
        if (
            actions.shape not in ((self.num_envs,), (self.num_envs, 1))
            or actions.dtype.kind not in "fiu"
        ):
            raise ValueError(
                f"actions must be real numbers of shape ({self.num_envs}, 1) or "
                f"({self.num_envs},), got {actions.dtype} of shape {actions.shape}"
            )
        game, car, rest, n = self.game, self._car, self._rest, self.num_envs
        others = steer_many(self._laws, self._obs[:, rest], game.alive[:, rest])
        learner = actions.astype(np.float64).reshape(n)
        if fused.ENABLED:  # one pass each (twocars.fused.views: the same numbers)
            steering = np.empty((n, game.n_cars))
            fused.joint_steering(learner, others, car, self._rest_index, self._done, steering)
        else:
            steering = np.zeros((n, game.n_cars))
            steering[:, rest], steering[:, car] = others, learner
            steering[self._done] = 0.0
        obs, rewards, terminated, truncated, outcome = game.step(steering)
        fresh = np.flatnonzero(self._done)
        if len(fresh):  # next-step autoreset of the games that ended last step
            game.reset_poses(self._starts.take(len(fresh)), fresh)
            obs[fresh] = game.observe(fresh)
        if fused.ENABLED and self._normalize is None:
            view = np.empty((n, obs.shape[2]), dtype=np.float32)
            reward, code = np.empty(n), np.empty(n, dtype=np.int64)
            term, trunc = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
            fused.learner_outputs(obs, rewards, terminated, truncated, outcome, car,
                                  self._done, view, reward, term, trunc, code)  # fmt: skip
        else:
            reward = rewards[:, car].copy()
            term, trunc = terminated[:, car].copy(), truncated[:, car].copy()
            code = outcome[:, car].copy()
            reward[fresh], term[fresh], trunc[fresh], code[fresh] = 0.0, False, False, 0
            view = self._view(obs)
        self._record(fresh)
        self._done = term | trunc
        self._obs = obs
        return view, reward, term, trunc, self._infos(code)

    def render(self) -> np.ndarray | None:  # type: ignore[override]  # one image, not a tuple
        """The first arenas (up to ``RENDERED``) on a grid, one H x W x 3 uint8 image (with
        ``render_mode="rgb_array"``; else None)."""
        if not self._renderers:
            return None
        frames = [r.draw_arena(_ArenaRow(self.game, a)) for a, r in enumerate(self._renderers)]
        cols = math.ceil(math.sqrt(len(frames)))
        rows = math.ceil(len(frames) / cols)
        h, w, _ = frames[0].shape
        from twocars.render import BACKGROUND

        image = np.empty((rows * h, cols * w, 3), dtype=np.uint8)
        image[:] = BACKGROUND
        for k, frame in enumerate(frames):
            r, c = divmod(k, cols)
            image[r * h : (r + 1) * h, c * w : (c + 1) * w] = frame
        return image

    def close_extras(self, **kwargs: Any) -> None:
        for renderer in getattr(self, "_renderers", ()):  # also when __init__ failed
            renderer.close()

    # ---- helpers ------------------------------------------------------------------------
    def _view(self, obs: np.ndarray) -> np.ndarray:
        if self._normalize is None:  # a copy (np.take: faster than a strided view's copy)
            return np.take(obs, self._car, axis=1)
        return self._normalize(obs[:, self._car])

    def _infos(self, code: np.ndarray) -> dict[str, Any]:
        """The learner's infos, stacked (see the module's docstring)."""
        game, car, n = self.game, self._car, self.num_envs
        pose, point = np.empty((n, 3)), np.empty((n, 2))
        outcome: np.ndarray
        time: np.ndarray
        if fused.ENABLED:  # one pass (12 numpy calls cost 0.1 ms at 4096 games, measured)
            outcome, time = np.empty(n, dtype=int), np.empty(n)
            fused.learner_infos(game.x, game.y, game.heading, game.steps, game.capture_point,
                                code, car, car < game.n_p, float(self.config.dt), pose, point,
                                outcome, time)  # fmt: skip
        else:  # column by column: no strided copy
            pose[:, 0] = point[:, 0] = game.x[:, car]
            pose[:, 1] = point[:, 1] = game.y[:, car]
            pose[:, 2] = game.heading[:, car]
            if car < game.n_p:  # a pursuer's capture: the evader's position, as the single env
                captured = np.flatnonzero(code == CAPTURED)  # few: cheaper than a mask's copy
                point[captured] = game.capture_point[captured]
            outcome, time = code.astype(int), game.steps * float(self.config.dt)
        infos: dict[str, Any] = {"pose": pose, "outcome": outcome, "time": time, "point": point}
        every = np.ones(n, dtype=np.bool_)
        for key in list(infos):
            infos[f"_{key}"] = every.copy()
        return infos

    def _record(self, fresh: np.ndarray) -> None:
        """Extend the trails of the drawn arenas; restart those of the ones just reset."""
        if not self._renderers:
            return
        restarted = set(fresh.tolist())
        for a, renderer in enumerate(self._renderers):
            if a in restarted:
                renderer.reset_arena(_ArenaRow(self.game, a))
            else:
                renderer.record_arena(_ArenaRow(self.game, a))


class PursuerVectorEnv(SingleAgentVectorEnv):
    """``twocars/Pursuer-v0``'s vector entry point: the learner is each game's ``pursuer_0``
    against the paper's evader."""

    def __init__(self, num_envs: int = 1, config: GameConfig | None = None, **kwargs: Any) -> None:
        super().__init__(num_envs, config, learner="pursuer_0", **kwargs)


class EvaderVectorEnv(SingleAgentVectorEnv):
    """``twocars/Evader-v0``'s vector entry point: the learner is each game's ``evader_0``
    against pure-pursuit pursuers."""

    def __init__(self, num_envs: int = 1, config: GameConfig | None = None, **kwargs: Any) -> None:
        super().__init__(num_envs, config, learner="evader_0", **kwargs)
