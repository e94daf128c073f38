"""Classical guidance laws as agents: pure pursuit, proportional navigation with a pursuit
term, and the scripted evaders (the paper's target-seeking law, the classic game's fleeing
one, a swerving evader)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.base import PolicyAgent
from agents.registry import register
from twocars.config import GameConfig
from twocars.evasion import evade
from twocars.observation import index
from twocars.policies import flee, pure_pursuit, seek_target, turn_toward

_EPS, _XR, _YR, _PSI, _D, _X, _Y, _H = (
    int(i) for i in index("eps", "x_rel", "y_rel", "psi", "distance", "x", "y", "heading")
)


@register("pure_pursuit")
class PurePursuit(PolicyAgent):
    """Turns toward the evader's line of sight at the maximum rate, without overshoot."""

    name = "pure_pursuit"
    batched = True
    benchmark_roles = ("pursuer",)

    def make_policy(self, config: GameConfig) -> Any:
        return pure_pursuit(config)


@register("pn")
class ProportionalNavigation(PolicyAgent):
    """Proportional navigation with a pursuit term: commanded turn rate
    ``N * lambda_dot - K * eps`` (lambda_dot: the line of sight's rate from the observed
    relative position and the known speeds; eps: the heading error), clipped to the car."""

    name = "pn"
    batched = True
    benchmark_roles = ("pursuer",)

    def __init__(
        self, config: GameConfig, role: str = "pursuer", gain: float = 3.0, pursuit: float = 0.3
    ):
        for key, value in (("gain", gain), ("pursuit", pursuit)):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(f"{key} must be a number, got {value!r}")
        self.gain, self.pursuit = float(gain), float(pursuit)
        super().__init__(config, role)

    def hyperparameters(self) -> dict[str, Any]:
        return {"gain": self.gain, "pursuit": self.pursuit}

    def make_policy(self, config: GameConfig) -> Any:
        return self._steer

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """The law for many observations at once (rows): the same formula on arrays."""
        cfg = self.config
        xr, yr, psi = (obs[:, k].astype(np.float64) for k in (_XR, _YR, _PSI))
        vo = cfg.evader_speed if self.role == "pursuer" else cfg.pursuer_speed
        vs = cfg.pursuer_speed if self.role == "pursuer" else cfg.evader_speed
        dvx, dvy = vo * np.sin(psi), vo * np.cos(psi) - vs
        los_rate = -(xr * dvy - yr * dvx) / np.maximum(xr * xr + yr * yr, 1e-9)
        rate = cfg.pursuer_turn_rate if self.role == "pursuer" else cfg.evader_turn_rate
        command = self.gain * los_rate - self.pursuit * obs[:, _EPS].astype(np.float64)
        return np.clip(command / rate, -1.0, 1.0)

    def _steer(self, obs: np.ndarray) -> float:
        cfg = self.config
        xr, yr, psi = float(obs[_XR]), float(obs[_YR]), float(obs[_PSI])
        vo = cfg.evader_speed if self.role == "pursuer" else cfg.pursuer_speed
        vs = cfg.pursuer_speed if self.role == "pursuer" else cfg.evader_speed
        dvx, dvy = vo * math.sin(psi), vo * math.cos(psi) - vs  # Eqs 21-22 without the turn
        d2 = max(xr * xr + yr * yr, 1e-9)
        los_rate = -(xr * dvy - yr * dvx) / d2  # world line-of-sight rate (x' is to the left)
        rate = cfg.pursuer_turn_rate if self.role == "pursuer" else cfg.evader_turn_rate
        command = self.gain * los_rate - self.pursuit * float(obs[_EPS])
        return max(-1.0, min(1.0, command / rate))


@register("seek_target")
class SeekTarget(PolicyAgent):
    """The paper's evader: heads for the target, disregarding the pursuer."""

    name = "seek_target"
    batched = True

    def __init__(self, config: GameConfig, role: str = "evader") -> None:
        super().__init__(config, role)

    def make_policy(self, config: GameConfig) -> Any:
        return seek_target(config)


@register("flee")
class Flee(PolicyAgent):
    """The classic game's evader: turns to head straight away from its nearest pursuer."""

    name = "flee"
    batched = True

    def __init__(self, config: GameConfig, role: str = "evader") -> None:
        super().__init__(config, role)

    def make_policy(self, config: GameConfig) -> Any:
        return flee(config)


@register("evade")
class WallAwareEvader(PolicyAgent):
    """The classic game's strong evader (``twocars.evasion.Evade``): flees along the line of
    sight, swerves into the pursuer's turning circle when it is within ``trigger`` x that
    circle's radius, and never leaves the arena on its own (from a viable start,
    ``twocars.evasion.room_to_stay``)."""

    name = "evade"
    batched = True  # Evade.batch: the law's numbers row by row, compiled (twocars.fused.evasion)

    def __init__(self, config: GameConfig, role: str = "evader", trigger: float = 0.75) -> None:
        self.trigger = float(trigger)
        super().__init__(config, role)

    def hyperparameters(self) -> dict[str, Any]:
        return {"trigger": self.trigger}

    def make_policy(self, config: GameConfig) -> Any:
        return evade(config, self.trigger)


@register("swerve")
class SwervingEvader(PolicyAgent):
    """Seeks the target, but when its nearest pursuer is within ``trigger`` x the pursuer's
    turn radius, turns at full rate toward the centre of the pursuer's turning circle on the
    side it is on: a point inside that circle cannot be reached without a detour."""

    name = "swerve"

    def __init__(self, config: GameConfig, role: str = "evader", trigger: float = 0.5) -> None:
        self.trigger = float(trigger)
        super().__init__(config, role)

    def hyperparameters(self) -> dict[str, Any]:
        return {"trigger": self.trigger}

    def make_policy(self, config: GameConfig) -> Any:
        self._seek = seek_target(config) if config.target is not None else None
        return self._steer

    def _steer(self, obs: np.ndarray) -> float:
        cfg = self.config
        r_p = cfg.pursuer_turn_radius
        if float(obs[_D]) > self.trigger * r_p and self._seek is not None:
            return self._seek(obs)
        x, y, th = float(obs[_X]), float(obs[_Y]), float(obs[_H])
        c, s = math.cos(th), math.sin(th)
        xr, yr = float(obs[_XR]), float(obs[_YR])
        px, py = x + c * yr - s * xr, y + s * yr + c * xr
        pth = th + float(obs[_PSI])
        lx, ly = -math.sin(pth), math.cos(pth)  # the pursuer's left
        side = 1.0 if (x - px) * lx + (y - py) * ly >= 0 else -1.0
        cx, cy = px + side * r_p * lx, py + side * r_p * ly
        error = (th - math.atan2(cy - y, cx - x) + math.pi) % (2 * math.pi) - math.pi
        return turn_toward(error, cfg.evader_turn_rate, cfg.dt)
