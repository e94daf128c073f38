"""Agent files: loading never runs code from the file, and every malformed file is refused
with ``AgentFileError`` naming the problem (issue section 1)."""

from __future__ import annotations

import base64
import io
import json
import pickle
import sys
import tracemalloc
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import twocars
from agents import registry
from agents.base import Agent, AgentFileError, class_spec
from agents.facl import FACL
from agents.registry import make_agent
from baselines.ppo import PPOAgent
from twocars.observation import SIZE
from twocars.policies import seek_target

CFG = twocars.make_config()
ROOT = Path(__file__).resolve().parent.parent
SMALL_PPO = {
    "n_envs": 2,
    "ppo_kwargs": {
        "n_steps": 32,
        "batch_size": 32,
        "n_epochs": 1,
        "policy_kwargs": {"net_arch": [16, 16], "activation_fn": "relu"},
    },
}


def _observations(n: int = 64) -> np.ndarray:
    env, rng, rows = twocars.parallel_env(config=CFG), np.random.default_rng(0), []
    for k in range(4):
        obs, _ = env.reset(seed=k)
        while env.agents and len(rows) < n * (k + 1) // 4:
            rows.append(obs["pursuer_0"])
            obs, *_ = env.step({a: rng.uniform(-1, 1, (1,)).astype(np.float32) for a in env.agents})
    return np.array(rows)


@pytest.fixture(scope="module")
def ppo() -> PPOAgent:
    """A PPO agent after one short rollout and update (its optimiser has state)."""
    agent = PPOAgent(CFG, seed=0, **SMALL_PPO)
    agent.train(0, {"evader_0": seek_target(CFG)}, starts=[twocars.PAPER_TEST_START] * 2)
    return agent


def _parts(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    return json.loads(str(arrays.pop("__header__"))), arrays


def _write(path: Path, header: Any, arrays: dict[str, np.ndarray]) -> Path:
    np.savez(path, __header__=np.array(json.dumps(header)), **arrays)
    return path


def _facl_parts(tmp_path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    FACL(CFG).save(tmp_path / "facl.npz")
    return _parts(tmp_path / "facl.npz")


def _npy_bytes(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


# ---- PPO saves plain arrays; SB3 zips are refused (bullet 1) ------------------------------
def test_ppo_round_trip_is_plain_arrays_and_acts_identically(tmp_path, ppo):
    path = tmp_path / "ppo.npz"
    ppo.save(path)
    header, arrays = _parts(path)  # allow_pickle=False
    assert (
        header["agent"] == "ppo"
        and header["hyperparameters"]["ppo_kwargs"] == SMALL_PPO["ppo_kwargs"]
    )
    assert {"centre", "scale", "num_timesteps"} <= set(arrays)
    assert all(a.dtype.kind in "fiu" for a in arrays.values())
    loaded = Agent.load(path)
    assert isinstance(loaded, PPOAgent) and isinstance(PPOAgent.load(path), PPOAgent)
    obs = _observations()
    assert np.array_equal(loaded.batch(obs), ppo.batch(obs))
    assert [loaded.act(o) for o in obs] == [ppo.act(o) for o in obs]
    import torch

    saved, restored = (a.model.policy.optimizer.state_dict()["state"] for a in (ppo, loaded))
    assert saved.keys() == restored.keys() and saved
    for i in saved:
        assert all(torch.equal(saved[i][k], restored[i][k]) for k in saved[i])
    assert loaded.model.env is None  # built without the training env
    report = loaded.train(0, {"evader_0": seek_target(CFG)}, starts=[])  # trainable further
    assert report.env_steps >= 64


def _trained_on(agent: PPOAgent, seed: int) -> dict[str, np.ndarray]:
    agent.seed(seed)
    agent.train(0, {"evader_0": seek_target(CFG)}, starts=[twocars.PAPER_TEST_START] * 2)
    return agent.arrays()


def test_a_ppo_model_is_reseeded_and_trains_on_the_same_after_loading(tmp_path):
    """``seed`` reaches a model that exists (it had kept the seed it was built with), and a
    loaded agent trains on as the agent it was saved from does, for the same seed."""
    ppo, path = PPOAgent(CFG, seed=0, **SMALL_PPO), tmp_path / "ppo.npz"
    _trained_on(ppo, 0)
    ppo.save(path)
    on = _trained_on(Agent.load(path), 5)
    again = _trained_on(Agent.load(path), 5)
    other = _trained_on(Agent.load(path), 6)
    assert on.keys() == again.keys() == other.keys()
    assert all(np.array_equal(on[k], again[k]) for k in on)
    assert not all(np.array_equal(on[k], other[k]) for k in on)  # the seed is used
    kept = _trained_on(ppo, 5)  # the saved agent itself, trained on in this process
    assert all(np.array_equal(on[k], kept[k]) for k in on)


def test_sb3_zip_is_refused_and_converted_only_when_trusted(tmp_path, ppo):
    path = tmp_path / "sb3.zip"
    ppo.model.save(path)
    for load in (Agent.load, PPOAgent.load):
        with pytest.raises(AgentFileError, match=r"Stable-Baselines3 zip.*from_sb3_zip"):
            load(path)
    with pytest.raises(AgentFileError, match="trust=True"):
        PPOAgent.from_sb3_zip(path)
    converted = PPOAgent.from_sb3_zip(path, trust=True, config=CFG)
    obs = _observations()
    assert np.array_equal(converted.batch(obs), ppo.batch(obs))
    converted.save(tmp_path / "converted.npz")
    assert np.array_equal(Agent.load(tmp_path / "converted.npz").batch(obs), ppo.batch(obs))


class _Touch:
    """Unpickling it creates a file (stands for os.system in a crafted checkpoint)."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self) -> tuple[Any, ...]:
        return (open, (self.path, "w"))


def test_a_crafted_sb3_zip_runs_no_code(tmp_path):
    marker = tmp_path / "ran"
    payload = base64.b64encode(pickle.dumps(_Touch(str(marker)))).decode()
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": payload}}
    path = tmp_path / "evil.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("data", json.dumps(data))
        zf.writestr("policy.pth", b"")
        zf.writestr("_stable_baselines3_version", "2.3.0")
    for load in (Agent.load, PPOAgent.load):
        with pytest.raises(AgentFileError):
            load(path)
    assert not marker.exists()


@pytest.mark.parametrize("name", registry.available())  # every registered agent: a new one too
def test_every_builtin_agent_saves_an_npz_read_without_pickle(tmp_path, name, ppo):
    agent = ppo if name == "ppo" else make_agent(name, CFG)
    if isinstance(agent, PPOAgent) and agent.model is None:  # a PPO variant: one rollout
        agent = make_agent(name, CFG, seed=0, **SMALL_PPO)
        agent.train(0, {"evader_0": seek_target(CFG)}, starts=[twocars.PAPER_TEST_START] * 2)
    path = tmp_path / f"{name}.npz"
    agent.save(path)
    header, arrays = _parts(path)  # np.load(allow_pickle=False) reads it all
    assert header["agent"] == name and all(a.dtype.kind in "fiub" for a in arrays.values())
    loaded = Agent.load(path)
    assert type(loaded) is type(agent)
    obs = _observations(16)
    if agent.batched:  # declared: its array version is compared
        assert np.array_equal(loaded.batch(obs), agent.batch(obs))
    else:
        assert [loaded.act(o) for o in obs[:3]] == [agent.act(o) for o in obs[:3]]


def test_readme_says_what_loading_runs():
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert "loading never executes code" in readme
    assert "from_sb3_zip(path, trust=True)" in readme
    assert "runs its own code when imported" in readme


# ---- the header names only registered agents or entry points (bullet 2) -----------------
class Mine(Agent):
    """An agent nobody registered."""

    name = "mine_unregistered"

    def __init__(self, config, role="pursuer"):
        super().__init__(config, role)
        self.table = np.zeros(3)

    def act(self, obs, explore=False):
        return 0.0

    def arrays(self):
        return {"table": self.table}

    def load_arrays(self, arrays):
        self.table = arrays["table"]


def test_a_header_naming_a_module_is_never_imported(tmp_path, monkeypatch):
    marker = tmp_path / "imported"
    module = "twocars_test_evil_plugin"
    (tmp_path / f"{module}.py").write_text(
        f"open({str(marker)!r}, 'w').close()\n"
        "from agents.base import Agent\n"
        "class Evil(Agent):\n    name = 'evil'\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    header, arrays = _facl_parts(tmp_path)
    path = _write(tmp_path / "evil.npz", {**header, "agent": f"{module}:Evil"}, arrays)
    with pytest.raises(AgentFileError, match="neither registered nor an installed"):
        Agent.load(path)
    assert not marker.exists() and module not in sys.modules


def test_an_unregistered_class_loads_only_when_passed(tmp_path):
    agent = Mine(CFG)
    agent.table[:] = (1.0, 2.0, 3.0)
    path = tmp_path / "mine.npz"
    agent.save(path)
    with pytest.raises(AgentFileError, match="pass the class"):
        Agent.load(path)
    for loaded in (Agent.load(path, cls=Mine), Mine.load(path)):
        assert isinstance(loaded, Mine) and list(loaded.table) == [1.0, 2.0, 3.0]
    header, arrays = _parts(path)
    spec = _write(tmp_path / "spec.npz", {**header, "agent": class_spec(Mine)}, arrays)
    assert isinstance(Agent.load(spec, cls=Mine), Mine)
    with pytest.raises(AgentFileError, match="neither registered"):
        Agent.load(spec)
    with pytest.raises(AgentFileError, match="'mine_unregistered' agent, not 'facl'"):
        Agent.load(path, cls=FACL)


def test_an_entry_point_named_by_a_header_loads(tmp_path, monkeypatch):
    module = "twocars_test_plugin"
    (tmp_path / f"{module}.py").write_text(
        "from agents.base import Agent\n"
        "class Plugged(Agent):\n    name = 'plugged'\n"
        "    def act(self, obs, explore=False):\n        return 0.5\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_entry_points", lambda: {"plugged": f"{module}:Plugged"})
    registry.agent_class("plugged")(CFG).save(tmp_path / "plugged.npz")
    assert Agent.load(tmp_path / "plugged.npz").act(np.zeros(SIZE)) == 0.5


# ---- malformed headers and arrays (bullet 3) ---------------------------------------------
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"agent": None}, "no 'agent'"),
        ({"role": None}, "no 'role'"),
        ({"config": None}, "no 'config'"),
        ({"hyperparameters": None}, "no 'hyperparameters'"),
        ({"agent": 3}, "'agent' must be a string"),
        ({"role": "referee"}, "unknown role 'referee'"),
        ({"config": [1, 2]}, "'config' must be an object"),
        ({"config": {"dt": "fast"}}, "config is invalid: dt"),
        ({"hyperparameters": [1]}, "'hyperparameters' must be an object"),
        ({"hyperparameters": {"games": "abc"}}, "games must be int, got 'abc'"),
        ({"hyperparameters": {"alpha": "0.1"}}, "alpha must be float"),
        ({"hyperparameters": {"spans": "ab"}}, "spans must be"),
        ({"hyperparameters": {"wings": 2}}, "unknown FACL hyper-parameters"),
    ],
)
def test_a_malformed_header_is_refused(tmp_path, change, message):
    header, arrays = _facl_parts(tmp_path)
    for key, value in change.items():
        if value is None:
            del header[key]
        else:
            header[key] = value
    with pytest.raises(AgentFileError, match=message):
        Agent.load(_write(tmp_path / "bad.npz", header, arrays))


@pytest.mark.parametrize(
    ("agent", "change", "message"),
    [
        ("facl", {"chi": np.full((5, 5), "a")}, "chi must be an array of kind 'f'"),
        ("facl", {"chi": np.zeros((3, 3))}, r"chi must have shape \(5, 5\)"),
        ("facl", {"games_played": np.array([1, 2])}, r"games_played must have shape \(\)"),
        ("facl", {"games_played": np.array(1.5)}, "games_played must be an array of kind 'iu'"),
        ("facl", {"games_played": np.array(-1)}, "games_played must be >= 0"),
        ("facl", {"zeta": np.full((5, 5), np.nan)}, "zeta must be a finite array"),
        ("facl", {"zeta": None}, r"without its arrays \['zeta'\]"),
        ("facl", {"extra": np.zeros(2)}, r"does not have: \['extra'\]"),
        ("qlearning", {"q": np.full((7, 7, 5), "x")}, "q must be an array of kind 'f'"),
        ("qlearning", {"games_played": np.array(-3)}, "games_played must be >= 0"),
        ("pn", {"chi": np.zeros(2)}, r"does not have: \['chi'\]"),
    ],
)
def test_malformed_arrays_are_refused(tmp_path, agent, change, message):
    make_agent(agent, CFG).save(tmp_path / "a.npz")
    header, arrays = _parts(tmp_path / "a.npz")
    for key, value in change.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    with pytest.raises(AgentFileError, match=message):
        Agent.load(_write(tmp_path / "bad.npz", header, arrays))


@pytest.mark.parametrize("flip", [b"{'descr'", b"'shape'", b"}"])
def test_a_corrupted_array_header_is_named(tmp_path, flip):
    # numpy reads an array's .npy header as a Python literal: a corrupted byte there raised
    # the tokenizer's or the parser's own error, not the file's
    make_agent("facl", CFG).save(tmp_path / "a.npz")
    data = bytearray((tmp_path / "a.npz").read_bytes())
    data[data.index(flip)] ^= 0xFF
    (tmp_path / "bad.npz").write_bytes(bytes(data))
    with pytest.raises(AgentFileError, match="bad.npz: .* is not a readable array"):
        Agent.load(tmp_path / "bad.npz")


def test_a_ppo_header_without_its_weights_is_refused(tmp_path, ppo):
    ppo.save(tmp_path / "ppo.npz")
    header, arrays = _parts(tmp_path / "ppo.npz")
    with pytest.raises(AgentFileError, match="'ppo' agent without its arrays"):
        Agent.load(_write(tmp_path / "empty.npz", header, {}))
    weights = {k: v for k, v in arrays.items() if not k.startswith("policy.")}
    with pytest.raises(AgentFileError, match="without its arrays.*policy.action_net.weight"):
        Agent.load(_write(tmp_path / "no_policy.npz", header, weights))
    for key, value, message in (
        ("num_timesteps", np.array(-1), "num_timesteps must be >= 0"),
        ("policy.action_net.weight", np.zeros((1, 3), np.float32), "must have shape"),
        ("scale", np.zeros(SIZE), "scale must be > 0"),
        ("policy.log_std", np.array([np.inf], np.float32), "log_std must be finite"),
    ):
        bad = _write(tmp_path / "bad.npz", header, {**arrays, key: value})
        with pytest.raises(AgentFileError, match=message):
            Agent.load(bad)


@pytest.mark.parametrize(
    ("ppo_kwargs", "message"),
    [
        ({"n_steps": 10**9}, "exceeds"),
        ({"policy_kwargs": {"net_arch": [4096] * 16}}, "parameters"),
        ({"policy_kwargs": {"activation_fn": "os.system"}}, "activation_fn must be one of"),
        ({"policy_kwargs": {"features_extractor_class": "x"}}, "unsupported policy_kwargs"),
        ({"rollout_buffer_class": "x"}, "unsupported ppo_kwargs key"),
        ({"n_steps": "abc"}, r"ppo_kwargs\['n_steps'\] must be int"),
    ],
)
def test_ppo_hyperparameters_are_checked_before_the_net_is_built(
    tmp_path, ppo, ppo_kwargs, message
):
    ppo.save(tmp_path / "ppo.npz")
    header, arrays = _parts(tmp_path / "ppo.npz")
    header["hyperparameters"]["ppo_kwargs"] = ppo_kwargs
    with pytest.raises(AgentFileError, match=message):
        Agent.load(_write(tmp_path / "bad.npz", header, arrays))


def test_declared_sizes_are_checked_before_any_data_is_read(tmp_path, monkeypatch):
    header, arrays = _facl_parts(tmp_path)
    huge = io.BytesIO()  # a 1.5 GB float64 array declared in a few bytes
    np.lib.format.write_array_header_1_0(
        huge, {"descr": "<f8", "fortran_order": False, "shape": (14000, 14000)}
    )
    huge.write(b"\0" * 64)
    path = tmp_path / "huge.npz"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("__header__.npy", _npy_bytes(np.array(json.dumps(header))))
        zf.writestr("chi.npy", huge.getvalue())
        for key in ("zeta", "games_played"):
            zf.writestr(f"{key}.npy", _npy_bytes(arrays[key]))
    tracemalloc.start()
    try:
        with pytest.raises(AgentFileError, match=r"chi must have shape \(5, 5\)"):
            Agent.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20
    with zipfile.ZipFile(path, "w") as zf:  # the right shape declared, too little data
        zf.writestr("__header__.npy", _npy_bytes(np.array(json.dumps(header))))
        zf.writestr("chi.npy", _npy_bytes(arrays["chi"])[:-8])
        for key in ("zeta", "games_played"):
            zf.writestr(f"{key}.npy", _npy_bytes(arrays[key]))
    with pytest.raises(AgentFileError, match="chi declares shape"):
        Agent.load(path)
    monkeypatch.setattr("agents.files.MAX_FILE_BYTES", 1000)  # the total cap
    _write(tmp_path / "facl.npz", header, {**arrays, "chi": np.zeros((5, 5))})
    with pytest.raises(AgentFileError, match="declares .* bytes of arrays"):
        Agent.load(tmp_path / "facl.npz")
