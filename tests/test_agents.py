"""The agent interface, registry, saving, the solver and the learning agents (tiny budgets)."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest

import twocars
from agents.base import Agent, AgentFileError
from agents.facl import FACL, TABLE_3
from agents.registry import agent_class, available, make_agent
from agents.training import train_online
from baselines import optimal
from baselines.optimal import capturable, evader_path, solve_start
from benchmarks.evaluate import evaluation_starts, play_games, summarise
from twocars import fused
from twocars.fused import seek_path
from twocars.policies import seek_target
from twocars.rules import arc_velocity

CFG = twocars.make_config()


def test_registry_names_and_errors():
    assert {
        "facl",
        "facl_improved",
        "pure_pursuit",
        "pn",
        "optimal",
        "seek_target",
        "swerve",
    } <= set(available())
    assert agent_class("baselines.classical:PurePursuit").name == "pure_pursuit"
    with pytest.raises(ValueError, match="unknown agent 'nope'.*facl"):
        make_agent("nope", CFG)
    with pytest.raises(ValueError, match="not a subclass"):
        agent_class("os:path")
    with pytest.raises(ValueError, match="cannot import"):
        agent_class("no_such_module:Agent")
    with pytest.raises(ValueError, match="role"):
        make_agent("facl", CFG, role="referee")


@pytest.mark.parametrize("name", ["pure_pursuit", "pn", "optimal", "facl", "facl_improved"])
def test_every_pursuer_plays_a_game(name):
    agent = make_agent(name, CFG)
    games = play_games(
        CFG, {"pursuer_0": agent, "evader_0": seek_target(CFG)}, [twocars.PAPER_TEST_START]
    )
    assert games[0]["outcomes"]["pursuer_0"]["outcome"] in {
        "captured",
        "reached_target",
        "left_arena",
        "time_out",
    }


@pytest.mark.parametrize("name", ["seek_target", "swerve", "facl"])
def test_every_evader_plays_a_game(name):
    agent = make_agent(name, CFG, role="evader")
    pursuer = make_agent("pure_pursuit", CFG)
    games = play_games(CFG, {"pursuer_0": pursuer, "evader_0": agent}, [twocars.PAPER_TEST_START])
    assert "outcome" in games[0]["outcomes"]["evader_0"]


def test_solver_from_the_paper_test_start():
    plan = solve_start(CFG, twocars.PAPER_TEST_START)
    assert plan.capturable
    assert plan.time == pytest.approx(6.8, abs=0.1)
    assert np.hypot(plan.point[0] - 127, plan.point[1] - 111) < 1.5


def test_evader_path_is_the_envs_evader():
    env = twocars.parallel_env(pursuer_speed=0.01)
    start = {"pursuer_0": (112.0, 26.0, 0.0), "evader_0": (60.0, 130.0, 2.0)}
    obs, _ = env.reset(options={"initial_state": start})
    law, xs = seek_target(env.config), []
    while env.agents:
        obs, _, _, _, infos = env.step(
            {
                "pursuer_0": np.zeros(1, np.float32),
                "evader_0": np.array([law(obs["evader_0"])], np.float32),
            }
        )
        xs.append(infos["evader_0"]["pose"][:2])
    px, py, _ = evader_path(env.config, start["evader_0"])
    n = min(len(xs), len(px) - 1)
    assert n > 20
    assert np.allclose(np.array(xs[:n]), np.c_[px[1 : n + 1], py[1 : n + 1]], atol=1e-6)


@pytest.mark.skipif(not fused.AVAILABLE, reason="numba is not installed")
@pytest.mark.parametrize(
    "overrides",
    [{}, {"evader_turn_rate": 0.5, "dt": 0.2}, {"target": (30.0, 40.0), "evader_speed": 25.0}],
)
def test_the_compiled_evader_path_is_the_python_loops(overrides, monkeypatch):
    """The same positions and ending, bit for bit, from random poses and from poses a hair
    from the target (where the kernel hands the target's test back), every way the kernel
    stops met."""
    cfg, rng = twocars.make_config(**overrides), np.random.default_rng(5)
    x0, y0, x1, y1 = cfg.arena
    tx, ty = cfg.target
    reach = cfg.car_radius + cfg.target_radius
    poses = [tuple(rng.uniform((x0, y0, -4.0), (x1, y1, 4.0))) for _ in range(400)]
    for gap in (-1e-12, 0.0, 1e-12, 1e-10, 0.05):
        a = rng.uniform(-np.pi, np.pi, 20)
        poses += [(tx + (reach + gap) * np.cos(t), ty + (reach + gap) * np.sin(t), t) for t in a]
    kernel, ways = seek_path.turn, set()

    def turn(*args):
        n, how = kernel(*args)
        ways.add(how)
        return n, how

    monkeypatch.setattr(seek_path, "turn", turn)
    for pose in poses:
        for steps in (0, 1, 5, cfg.max_cycles):
            compiled = optimal._compiled_path(cfg, pose, steps)
            python = optimal._python_path(cfg, pose, steps)
            assert all(np.array_equal(c, p) for c, p in zip(compiled, python, strict=True))
    assert ways == {seek_path.TURNING, seek_path.REACHED, seek_path.STRAIGHT, seek_path.UNSURE,
                    seek_path.UNSETTLED}  # fmt: skip


def test_the_interception_rollouts_are_the_envs_arcs():
    """Every CS and CC control's positions after k steps, switching after n, as stepping the
    env's kinematics (``arc_velocity``) gives them, before and after the switch."""
    pose, k, n_switch = (60.0, 80.0, 0.7), np.arange(1, 40), 30
    xs, ys = optimal.rollouts(CFG, pose, k, n_switch)
    w, v, dt = CFG.pursuer_turn_rate, CFG.pursuer_speed, CFG.dt
    for kind, side, n in itertools.product((0, 1), (0, 1), (0, 7, 29)):
        sigma = 1.0 if side == 0 else -1.0
        x, y, th = pose
        for step in range(1, k[-1] + 1):
            turn = sigma * w if step <= n else (0.0 if kind == 0 else -sigma * w)
            vx, vy = arc_velocity(v, turn, th, dt)
            x, y, th = x + vx * dt, y + vy * dt, th + turn * dt
            assert (xs[kind, side, n, step - 1], ys[kind, side, n, step - 1]) == pytest.approx(
                (x, y), abs=1e-9
            )


def test_optimal_agent_meets_the_solver_and_beats_everyone():
    starts = evaluation_starts(CFG, 15, seed=3, accept=capturable)
    times = {}
    for name in ("optimal", "pn", "pure_pursuit"):
        games = play_games(
            CFG, {"pursuer_0": make_agent(name, CFG), "evader_0": seek_target(CFG)}, starts
        )
        times[name] = [
            g["outcomes"]["evader_0"].get("time")
            if g["outcomes"]["evader_0"]["outcome"] == "captured"
            else np.inf
            for g in games
        ]
    optimal = [solve_start(CFG, s).time for s in starts]
    assert np.allclose(times["optimal"], optimal)
    assert all(o <= p + 1e-9 for o, p in zip(times["optimal"], times["pn"], strict=True))
    assert all(o <= p + 1e-9 for o, p in zip(times["optimal"], times["pure_pursuit"], strict=True))


def test_save_load_round_trip_and_errors(tmp_path):
    agent = FACL(CFG, seed=1)
    train_online(agent, CFG, games=3, seed=0, opponents={"evader_0": seek_target(CFG)})
    path = tmp_path / "facl.npz"
    agent.save(path)
    loaded = Agent.load(path)
    assert isinstance(loaded, FACL) and np.array_equal(loaded.actor_table, agent.actor_table)
    assert np.array_equal(FACL.load(path).critic_table, agent.critic_table)
    pn = make_agent("pn", CFG)
    pn.save(tmp_path / "pn.npz")
    with pytest.raises(AgentFileError, match="'pn' agent, not 'facl'"):
        FACL.load(tmp_path / "pn.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip at all")
    with pytest.raises(AgentFileError, match="not a readable agent file"):
        Agent.load(tmp_path / "bad.npz")
    np.savez(tmp_path / "other.npz", chi=np.zeros(3))
    with pytest.raises(AgentFileError, match="no twocars agent header"):
        Agent.load(tmp_path / "other.npz")


@pytest.mark.parametrize("preset", [None, "experiment"])
def test_learning_is_reproducible(preset):
    # "experiment": the robots' noise, jittered steps, lost packets and lag, drawn by the env
    cfg = CFG if preset is None else twocars.make_config(preset)

    def run():
        agent = FACL(cfg, seed=5)
        train_online(agent, cfg, games=8, seed=2, opponents={"evader_0": seek_target(cfg)})
        return agent.actor_table, agent.critic_table

    (a1, c1), (a2, c2) = run(), run()
    assert np.array_equal(a1, a2) and np.array_equal(c1, c2)
    assert not np.array_equal(c1, np.zeros_like(c1))


def test_critic_only_phase_keeps_table_3():
    agent = FACL(CFG, seed=0, critic_games=5, games=0)
    train_online(agent, CFG, games=5, seed=0, opponents={"evader_0": seek_target(CFG)})
    assert np.array_equal(agent.actor_table, TABLE_3) and np.abs(agent.critic_table).sum() > 0
    assert agent.actor_learning  # after the critic games, the actor learns


def test_facl_hyperparameters_are_validated():
    with pytest.raises(ValueError, match="sigma"):
        FACL(CFG, sigma=0.0)
    with pytest.raises(ValueError, match="unknown FACL hyper-parameters"):
        FACL(CFG, sigmaa=0.1)
    with pytest.raises(ValueError, match="unknown observation entry"):
        FACL(CFG, inputs=("eps", "nonsense"))


def test_training_improves_capture_rate_over_table_3():
    """A measured improvement on a fixed seeded set of capturable starts."""
    starts = evaluation_starts(CFG, 40, seed=11, accept=capturable)
    before = FACL(CFG, seed=0)
    rate0 = summarise(
        play_games(CFG, {"pursuer_0": before, "evader_0": seek_target(CFG)}, starts), ["evader_0"]
    )["capture_rate"]
    agent = FACL(CFG, seed=0, critic_games=20, games=180)
    train_online(
        agent,
        CFG,
        games=200,
        seed=1,
        opponents={"evader_0": seek_target(CFG)},
        start_filter=capturable,
    )
    rate1 = summarise(
        play_games(CFG, {"pursuer_0": agent, "evader_0": seek_target(CFG)}, starts), ["evader_0"]
    )["capture_rate"]
    assert rate1 > rate0 + 0.1


def test_a_third_party_agent_plugs_in_by_spec(tmp_path):
    (tmp_path / "myagents.py").write_text(
        "from agents.base import Agent\n"
        "class Straight(Agent):\n"
        "    name = 'straight'\n"
        "    def act(self, obs, explore=False):\n"
        "        return 0.0\n"
    )
    code = (
        f"import sys; sys.path.insert(0, {str(tmp_path)!r})\n"
        "import twocars\n"
        "from agents.registry import make_agent\n"
        "a = make_agent('myagents:Straight', twocars.make_config())\n"
        "print(a.act(None))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "0.0", out.stderr


def test_entry_point_group_plugs_agents_in(monkeypatch):
    import agents.registry as registry

    class FakeEntryPoint:
        name, value = "straight_line", "baselines.classical:PurePursuit"

    monkeypatch.setattr(
        registry,
        "entry_points",
        lambda group: [FakeEntryPoint()] if group == "twocars.agents" else [],
    )
    monkeypatch.delitem(registry._REGISTRY, "straight_line", raising=False)
    assert "straight_line" in registry.available()
    assert registry.make_agent("straight_line", CFG).name == "pure_pursuit"
    registry._REGISTRY.pop("straight_line", None)


# ---- one agent driving several cars (shared parameters) --------------------------------------
def test_a_shared_fuzzy_actor_learns_each_car_from_its_own_exploration_noise():
    """Both pursuers act before either learns. The first car's actor update must use the noise
    drawn for it, even when its steering clipped: the same update as an agent driving it alone
    (before, it used the other car's noise or recovered one from the clipped steering)."""
    cfg = twocars.make_config(n_pursuers=2)
    obs, _ = twocars.parallel_env(config=cfg).reset(seed=3)
    mine, other = obs["pursuer_0"], obs["pursuer_1"]
    shared, alone = (
        make_agent("facl_improved", cfg, critic_games=0, reward="env") for _ in range(2)
    )
    for agent in (shared, alone):
        agent.seed(5)
        agent.chi = [3.0] * len(agent.chi)  # the output saturates: every steering clips to 1
    action = shared.act(mine, explore=True)
    shared.act(other, explore=True)
    assert alone.act(mine, explore=True) == action == 1.0
    for agent in (shared, alone):
        agent.learn(mine, action, 0.5, other, False, False)
    assert shared.chi == alone.chi != [3.0] * len(alone.chi)  # (the actor did learn)


def test_a_shared_q_table_learns_each_car_from_its_own_action():
    """Two cars in one cell act differently (exploring); each one's update goes to the action it
    took, not to the last car's."""
    cfg = twocars.make_config(n_pursuers=2)
    obs, _ = twocars.parallel_env(config=cfg).reset(seed=3)
    o = obs["pursuer_0"]
    agent = make_agent("qlearning", cfg, epsilon_start=1.0, epsilon_end=1.0, reward="env")
    agent.seed(0)
    first = agent.act(o, explore=True)
    second = next(a for a in iter(lambda: agent.act(o, explore=True), None) if a != first)
    agent.learn(o, first, 1.0, o, True, False)
    row = agent.q[agent.state(o)]
    taken = int(np.argmin(np.abs(agent.levels - first)))
    assert row[taken] != 0.0
    assert row[int(np.argmin(np.abs(agent.levels - second)))] == 0.0
