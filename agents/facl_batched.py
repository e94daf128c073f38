"""A batched fuzzy actor-critic: many games feeding each update (an extension of Algorithm 1).

The paper's learner (``agents.facl``) updates its tables after every step of one game.
``BatchedFACL`` plays ``arenas`` games at once on batched arenas (``twocars.batch``) and,
each step, applies one update built from the transitions of every car it drives in every
live game. With x_g the inputs of game g, phi_gl its normalised firing strengths, Delta_g
its temporal-difference error (Eq. 14) and n_g its exploration noise::

    zeta_l += alpha * sum_g Delta_g phi_gl / max(1, sum_g phi_gl)                (Eqs 15-16)
    chi_l  += beta  * sum_g Delta_g (n_g / sigma) phi_gl / max(1, sum_g phi_gl)  (Eqs 17-18)

With one game firing rule l this is the paper's update (phi <= 1). When many do, it is the
firing-weighted mean of their errors: never a longer step than one game's full one (a plain
sum would take steps up to ``arenas`` times too long on the rules every game visits). The
plain mean of the online updates (dividing by the number of games firing the rule) learns
slower: 0.925 capture rate against 0.98 for this one at 16 arenas and 1100 games.
The default, 64 arenas, trains about 2.5x faster than the online loop (about 0.9 s for
1100 games) at a capture rate within a few points of ``facl_improved``'s (0.94 against
0.97 on ``paper_1v1``, 3 seeds); 16 arenas gave 0.945 in 2.5 s, 128 gave 0.92 in 0.5 s. Everything else is the parent's: inputs, sets, rates, sigma, Eq. 45,
the schedule (critic-only games first, counted in finished games) and the saved tables,
so a trained ``BatchedFACL`` acts exactly as the online agent with the same tables.
The other cars follow scripted policies (their array versions when they have them);
training against another learning agent is the online loop's (``agents.training``).
Registered as ``facl_batched`` (the inputs of ``facl_improved``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from agents.base import Agent
from agents.facl import ImprovedFACL
from agents.registry import register
from agents.tracks import Converged
from agents.training import Checkpoints, TrainingReport, batched_plan
from twocars.config import GameConfig
from twocars.policies import Policy
from twocars.starts import Start


@register("facl_batched")
class BatchedFACL(ImprovedFACL):
    """``facl_improved`` trained on ``arenas`` games at once (see the module docstring)."""

    name = "facl_batched"
    training = "own"  # its batched loop (``train``); it still has the online ``learn``
    converged = Converged(
        env_steps=400_000,
        hyperparameters={"beta": 0.003, "sigma": 0.1, "spans": [[-1.0, 1.0], [-0.1, 0.1]]},
        measured="paper_1v1, 200 held-out starts, seeds 0/1/2: capture 0.99/0.985/0.985 "
        "at 400k env-steps, time ratio 1.009-1.011, 5-8 s of training (2 busy cores)",
    )
    """The converged track: 400k env-steps (about 6,300 games) on 64 arenas, with the
    line-of-sight rate's sets spanning +-0.1 rad/s (not +-0.2: proportional navigation's
    command saturates from about 0.07 rad/s on, so the narrower sets put three of the five
    inside the range that steers), a smaller actor rate (beta 0.003, not 0.01) and less
    exploration noise (sigma 0.1, not 0.2). Measured on paper_1v1's 200 evaluation starts
    (seeds 0 / 1 / 2; 2 cores shared with other work): the defaults swing between 0.86 and
    0.91 from 100k env-steps on; beta 0.003 and sigma 0.1 reach 0.98 / 0.96 at 1.2M; with
    the narrower span 0.99 / 0.985 / 0.985 at 400k, after which the actor drifts (0.99 /
    0.99 / 0.95 at 800k, seed 2 0.94 at 1.2M). The narrower span alone, at the default
    rates, falls to 0.70 / 0.71 by 1.2M."""

    def __init__(
        self,
        config: GameConfig,
        role: str = "pursuer",
        seed: int | None = None,
        arenas: int = 64,
        **params: Any,
    ) -> None:
        super().__init__(config, role, seed, **params)
        if isinstance(arenas, bool) or not isinstance(arenas, int | np.integer) or arenas < 1:
            raise ValueError(f"arenas must be an integer >= 1, got {arenas!r}")
        self.arenas = int(arenas)

    @classmethod
    def unsupported(cls, config: GameConfig, role: str) -> str | None:
        if config.realistic:
            return "batched arenas play the ideal game (no realism options)"
        return None

    def hyperparameters(self) -> dict[str, Any]:
        return {**super().hyperparameters(), "arenas": self.arenas}

    def train(
        self,
        games: int,
        opponents: Mapping[str, Policy],
        starts: Sequence[Start] = (),
        seed: int = 0,
        progress: bool = False,
        *,
        env_steps: int | None = None,
        evaluate: Callable[[Agent], dict[str, Any]] | None = None,
        evaluate_every: int = 0,
    ) -> TrainingReport:
        """Play ``games`` games from ``starts`` (then from the sampler seeded with ``seed``),
        ``arenas`` at a time, driving every car of the agent's role, learning every step;
        with ``env_steps``, until that many env-steps are played (the games then in play
        stop there). ``evaluate`` every ``evaluate_every`` env-steps: the learning curve
        (``Agent.train``)."""
        from twocars.batch import BatchGame
        from twocars.outcomes import OUTCOMES
        from twocars.policies import steer_many

        cfg, p = self.config, self.params
        report = TrainingReport()
        mine, others, laws, games, next_starts = batched_plan(
            cfg, self.role, opponents, games, env_steps, starts, seed, self.arenas, report
        )
        if games == 0:
            return report

        n = min(self.arenas, games)
        game = BatchGame(cfg, n)
        game.reset(next_starts(0, n))
        given = n
        playing = np.ones(n, dtype=bool)  # arenas holding a game (not idle at the end)
        obs = game.observe()
        total = games if env_steps is None else env_steps
        bar = tqdm(total=total, desc=f"training {self.name}", disable=not progress, leave=False)
        clock = Checkpoints(self, report, evaluate, evaluate_every)
        while report.games < games and (env_steps is None or report.env_steps < env_steps):
            live = game.alive[:, mine]  # (n, mine) cars driven, still playing
            rows = obs[:, mine][live]  # (m, SIZE)
            rules, phi = self.rules_batch(rows)
            u = (phi * np.asarray(self.chi)[rules]).sum(axis=1)  # Eq. 8
            noise = p.sigma * self._rng.standard_normal(len(rows))
            steering = np.zeros(game.x.shape)
            own = np.zeros(live.shape)
            own[live] = np.clip(u + noise, -1.0, 1.0)
            steering[:, mine] = own
            if others:
                steering[:, others] = steer_many(laws, obs[:, others], game.alive[:, others])
            next_obs, rewards, terminated, _, outcome = game.step(steering)
            played = int(live.any(axis=1).sum())
            report.env_steps += played
            after = next_obs[:, mine][live]
            eq45 = p.reward == "eq45"  # Eqs 42-45 from the observed distances
            r = self._eq45.batch(rows, after) if eq45 else rewards[:, mine][live]
            self.update(rows, noise, r, after, terminated[:, mine][live], (rules, phi))
            for code in outcome[:, mine][live & (outcome[:, mine] > 0)].tolist():
                report.outcomes[OUTCOMES[code]] = report.outcomes.get(OUTCOMES[code], 0) + 1
            done = np.flatnonzero(game.over() & playing)
            for _ in done.tolist():  # a finished game: count it (the schedule's clock)
                report.games += 1
                self.end_game()
            bar.update(len(done) if env_steps is None else played)
            fresh = done[: max(0, games - given)]
            playing[done[len(fresh) :]] = False  # no start left for these
            if len(fresh):
                game.reset(next_starts(given, len(fresh)), mask=np.isin(np.arange(n), fresh))
                given += len(fresh)
            obs = next_obs
            if len(fresh):
                obs[fresh] = game.observe(fresh)
            clock.check()
        bar.close()
        report.wall_time_s = clock.elapsed()
        return report

    def update(
        self,
        obs: np.ndarray,
        noise: np.ndarray,
        reward: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        fired: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """One update from k transitions (rows of the arrays): the observations, the
        exploration noise n of each action (u' - u), r(k+1), the next observations and
        whether each game ended (V(k+1) = 0 then if ``terminal="zero"``). ``fired``: ``rules_batch(obs)`` when the
        caller has it (from acting)."""
        p = self.params
        chi, zeta = np.asarray(self.chi), np.asarray(self.zeta)
        rules, phi = self.rules_batch(obs) if fired is None else fired
        next_rules, next_phi = self.rules_batch(next_obs)
        ends = terminated & (self.params.terminal == "zero")  # Eq. 14; see FACLParams.terminal
        v_next = np.where(ends, 0.0, (next_phi * zeta[next_rules]).sum(axis=1))
        delta = reward + p.gamma * v_next - (phi * zeta[rules]).sum(axis=1)  # Eq. 14
        flat = rules.ravel()
        weight = np.maximum(np.bincount(flat, phi.ravel(), len(zeta)), 1.0)
        zeta += p.alpha * np.bincount(flat, (delta[:, None] * phi).ravel(), len(zeta)) / weight
        if self.actor_learning:  # Eqs 17-18
            grad = (delta * noise / p.sigma)[:, None] * phi
            chi += p.beta * np.bincount(flat, grad.ravel(), len(chi)) / weight
        self.chi, self.zeta = chi.tolist(), zeta.tolist()
