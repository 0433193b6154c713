"""fwexp.eval.diagnose on hand-made flights whose answers are known."""
from __future__ import annotations

import numpy as np
import pytest

from fwexp.eval import diagnose

DT_S = 0.01


def test_segment_ends_tell_offset_from_oscillation():
    t = np.arange(400) * DT_S
    sp = np.zeros((400, 3))
    sp[200:, 2] = 5.0  # one change at 2 s: two segments
    offset = np.full(400, 2.5)  # a steady 2.5 m/s error: outside the 2 m/s band, mean > half range
    swing = 3.0 * np.sin(2 * np.pi * t)  # through the band and out: mean 0 over whole periods
    inside = np.full(400, 1.0)
    e = diagnose.segment_ends([offset, swing, inside], [sp, sp, sp], DT_S, band=2.0)
    assert (e.held, e.offset, e.oscillating, e.total) == (2, 2, 2, 6)
    assert e.mean_abs_error == pytest.approx((2.5 * 2 + 1.0 * 2 + 2 * abs(np.mean(swing[100:200]))) / 6, abs=1e-9)


def test_saturation_and_variation_per_channel():
    a = np.zeros((101, 2))
    a[::2, 1], a[1::2, 1] = 1.0, -1.0  # channel 1 jumps between the bounds every step
    a[:, 0] = 0.5
    t = np.arange(101) * DT_S  # 1 s
    assert diagnose.saturation([a]).tolist() == [0.0, 1.0]
    assert diagnose.variation_per_channel([a], [t]).tolist() == pytest.approx([0.0, 200.0])


def test_response_and_holding_are_split_at_each_setpoint_change():
    n = 1000  # 10 s, the setpoint changed at 5 s: response 0-3 s and 5-8 s, holding the rest
    sp = np.zeros((n, 3))
    sp[500:, 0] = 20.0
    mask = diagnose.response_mask(sp, DT_S)
    assert mask.sum() == 600 and mask[:300].all() and not mask[300:500].any() and mask[500:800].all()
    actions = np.zeros((n - 1, 2))
    actions[500:, 0] = 1.0  # one jump, answering the change at sample 500: a response move
    actions[900:, 1] = 0.5  # one jump in the hold
    errors = np.zeros((n, 3))
    errors[500:520, 0] = 10.0  # a 0.2 s rise, all in the response
    errors[300:500, 2] = 1.0  # an offset held for 2 s
    parts = diagnose.split_by_response([actions], [errors], [mask], DT_S)
    assert parts["response"]["share"] == pytest.approx(0.6) and parts["holding"]["share"] == pytest.approx(0.4)
    assert parts["response"]["variation"] == pytest.approx([1.0 / 599 / DT_S, 0.0])  # 599 steps end in the response
    assert parts["holding"]["variation"] == pytest.approx([0.0, 0.5 / 399 / DT_S])
    assert parts["response"]["rmse"] == pytest.approx([np.sqrt(20 * 100 / 600), 0.0, 0.0])
    assert parts["holding"]["rmse"] == pytest.approx([0.0, 0.0, np.sqrt(200 / 400)])


def test_cli_on_a_file(tmp_path, capsys):
    n = 300
    states = np.zeros((n, 9))
    states[:, 2] = 17.0  # airspeed 3 m/s below its setpoint: an offset
    arrays = {"scenario_index": np.arange(1), "state_names": np.array(
        ["roll_deg", "pitch_deg", "airspeed_mps", "p_dps", "q_dps", "r_dps", "alpha_deg", "beta_deg", "altitude_m"]),
        "setpoint_names": np.array(["roll_deg", "pitch_deg", "airspeed_mps"]),
        "action_names": np.array(["aileron", "elevator", "throttle"]),
        "000/t_s": np.arange(n) * DT_S, "000/states": states,
        "000/setpoints": np.tile([0.0, 0.0, 20.0], (n, 1)), "000/actions": np.tile([0.0, 0.0, 1.0], (n, 1))}
    path = tmp_path / "trajectories.npz"
    np.savez(path, **arrays)
    assert diagnose.main([str(path)]) == 0
    out = capsys.readouterr().out
    assert "throttle   saturated 100.0% of steps" in out
    assert "airspeed   segment ends: 0/1 in the band, 1 offset, 0 oscillating" in out
    assert diagnose.main([str(tmp_path / "missing.npz")]) == 2
    assert "missing.npz" in capsys.readouterr().err


def test_cli_reports_the_response_and_the_hold(tmp_path, capsys):
    n = 500  # 5 s, no setpoint change: the first 3 s are the response, the last 2 s the hold
    states = np.zeros((n, 9))
    states[:, 2] = 17.0  # airspeed 3 m/s below its setpoint throughout
    actions = np.zeros((n, 3))
    actions[400:, 2] = 1.0  # the throttle jumps once, in the hold: 1 over its 200 steps = 0.5 /s
    arrays = {"scenario_index": np.arange(1), "state_names": np.array(
        ["roll_deg", "pitch_deg", "airspeed_mps", "p_dps", "q_dps", "r_dps", "alpha_deg", "beta_deg", "altitude_m"]),
        "setpoint_names": np.array(["roll_deg", "pitch_deg", "airspeed_mps"]),
        "action_names": np.array(["aileron", "elevator", "throttle"]),
        "000/t_s": np.arange(n) * DT_S, "000/states": states,
        "000/setpoints": np.tile([0.0, 0.0, 20.0], (n, 1)), "000/actions": actions}
    path = tmp_path / "trajectories.npz"
    np.savez(path, **arrays)
    assert diagnose.main([str(path)]) == 0
    out = capsys.readouterr().out
    assert ("response   the 3 s after each setpoint change (60 % of the time): variation aileron 0.00, elevator 0.00, "
            "throttle 0.00 /s; RMSE roll 0.00 deg, pitch 0.00 deg, airspeed 3.00 m/s") in out
    assert "holding    the rest (40 % of the time): variation aileron 0.00, elevator 0.00, throttle 0.50 /s" in out
    assert "reversals per response to a setpoint change (turning back by >= 0.02): aileron nan" in out  # no change


def test_reversals_count_turns_back_past_the_noise_floor():
    t = np.arange(300) * DT_S
    assert diagnose.reversals(np.linspace(-1.0, 1.0, 300)) == 0  # a move to the new setting
    assert diagnose.reversals(0.5 * np.sin(2 * np.pi * t)) == 6  # 3 periods: two extremes each
    assert diagnose.reversals(0.005 * np.sin(2 * np.pi * 10 * t)) == 0  # below the floor
    setpoints = np.zeros((600, 3))
    setpoints[300:, 2] = 2.0  # one change, at 3 s
    actions = np.zeros((600, 3))
    actions[300:, 2] = 0.3 * np.sin(2 * np.pi * t)  # six turns in the 3 s after the change
    actions[:300, 0] = 0.5 * np.sin(2 * np.pi * t)  # before it: the start's response is left out
    assert diagnose.reversals_per_response([actions], [setpoints], DT_S).tolist() == [0.0, 0.0, 6.0]
