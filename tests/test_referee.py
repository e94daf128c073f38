"""The single env's referee: the rules' verdicts, kept per pattern of events."""

import pickle

import numpy as np

from twocars.arena import Arena, Contacts
from twocars.config import make_config
from twocars.outcomes import CAPTURED, LEFT, OPPONENTS_OUT, REACHED
from twocars.referee import Referee


class _Game:
    """A 1v2 game's arena and referee."""

    def __init__(self) -> None:
        self.config = make_config("paper", n_evaders=2)
        self.arena = Arena(self.config)
        self.arena.reset([(50.0, 50.0, 0.0), (120.0, 90.0, 0.0), (150.0, 60.0, 1.0)])
        self.referee = Referee(self.config)


def _last_evader_out(referee, arena, captures: int) -> dict:
    """Evader 2 of a 1v2 game leaves the arena after evader 1 was captured (or not)."""
    referee.reset()
    referee.captures = captures
    contacts = Contacts(outside=[2])
    rewards = {"pursuer_0": 0.25, "evader_1": 0.5}
    ended, stopped = referee.judge(arena, contacts, [0, 2], rewards, max_cycles=10**6)
    return {"ended": ended, "stopped": stopped, "rewards": rewards}


def test_a_verdict_depends_on_the_tallies_of_the_game():
    game = _Game()
    referee, arena = game.referee, game.arena
    for _ in range(2):  # the second time from the referee's memory: the same verdicts
        before = _last_evader_out(referee, arena, captures=1)
        fresh = _last_evader_out(referee, arena, captures=0)
        assert before["ended"][0][0] == CAPTURED  # the game was decided by the capture
        assert fresh["ended"][0][0] == OPPONENTS_OUT
        assert before["ended"][2][0] == fresh["ended"][2][0] == LEFT
        assert before["stopped"] == fresh["stopped"] == (2,)
        assert fresh["rewards"] == {"pursuer_0": 0.25, "evader_1": 0.5 + game.config.loss_reward}


def test_the_terminal_rewards_of_a_capture_and_an_arrival_in_one_step():
    game = _Game()
    referee = game.referee
    rewards = {"pursuer_0": 0.25, "evader_0": 0.0, "evader_1": 0.0}
    contacts = Contacts(pairs=[(1, 0)], on_target=[2])
    ended, _ = referee.judge(game.arena, contacts, [0, 1, 2], rewards, max_cycles=10**6)
    cfg = game.config
    assert rewards["evader_0"] == -cfg.capture_reward
    assert rewards["evader_1"] == -cfg.loss_reward
    assert np.isclose(rewards["pursuer_0"], 0.25 + cfg.capture_reward + cfg.loss_reward)
    assert ended[0][0] == REACHED and ended[1][0] == CAPTURED and ended[2][0] == REACHED
    assert (referee.captures, referee.reached) == (1, 1)


def test_a_pickled_referee_judges_alike():
    game = _Game()
    copy = pickle.loads(pickle.dumps(game.referee))
    assert isinstance(copy, Referee)
    a = _last_evader_out(game.referee, game.arena, captures=1)
    b = _last_evader_out(copy, game.arena, captures=1)
    assert a == b
