"""System identification: recovering the simulator's own lag from its logs (Section 6)."""

from __future__ import annotations

import numpy as np
import pytest

import twocars
from twocars.arena import LAG_POLES
from twocars.sysid import (
    FirstOrder,
    differential_drive,
    fit_first_order,
    from_wheels,
    identify,
    log_from_simulation,
    read_log,
    write_log,
)

STEER = np.repeat(np.random.default_rng(0).uniform(-1, 1, (20, 20)), 5, axis=1)  # 20 runs from rest


def test_differential_drive_round_trip():
    u_r, u_l = differential_drive(1.0, 0.25)
    assert (u_r, u_l) == (0.75, 1.25) and from_wheels(u_r, u_l) == (1.0, 0.25)


def test_clean_logs_give_back_the_exact_model():
    cfg = twocars.make_config(actuator_lag=True)
    found = identify(log_from_simulation(cfg, STEER))
    a_v, a_w = LAG_POLES["pursuer"]
    assert found.speed.a == pytest.approx(a_v, abs=1e-6) and found.turn.a == pytest.approx(
        a_w, abs=1e-6
    )
    # Table 1's gains, scaled to the Section 7 steady state (PAPER_NOTES decision)
    assert found.speed.b == pytest.approx(9.1477, abs=1e-3)
    params = found.car_parameters("pursuer")
    assert params == pytest.approx({"pursuer_speed": 19.8, "pursuer_turn_rate": 0.1969}, rel=1e-5)


def test_noisy_logs_recover_the_parameters_and_validate_open_loop():
    cfg = twocars.make_config(actuator_lag=True, position_noise=0.02, heading_noise=0.001)
    log = log_from_simulation(cfg, STEER, seed=3)
    ls, iv = identify(log), identify(log, turn_method="iv")
    assert iv.turn.a == pytest.approx(LAG_POLES["pursuer"][1], abs=0.01)
    assert iv.turn.steady_state == pytest.approx(0.1969, rel=0.02)
    assert ls.speed.steady_state == pytest.approx(19.8, rel=0.02)
    assert abs(ls.turn.a - 0.3624) > abs(iv.turn.a - 0.3624)  # LS is biased by the noise
    # Eq. 40: the fitted model simulated from its own predictions follows the measurements
    first = slice(0, STEER.shape[1])
    predicted = iv.turn.simulate(log["delta"][first])
    clean = FirstOrder(0.3624, (1 - 0.3624) * 0.1969).simulate(log["delta"][first])
    assert np.sqrt(np.mean((predicted - clean) ** 2)) < 0.003


def test_log_files_round_trip_and_errors(tmp_path):
    log = log_from_simulation(twocars.make_config(actuator_lag=True), STEER[:2])
    write_log(tmp_path / "log.csv", log)
    back = read_log(tmp_path / "log.csv")
    assert all(np.allclose(back[c], log[c]) for c in log)
    (tmp_path / "bad.csv").write_text("t,u,delta,v\n0.09,1,0,1\n")
    with pytest.raises(ValueError, match="missing columns \\['w'\\]"):
        read_log(tmp_path / "bad.csv")
    (tmp_path / "nan.csv").write_text("t,u,delta,v,w\n0.09,1,0,x,0\n")
    with pytest.raises(ValueError, match="'v'"):
        read_log(tmp_path / "nan.csv")
    with pytest.raises(ValueError, match="does not vary"):
        fit_first_order(log["v"], log["u"], method="iv")
