"""The PettingZoo parallel env: a thin shell mapping the game core to dicts and spaces."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from twocars import rules
from twocars.actions import check_action_keys, steering_value
from twocars.arena import Arena
from twocars.config import GameConfig, check_keywords, make_config
from twocars.observation import (
    PACK,
    as_vector,
    bounds,
    markdown_table,
    rate_bound,
    relative,
    relative_pair,
)
from twocars.outcomes import PLAYING, TIME_OUT
from twocars.realism import Camera, jittered_dt
from twocars.referee import End, Referee
from twocars.rewards import closing_speed, reinforcement_far, step_rewards
from twocars.schema import car_info, state_space, state_vector
from twocars.starts import Start, StartFilter, initial_state, sample_start, validate_start

_F32 = np.float32
_F32D = np.dtype(_F32)  # numpy's dtypes of built-in types are singletons
FINISHED_AGENTS = ("remove", "keep")


class PursuitEvasionEnv(ParallelEnv):
    """Givigi, Schwartz & Lu's game of two cars with a target, for any number of cars.

    ## Description
    Pursuers chase evaders in the camera's rectangle (11, 25)-(223, 202) px. Every car moves
    at a constant speed and steers with delta in [-1, 1] (Eqs 19-20): the pursuer is faster
    (19.8 px/s against 11.235), the evader turns sharper (radius 49.17 px against 100.56).
    An evader is captured when a pursuer's disc touches its own (centres within l = 10 px,
    Eq. 24) and wins when it reaches the target (200, 113). In the classic game of two cars
    (``target=None``) the evader just survives as long as it can (Eq. 25). pymunk moves the
    cars and detects every contact; the space steps once per joint action of dt = 0.09 s.

    ## Agents
    ``pursuer_0 .. pursuer_{P-1}`` then ``evader_0 .. evader_{E-1}``. Each pursuer chases the
    nearest live evader; each evader watches its nearest live pursuer. A captured, arrived or
    departed evader leaves ``agents``; a pursuer stays while an evader remains (unless it
    leaves the arena). With ``finished_agents="keep"`` every car stays in ``agents`` until
    the game ends (for SuperSuit's vector envs and shared-policy trainers): a finished car
    gets a zero observation and zero reward, its actions are ignored, and every car gets
    the same done flag when the game ends (truncated on a time out, else terminated). For an evader that no learner drives, ``twocars.policies.seek_target``
    is the paper's law (``flee`` without a target).

    ## Action Space
    ``Box(-1, 1, (1,), float32)`` per agent: the steering delta, +1 turning left (counter-
    clockwise) at the car's maximum rate. Finite values outside [-1, 1] are clipped. NaN or
    infinite values, strings, booleans, complex numbers, a wrong shape, a missing action, or
    an action for an unknown agent raise ``ValueError`` naming the agent. An action for an
    agent that has finished is checked and ignored (as PettingZoo's ``aec_to_parallel``). ``twocars.wrappers.DiscreteSteering`` gives
    a discrete set of steering values.

    ## Observation Space
    A float32 vector per agent, the car relative to its opponent and the target (paper
    defaults; pick entries by name with ``twocars.observation.index``):

    {observation_table}

    ## Rewards
    Pursuer, each step: the paper's reinforcement r = min[mu_closing(D_dot), mu_near(D)] of
    Eq. 45 in [0, 1] for the evader it chased (``twocars.rewards``), plus the terminal terms
    ``capture_reward`` (+1) for each capture, ``loss_reward`` (-1) for each evader reaching
    the target and ``loss_reward`` if it leaves the arena itself.
    Evader, each step: 0.5 x (its gain in distance from the nearest pursuer) / ((V_p + V_e) dt)
    + 0.5 x (its progress to the target) / (V_e dt) (without a target, the first term alone),
    plus -``capture_reward`` when captured, -``loss_reward`` (+1) at the target,
    ``loss_reward`` (-1) when it leaves the arena, and +``capture_reward`` on time out in the
    classic game.

    ## Starting State
    ``reset(seed=s)`` samples a start meeting the paper's conditions 1 and 2 (the evader
    nearer the target, in front of the pursuer; ``twocars.starts``) and the optional
    ``start_filter`` (condition 3). ``options={"initial_state": {"pursuer_0": (x, y,
    heading_rad), ...}}`` gives an exact start, ``options={"initial_state": "paper_test"}``
    the paper's test start.

    ## Episode End
    Termination (the game is decided for that agent): an evader is captured, reaches the
    target or leaves the arena; a pursuer leaves the arena; the remaining agents when no
    evader (or no pursuer) is left. Truncation: every remaining agent after ``max_cycles``
    steps (time out).

    ## Info
    Every info of every agent, at reset and at every step, has the same keys and types (so
    that TorchRL, Tianshou and Gymnasium's vector envs can stack them):

    | key | type | meaning |
    |---|---|---|
    | ``pose`` | float64 (3,) | x, y (px), heading (rad) |
    | ``outcome`` | int | ``twocars.OUTCOMES[code]``: 0 playing, 1 captured, 2 reached_target, 3 left_arena, 4 time_out, 5 opponents_out |
    | ``time`` | float | game time, s |
    | ``point`` | float64 (2,) | the interception point (the evader's position) for a capture, else the car's own position (never NaN) |

    ## State
    ``state()`` (``state_space``, float32): every car's (x, y, heading, alive) in agent order,
    then the target's (x, y) when the game has one: for centralised critics (MAPPO, MASAC).

    ## Arguments
    ``PursuitEvasionEnv(config=None, *, preset="paper", render_mode=None, max_cycles=None,
    start_filter=None, finished_agents="remove", **overrides)``: any ``GameConfig`` field as
    an override (``n_pursuers=2``, ``target=None``, ...; ``max_cycles`` is one). ``preset="experiment"`` adds the robots'
    camera noise, jittered steps, lost packets, actuator lag and eps_dot filter (each also a
    field of its own, drawn from the generator of ``reset(seed=...)``). ``render_mode``:
    ``"human"`` or ``"rgb_array"`` (pygame-ce, ``pip install twocars[render]``).

    ## Version History
    - v0: initial release.

    ## Example
    >>> import twocars
    >>> env = twocars.parallel_env()
    >>> obs, infos = env.reset(seed=0)
    >>> while env.agents:
    ...     actions = {a: env.action_space(a).sample() for a in env.agents}
    ...     obs, rewards, terminations, truncations, infos = env.step(actions)
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "twocars_pursuit_evasion_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 11,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        config: GameConfig | None = None,
        *,
        preset: str = "paper",
        render_mode: str | None = None,
        max_cycles: int | None = None,
        start_filter: StartFilter | None = None,
        finished_agents: str = "remove",
        **overrides: Any,
    ) -> None:
        check_keywords(overrides)
        if finished_agents not in FINISHED_AGENTS:
            raise ValueError(
                f"finished_agents must be one of {FINISHED_AGENTS}: {finished_agents!r}"
            )
        overrides |= {} if max_cycles is None else {"max_cycles": max_cycles}  # a config field
        if config is None:
            config = make_config(preset, **overrides)
        elif overrides:
            config = config.replace(**overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']}"
            )
        self.config = config
        self.render_mode = render_mode
        self.max_cycles = config.max_cycles
        self.start_filter = start_filter
        self.finished_agents = finished_agents
        self._keep = finished_agents == "keep"
        self.possible_agents = config.agents
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        low, high = bounds(config)
        self.observation_spaces = {a: spaces.Box(low, high, dtype=_F32) for a in config.agents}
        self.action_spaces = {a: spaces.Box(-1.0, 1.0, (1,), _F32) for a in config.agents}
        self.agents: list[str] = []
        self.state_space = state_space(config)
        self._arena = Arena(config)
        self._referee = Referee(config)  # the rules at game ends: tallies, points, keep mode
        self._rng = np.random.default_rng()
        self._n_p = config.n_pursuers
        self._names = self.possible_agents
        self._target = config.target
        self._rate_max = rate_bound(config)
        self._car_radius = config.car_radius
        self._c = closing_speed(config)
        self._far = reinforcement_far(config)
        # whom each car chases or watches (twocars.rules.assign; 1v1: the other car)
        self._opponent = [1, 0] if len(self._names) == 2 else [0] * len(self._names)
        self._geometry = (self._opponent, self._target, self._rate_max, self._car_radius)
        self._steering = [0.0] * len(self._names)
        # camera noise, packet loss and the eps_dot filter (twocars.realism), None if off
        self._camera = Camera(config, self._names) if config.realistic else None
        self._jitter = config.dt_jitter > 0
        self._one_on_one = len(self._names) == 2  # then the pairing never changes
        self._renderer: Any = None

    # ---- spaces -------------------------------------------------------------------------
    def observation_space(self, agent: str) -> spaces.Box:
        return self.observation_spaces[self._check_name(agent)]

    def action_space(self, agent: str) -> spaces.Box:
        return self.action_spaces[self._check_name(agent)]

    def _check_name(self, agent: str) -> str:
        if agent not in self.agent_name_mapping:
            raise ValueError(f"unknown agent {agent!r}; agents are {self.possible_agents}")
        return agent

    # ---- reset --------------------------------------------------------------------------
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        initial = initial_state(options)
        if initial is None:
            start = sample_start(self.config, self._rng, self.start_filter)
        else:
            start = validate_start(self.config, initial)
        self.start: Start = start
        self._arena.reset([start[a] for a in self._names])
        self.agents = list(self._names)
        self._referee.reset()
        if not self._one_on_one:  # 1v1: each car's opponent is the other, for good
            self._assign()
        if self.render_mode is not None:  # start the trails now; draw only when asked
            self._make_renderer().reset(self)
        self._raw = [self._relative(i) for i in range(len(self._names))]
        if self._camera is not None:
            self._camera.reset()
            everyone = list(range(len(self._names)))
            obs = self._camera.observe(
                self._arena, self._opponent, everyone, self._raw, self._rng, fresh=True
            )
        else:
            obs = {a: as_vector(self._raw[i]) for i, a in enumerate(self._names)}
        x, y, heading = self._arena.x, self._arena.y, self._arena.heading
        infos = {a: car_info(x[i], y[i], heading[i], 0.0) for i, a in enumerate(self._names)}
        if self.render_mode == "human":
            self.render()
        return obs, infos

    # ---- step ---------------------------------------------------------------------------
    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One joint action: the physics, then the game's bookkeeping."""
        agents = self.agents
        if not agents:
            raise RuntimeError("step() on a finished game: call reset() first")
        arena, names = self._arena, self._names
        if len(actions) != len(arena.live):
            check_action_keys(actions, self.possible_agents, arena.live)
        playing = arena.live[:]
        steering = self._steering
        for i in playing:
            a = actions.get(names[i])
            if (
                type(a) is np.ndarray
                and (a.dtype is _F32D or a.dtype.kind == "f")
                and a.shape == (1,)
            ):
                v = a.item()
                steering[i] = v if -1.0 <= v <= 1.0 else steering_value(names[i], v)
            else:
                if names[i] not in actions:
                    check_action_keys(
                        actions, self.possible_agents, arena.live
                    )  # raises, naming the agents
                steering[i] = steering_value(names[i], a)
        dt = jittered_dt(self.config, self._rng) if self._jitter else None  # Fig. 8
        contacts = arena.step(steering, dt)  # the physics: one space.step(dt)

        before = self._raw
        raw = before[:]  # observations relative to the same opponents as before the step
        x, y, heading, speed, turn = arena.x, arena.y, arena.heading, arena.v, arena.turn
        opponent, target, rate_max, r = self._geometry
        if self._one_on_one and len(playing) == 2:  # the two cars see each other
            raw[0], raw[1] = relative_pair(
                x[0], y[0], heading[0], speed[0], turn[0], x[1], y[1], heading[1], speed[1],
                turn[1], target, rate_max, r,
            )  # fmt: skip
        else:
            for i in playing:  # _relative(i), inlined: the hot path
                j = opponent[i]
                raw[i] = relative(
                    x[i], y[i], heading[i], speed[i], turn[i], x[j], y[j], heading[j], speed[j],
                    target, rate_max, r,
                )  # fmt: skip
        self._raw = raw
        rewards = step_rewards(
            self.config, names, playing, before, raw, dt or self.config.dt, self._c, self._far
        )
        ended: dict[int, End] = {}
        if contacts is not None or arena.steps >= self.max_cycles:
            ended, stopped = self._referee.judge(arena, contacts, playing, rewards, self.max_cycles)
            for i in stopped:  # a car put out by a contact stops turning: its last view
                raw[i] = self._relative(i)
        t, infos = arena.time, {}
        for i in playing:  # schema.car_info (and below, as_vector) inlined: the hot path
            pose = np.array((x[i], y[i], heading[i]))
            infos[names[i]] = {"pose": pose, "outcome": PLAYING, "time": t, "point": pose[:2]}
        if ended:
            terminations, truncations = self._finish(playing, ended, infos)
        else:
            terminations = dict.fromkeys(agents, False)
            truncations = terminations.copy()
        if not self._one_on_one and arena.live and self._assign():
            for i in arena.live:  # some opponents changed: observe the new ones
                raw[i] = self._relative(i)
        if self._camera is not None:
            obs = self._camera.observe(arena, self._opponent, playing, raw, self._rng)
        else:
            obs = {names[i]: np.frombuffer(bytearray(PACK(*raw[i])), _F32) for i in playing}
        if self._keep:
            over = not arena.live
            self._referee.keep(over, ended, obs, rewards, terminations, truncations, infos)
            self.agents = [] if over else list(names)
        if self.render_mode is not None:
            self._record_and_show()
        return obs, rewards, terminations, truncations, infos

    def _record_and_show(self) -> None:
        if self._renderer is not None:
            self._renderer.record(self)
        if self.render_mode == "human":
            self.render()

    def _finish(
        self, playing: list[int], ended: dict[int, End], infos: dict[str, dict[str, Any]]
    ) -> tuple[dict[str, bool], dict[str, bool]]:
        """Terminations, truncations and final infos; the finished agents leave the game."""
        arena, names = self._arena, self._names
        terminations, truncations = {}, {}
        for i in playing:
            end = ended.get(i)
            name = names[i]
            terminations[name] = end is not None and end[0] != TIME_OUT
            truncations[name] = end is not None and end[0] == TIME_OUT
            if end is not None:
                info = infos[name]
                info["outcome"], info["point"] = end[0], np.array(end[1])
                arena.remove(i)
        self.agents = [names[i] for i in arena.live]
        return terminations, truncations

    # ---- geometry -----------------------------------------------------------------------
    def _assign(self) -> bool:
        """Each car's opponent (``twocars.rules.assign``). True if any changed."""
        a, opponent = self._arena, np.array([self._opponent])
        alive = np.zeros((1, len(self._names)), dtype=bool)
        alive[0, a.live] = True
        rules.assign(np.array([a.x]), np.array([a.y]), alive, self._n_p, opponent)
        new = opponent[0].tolist()
        changed = new != self._opponent
        self._opponent[:] = new
        return changed

    def _relative(self, i: int) -> tuple[float, ...]:
        """Car i's observation entries (``twocars.observation.NAMES``) as floats."""
        a, j = self._arena, self._opponent[i]
        x, y, heading, speed = a.x, a.y, a.heading, a.v
        return relative(
            x[i], y[i], heading[i], speed[i], a.turn[i], x[j], y[j], heading[j], speed[j],
            self._target, self._rate_max, self._car_radius,
        )  # fmt: skip

    def state(self) -> np.ndarray:
        """The whole game (``state_space``): every car's (x, y, heading, alive) in agent order,
        then the target's (x, y) when the game has one; float32 (``twocars.schema``)."""
        return state_vector(self._arena, self._target)

    # ---- rendering ----------------------------------------------------------------------
    def render(self, *_: Any, **__: Any) -> np.ndarray | None:
        """The frame of ``render_mode`` (positional arguments, as RLlib passes, are ignored)."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._make_renderer().reset(self)
        return self._renderer.draw(self)

    def _make_renderer(self) -> Any:
        if self._renderer is None:
            from twocars.render import Renderer  # pygame only when rendering

            assert self.render_mode is not None, "a renderer is made only to render"
            self._renderer = Renderer(self.config, self.render_mode, self.metadata["render_fps"])
        return self._renderer

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state


PursuitEvasionEnv.__doc__ = (PursuitEvasionEnv.__doc__ or "").replace(
    "{observation_table}", markdown_table().replace("\n", "\n    ")
)  # the observation's one table (``twocars.observation.TABLE``), with the paper's bounds
