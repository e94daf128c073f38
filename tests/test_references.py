"""Every scenario's reference: the N-player assignment (hand-made cases, and against brute
force), the winnable starts, the optimal agent playing it, the wall-aware evader of the
classic game, and each reference agent capturing all of its scenario's starts."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pytest

import twocars
from agents.base import Agent
from agents.loop import play_game
from agents.registry import make_agent
from baselines.assignment import best_assignment, last_capture
from baselines.optimal import capturable
from baselines.team import solve_team, winnable
from benchmarks.evaluate import evaluation_starts, game_time, play_games, summarise, time_ratios
from benchmarks.runner import RunSpec, draw_start_set, execute
from benchmarks.scenarios import BUILTIN, Scenario, get_scenario, optimal_time
from twocars.config import make_config
from twocars.evasion import evade, room, room_to_stay
from twocars.starts import PAPER_TEST_START, meets_conditions

INF = math.inf


# ---- the assignment ---------------------------------------------------------------------
@pytest.mark.parametrize(
    ("times", "pairs"),
    [
        # the least total (1 + 6) would end at 6; the bottleneck ends at 4
        ([[1, 4], [4, 6]], [(0, 1), (1, 0)]),
        # both end at 3: the least total (3 + 1) breaks the tie
        ([[3, 3], [1, 3]], [(0, 1), (1, 0)]),
        # two captures (50 and 2) before one early one (1)
        ([[1, 50], [2, INF]], [(0, 1), (1, 0)]),
        # three pursuers, two evaders: the spare (pursuer 1) is left out
        ([[2, 9], [8, 8], [9, 3]], [(0, 0), (2, 1)]),
        # fewer pursuers than evaders: one pursuer, one evader, the earliest
        ([[4, 2, 7]], [(0, 1)]),
        # nothing capturable
        ([[INF], [INF]], []),
    ],
)
def test_the_assignment_picks_the_best_pairing_of_hand_made_cases(times, pairs):
    assert best_assignment(np.array(times, dtype=float)) == pairs


def test_the_assignment_is_the_brute_force_best_on_random_matrices():
    def key(times, pairs):  # captures first, then the last capture, then the total
        got = [times[i, j] for i, j in pairs if np.isfinite(times[i, j])]
        return (-len(got), max(got, default=0.0), sum(got))

    rng = np.random.default_rng(0)
    for _ in range(300):
        n_p, n_e = (int(n) for n in rng.integers(1, 5, size=2))
        times = rng.integers(1, 8, size=(n_p, n_e)).astype(float)  # whole steps: ties
        times[rng.random((n_p, n_e)) < 0.3] = INF
        k = min(n_p, n_e)
        every = [
            list(zip(rows, cols, strict=True))
            for rows in itertools.combinations(range(n_p), k)
            for cols in itertools.permutations(range(n_e), k)
        ]
        assert key(times, best_assignment(times)) == min(key(times, p) for p in every)


def test_the_games_time_is_the_last_capture_and_inf_when_an_evader_is_left():
    times = np.array([[2.0, 9.0], [8.0, 8.0], [9.0, 3.0]])
    assert last_capture(times, [(0, 0), (2, 1)]) == 3.0
    assert last_capture(times, [(0, 0)]) == INF
    with pytest.raises(ValueError, match="NaN"):
        best_assignment(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="matrix"):
        best_assignment(np.array([1.0, 2.0]))


# ---- winnable starts ----------------------------------------------------------------------
TWO_ON_TWO = {  # each evader interceptable, but only by pursuer_0: not both captured
    "pursuer_0": (89.83008190558319, 126.86698636873346, 0.25681462759244766),
    "pursuer_1": (27.005038588464835, 39.893972615696946, -0.3812394299147117),
    "evader_0": (189.52853935022063, 46.20865925026004, 2.0708701762864274),
    "evader_1": (123.93752281746333, 173.59008947563265, -0.9023456079784613),
}


def test_winnable_accepts_and_rejects_known_starts():
    two = make_config(n_pursuers=2)
    helped = {**PAPER_TEST_START, "pursuer_1": (30.0, 190.0, 0.0)}  # the paper's, and a spare
    assert winnable(two, helped)  # (the paper's test start is nearer a wall than the sampler's)
    late = {"pursuer_0": (30.0, 40.0, 0.0), "pursuer_1": (30.0, 180.0, 0.0),
            "evader_0": (170.0, 113.0, 0.0)}  # fmt: skip
    assert meets_conditions(two, late) and not winnable(two, late)  # it is at the target first
    both = make_config(n_pursuers=2, n_evaders=2)
    team = solve_team(both, TWO_ON_TWO)
    assert np.isfinite(team.times()).any(axis=0).all()  # every evader interceptable by some
    assert not team.won and not winnable(both, TWO_ON_TWO)  # but not both, not even in turn


ONE_TAKES_BOTH = {  # a 3v2 evaluation start: pursuer_2 reaches both evaders soonest
    "pursuer_0": (50.742920943169366, 142.6092444728924, -0.6551560335003792),
    "pursuer_1": (124.59547389214902, 132.89596232832113, -2.5784516692048762),
    "pursuer_2": (85.23890302303218, 69.25602305646495, -0.10098262693917892),
    "evader_0": (136.52398948357796, 82.98295187930242, -1.5071105489022227),
    "evader_1": (162.036575589996, 50.10316556875327, 2.307788750571264),
}


def test_a_pursuer_takes_two_evaders_in_turn_when_that_ends_the_game_sooner():
    cfg = make_config(n_pursuers=3, n_evaders=2)
    team = solve_team(cfg, ONE_TAKES_BOTH)
    times = team.times()
    one_each = last_capture(times, best_assignment(times))
    route = team.routes[2]
    assert route is not None and route.evaders == (0, 1)
    assert team.time == route.times[1] < one_each - 2.0  # 2.34 s against 4.41 s
    assert route.times[0] == times[2, 0]  # the first leg: its earliest capture of evader_0
    agent = make_agent("optimal", cfg)
    drivers = {c: agent if c.startswith("pursuer") else make_agent("seek_target", cfg)
               for c in cfg.agents}  # fmt: skip
    game = play_game(twocars.parallel_env(config=cfg), drivers, ONE_TAKES_BOTH)
    assert game_time(game) == pytest.approx(team.time)  # played as planned
    assert game["outcomes"]["evader_0"]["time"] == pytest.approx(route.times[0])


def test_winnable_is_condition_3_in_1v1():
    cfg = make_config()
    starts = evaluation_starts(cfg, 40, seed=3)
    assert [winnable(cfg, s) for s in starts] == [capturable(cfg, s) for s in starts]


def test_the_start_set_counts_the_candidates_its_filter_judged(tmp_path):
    drawn = draw_start_set("pursuit_2v1", "eval", 4, 6, str(tmp_path))
    assert len(drawn.starts) == 6 and drawn.tried > 6  # the filter rejects some
    cfg = get_scenario("pursuit_2v1").config()
    assert drawn.reference == [optimal_time(cfg, s) for s in drawn.starts]
    again = draw_start_set("pursuit_2v1", "eval", 4, 6, str(tmp_path))  # from the cache
    assert again == drawn
    train = draw_start_set("pursuit_2v1", "train", 4, 3)
    assert train.reference is None and train.tried >= 3  # no reference for training sets
    classic = draw_start_set("classic_1v1", "eval", 4, 3)
    assert classic.reference is None and classic.tried >= 3


# ---- the optimal agent in N-player games --------------------------------------------------
@pytest.mark.parametrize(("n_p", "n_e"), [(2, 1), (3, 2)])
def test_the_optimal_agent_plays_the_team_plan_capturing_by_its_time(n_p, n_e):
    cfg = make_config(n_pursuers=n_p, n_evaders=n_e)
    starts = evaluation_starts(cfg, 10, seed=11, accept=winnable)
    agent = make_agent("optimal", cfg)
    evaders = [f"evader_{j}" for j in range(n_e)]
    policies = {**dict.fromkeys(cfg.agents[:n_p], agent), **{e: make_agent("seek_target", cfg)
                for e in evaders}}  # fmt: skip
    games = play_games(cfg, policies, starts)
    assert summarise(games, evaders)["capture_rate"] == 1.0
    played = [game_time(g) for g in games]
    planned = [solve_team(cfg, s).time for s in starts]
    assert all(p <= q + 1e-9 for p, q in zip(played, planned, strict=True))  # on time or sooner
    assert played == [optimal_time(cfg, s) for s in starts]  # the scenarios' reference


def test_the_n_player_optimal_agent_needs_the_games_state():
    cfg = make_config(n_pursuers=2)
    agent = make_agent("optimal", cfg)
    obs, _ = twocars.parallel_env(config=cfg).reset(seed=0)
    with pytest.raises(ValueError, match=r"env\.state\(\)"):
        agent.act(obs["pursuer_0"])
    env = twocars.parallel_env(config=cfg)
    seen = []

    class Watcher(Agent):
        name = "state_watcher_test"
        sees_state = True

        def act(self, obs, explore=False):
            return 0.0

        def see_state(self, state):
            seen.append(state)

    record = play_game(env, {"pursuer_0": Watcher(cfg), "pursuer_1": agent,
                             "evader_0": make_agent("seek_target", cfg)}, PAPER_TEST_START | {
                                 "pursuer_1": (30.0, 190.0, 0.0)})  # fmt: skip
    assert len(seen) == record["steps"] + 1  # after the reset and after every step
    assert np.array_equal(seen[0][:3], np.float32(PAPER_TEST_START["pursuer_0"]))


def test_a_state_planner_cannot_declare_itself_batched():
    with pytest.raises(TypeError, match="sees_state and batched"):

        class Both(Agent):
            name = "both_test"
            sees_state = batched = True

            def batch(self, obs):
                return obs[:, 0]

            def see_state(self, state):
                pass

    with pytest.raises(TypeError, match="see_state"):

        class Blind(Agent):
            name = "blind_test"
            sees_state = True


def test_game_time_is_the_last_capture_of_a_won_game():
    def end(outcome, time):
        return {"outcome": outcome, "time": time, "point": (0.0, 0.0)}

    won = {"outcomes": {"evader_0": end("captured", 3.0), "evader_1": end("captured", 5.0),
                        "pursuer_0": end("captured", 5.0)}, "steps": 56}  # fmt: skip
    lost = {"outcomes": {"evader_0": end("captured", 3.0), "evader_1": end("reached_target", 4.0)},
            "steps": 45}  # fmt: skip
    assert game_time(won) == 5.0 and game_time(lost) == INF
    assert time_ratios([won, lost], [4.0, 2.0]) == [1.25]


# ---- every scenario's reference -----------------------------------------------------------
WITH_REFERENCE = [s for s in BUILTIN if s.reference is not None]


def test_every_scenario_says_what_its_reference_is():
    assert {"paper_1v1", "pursuit_2v1", "pursuit_3v2"} <= {s.name for s in WITH_REFERENCE}
    for s in BUILTIN:
        assert s.reference_note, s.name
        assert (s.reference is None) == s.reference_note.startswith("none"), s.name
    for name in ("learning_evader", "ppo_self_play"):  # the solver predicts another evader
        assert get_scenario(name).reference is None
    with pytest.raises(ValueError, match="reference_agent"):
        Scenario("bad", "bad", reference="benchmarks.scenarios:optimal_time")


@pytest.mark.parametrize("scenario", WITH_REFERENCE, ids=lambda s: s.name)
def test_the_reference_agent_captures_every_start_of_its_scenario(scenario):
    cfg = scenario.config()
    starts = evaluation_starts(cfg, 24, seed=77, accept=scenario.filter())
    agent = make_agent(scenario.reference_agent, cfg, role=scenario.role)
    policies = {**scenario.fixed_opponents(cfg, 0), **dict.fromkeys(scenario.cars(cfg), agent)}
    games = play_games(cfg, policies, starts)
    evaders = scenario.cars(cfg, "evader")
    assert summarise(games, evaders)["capture_rate"] == 1.0
    ratios = time_ratios(games, scenario.reference_times(starts))
    assert len(ratios) == len(starts) and max(abs(r - 1.0) for r in ratios) < 1e-9


def test_a_record_names_its_scenarios_reference_and_starts():
    record = execute(RunSpec("pn", "pursuit_3v2", 0, 0, 4))
    assert record["status"] == "ok", record.get("error")
    assert record["reference"] == {
        "solver": "benchmarks.scenarios:optimal_time",
        "agent": "optimal",
        "note": get_scenario("pursuit_3v2").reference_note,
    }
    starts = record["starts"]
    assert starts["filter"] == "baselines.team:winnable" and starts["kept"] == 4
    assert starts["tried"] > 4
    assert record["metrics"]["mean_time_ratio"] >= 1.0 - 1e-9


# ---- the classic game's evader ------------------------------------------------------------
def test_room_is_the_better_turning_circles_distance_inside_the_walls():
    cfg = make_config("classic")
    law = evade(cfg)
    r, gap = cfg.evader_turn_radius, cfg.evader_turn_radius + cfg.car_radius + 0.5
    x0, y0, x1, y1 = cfg.arena
    x, y = (x0 + x1) / 2, (y0 + y1) / 2
    # heading north, the circles' centres are r left and right of it: 2.16 px to spare
    assert room(x, y, math.pi / 2, r, law.inner) == pytest.approx((x1 - x0) / 2 - r - gap)
    # heading east, r above and below it: the arena is too low (177 px) for either
    assert room(x, y, 0.0, r, law.inner) == pytest.approx((y1 - y0) / 2 - r - gap)
    assert (y1 - y0) / 2 - r - gap < 0
    assert law.viable(x, y, math.pi / 2) and law.viable(x, y0 + 60.0, 0.0)
    assert not law.viable(x0 + 8.0, y, math.pi)  # at a wall heading into it
    assert not room_to_stay(cfg, {"pursuer_0": (x, y, 0.0), "evader_0": (x0 + 8.0, y, math.pi)})
    assert room_to_stay(cfg, {"pursuer_0": (x, y, 0.0), "evader_0": (x, y, math.pi / 2)})


@pytest.mark.parametrize("pursuer", ["circler", "pn", "pure_pursuit"])
def test_the_wall_aware_evader_never_leaves_the_arena_on_its_own(pursuer):
    cfg = make_config("classic")
    if pursuer == "circler":  # a pursuer that does not chase: it turns on a tight circle
        cfg = cfg.replace(pursuer_speed=2.0, pursuer_turn_rate=1.0, max_cycles=250)
    n = 30 if pursuer == "circler" else 60
    starts = evaluation_starts(cfg, n, seed=5, accept=room_to_stay)

    def outcomes(evader: str) -> Counter:
        law = (lambda obs: 1.0) if pursuer == "circler" else make_agent(pursuer, cfg)
        games = play_games(cfg, {"pursuer_0": law, "evader_0": make_agent(evader, cfg)}, starts)
        return Counter(g["outcomes"]["evader_0"]["outcome"] for g in games)

    evading = outcomes("evade")
    assert evading["left_arena"] == 0
    assert outcomes("flee")["left_arena"] >= n // 6  # the fleeing law drives out by itself
    if pursuer == "circler":
        assert evading == {"time_out": n}  # it survives every game
