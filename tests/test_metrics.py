"""Tests for fwexp.eval.metrics on synthetic signals with closed-form answers (dt = 0.01 s)."""

import json
import math

import numpy as np
import pytest

from fwexp.eval import metrics as m

DT = 0.01


def _t(duration_s, t0_s=0.0):
    n = int(round(duration_s / DT))
    return t0_s + DT * np.arange(n)


def _first_order(t_s, r=10.0, tau_s=0.5):
    return r * (1.0 - np.exp(-t_s / tau_s))


def _second_order(t_s, r=10.0, zeta=0.3, wn=4.0):
    wd = wn * math.sqrt(1.0 - zeta**2)
    phi = math.acos(zeta)
    return r * (1.0 - np.exp(-zeta * wn * t_s) / math.sqrt(1.0 - zeta**2) * np.sin(wd * t_s + phi))


def _overshoot_pct(zeta):
    return 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))


# --------------------------------------------------------------------------- constants


def test_public_constants():
    assert m.CHANNELS == ("roll", "pitch", "airspeed")
    assert m.BAND == {"roll": 5.0, "pitch": 5.0, "airspeed": 2.0}
    assert m.SUCCESS_HOLD_S == 1.0
    assert m.MIN_RATE_DURATION_S == 1.0


# --------------------------------------------------------------------------- step responses


def test_first_order_step():
    tau_s, r, band = 0.5, 10.0, 5.0
    t = _t(5.0)
    res = m.segment_metrics(t, _first_order(t, r, tau_s), r, band)
    assert res.success is True
    assert abs(res.rise_time_s - tau_s * math.log(9.0)) <= DT
    # |error| = r e^{-t/tau} <= band  <=>  t >= tau ln(r / band)
    assert abs(res.settling_time_s - tau_s * math.log(r / band)) <= DT
    assert res.overshoot_pct == 0.0


def test_first_order_step_tight_band_settling():
    # A tighter band moves the settling time to tau ln(r / band) = 0.5 ln 20.
    tau_s, r, band = 0.5, 10.0, 0.5
    t = _t(5.0)
    res = m.segment_metrics(t, _first_order(t, r, tau_s), r, band)
    assert abs(res.settling_time_s - tau_s * math.log(r / band)) <= DT


def test_times_relative_to_segment_start():
    # Shifting the time axis must not change any metric.
    t = _t(5.0)
    y = _first_order(t)
    a = m.segment_metrics(t, y, 10.0, 5.0)
    b = m.segment_metrics(t + 7.3, y, 10.0, 5.0)
    assert b.settling_time_s == pytest.approx(a.settling_time_s)
    assert b.rise_time_s == pytest.approx(a.rise_time_s)


def test_underdamped_second_order_overshoot():
    t = _t(6.0)
    res = m.segment_metrics(t, _second_order(t), 10.0, 5.0)
    assert abs(res.overshoot_pct - _overshoot_pct(0.3)) <= 0.5
    assert res.success is True


def test_downward_step_same_overshoot():
    t = _t(6.0)
    up = m.segment_metrics(t, _second_order(t), 10.0, 5.0)
    # Same response mirrored: from +3 down to -7.
    down = m.segment_metrics(t, 3.0 - _second_order(t), -7.0, 5.0)
    assert abs(down.overshoot_pct - _overshoot_pct(0.3)) <= 0.5
    assert down.overshoot_pct == pytest.approx(up.overshoot_pct)
    assert down.rise_time_s == pytest.approx(up.rise_time_s)
    assert down.settling_time_s == pytest.approx(up.settling_time_s)


def test_undershoot_is_not_overshoot():
    # A response that stops short of the setpoint has no overshoot.
    t = _t(5.0)
    y = _first_order(t, r=8.0)
    res = m.segment_metrics(t, y, 10.0, 5.0)
    assert res.overshoot_pct == 0.0


def test_ninety_percent_never_reached_gives_nan_rise():
    t = _t(5.0)
    y = _first_order(t, r=8.0)  # tops out at 80 % of the way to 10
    res = m.segment_metrics(t, y, 10.0, 5.0)
    assert math.isnan(res.rise_time_s)


# --------------------------------------------------------------------------- failures & edges


def test_never_settles():
    # 10.5 s of a 0.5 Hz sine ends near a crest, i.e. 20 away from the setpoint.
    t = _t(10.5)
    sp = 3.0
    y = sp + 20.0 * np.sin(2.0 * math.pi * 0.5 * t)
    res = m.segment_metrics(t, y, sp, 5.0)
    assert res.success is False
    assert math.isnan(res.settling_time_s)


def _in_band_run(n_in, start=50, n_total=500):
    t = _t(n_total * DT)
    y = np.full(n_total, 10.0)  # error 10, outside a band of 5
    y[start : start + n_in] = 0.0
    return t, y


def test_success_99_samples_fails():
    t, y = _in_band_run(99)
    assert m.segment_metrics(t, y, 0.0, 5.0).success is False


def test_success_100_samples_passes():
    t, y = _in_band_run(100)
    assert m.segment_metrics(t, y, 0.0, 5.0).success is True


def test_success_run_ending_at_segment_end_counts():
    t, y = _in_band_run(100, start=400, n_total=500)
    res = m.segment_metrics(t, y, 0.0, 5.0)
    assert res.success is True
    assert res.settling_time_s == pytest.approx(4.0)


def test_success_hold_scales_with_dt():
    # At dt = 0.02 s, 1 s is 50 samples.
    n = 300
    t = 0.02 * np.arange(n)
    y = np.full(n, 10.0)
    y[10:59] = 0.0
    assert m.segment_metrics(t, y, 0.0, 5.0).success is False
    y[10:60] = 0.0
    assert m.segment_metrics(t, y, 0.0, 5.0).success is True


def test_settling_counts_from_last_entry():
    # In band 1.0-2.0 s, out again 2.0-2.5 s, in for good from 2.5 s.
    t = _t(5.0)
    y = np.full(t.size, 10.0)
    y[100:200] = 0.0
    y[250:] = 0.0
    res = m.segment_metrics(t, y, 0.0, 5.0)
    assert res.settling_time_s == pytest.approx(2.5)


def test_underdamped_leaves_band_settles_later():
    # Band 2 < 3.7 overshoot: the response enters the band, overshoots out of it, returns.
    t = _t(6.0)
    y = _second_order(t)
    res = m.segment_metrics(t, y, 10.0, 2.0)
    first_entry_s = t[np.flatnonzero(np.abs(y - 10.0) <= 2.0)[0]]
    assert res.settling_time_s > first_entry_s + 0.2
    assert np.all(np.abs(y[t >= res.settling_time_s - 1e-9] - 10.0) <= 2.0)
    assert abs(y[round(res.settling_time_s / DT) - 1] - 10.0) > 2.0


def test_band_edge_is_inside():
    t = _t(2.0)
    y = np.full(t.size, 5.0)
    res = m.segment_metrics(t, y, 0.0, 5.0)
    assert res.success is True
    assert res.settling_time_s == 0.0


def test_initial_error_inside_band():
    t = _t(3.0)
    y = 9.0 + 0.5 * (1.0 - np.exp(-t / 0.2))  # starts 1 away from setpoint 10, band 5
    res = m.segment_metrics(t, y, 10.0, 5.0)
    assert math.isnan(res.rise_time_s)    # not a step: the error starts inside the band
    assert math.isnan(res.overshoot_pct)  # no percentage of a step smaller than the band
    assert res.overshoot == 0.0           # in units still defined: it never crosses the setpoint
    assert res.step == pytest.approx(1.0)
    assert res.settling_time_s == 0.0
    assert not res.transient
    assert res.success is True


def test_time_varying_setpoint():
    t = _t(5.0)
    sp = 10.0 * np.sin(t)
    y = sp + 1.0
    y[:50] = 30.0  # starts far away, then tracks
    res = m.segment_metrics(t, y, sp, 5.0)
    assert math.isnan(res.rise_time_s)
    assert math.isnan(res.overshoot_pct) and math.isnan(res.overshoot) and math.isnan(res.step)
    assert res.settling_time_s == pytest.approx(0.5)
    assert res.success is True


def test_bad_shapes_raise():
    with pytest.raises(ValueError):
        m.segment_metrics(np.arange(3) * DT, np.zeros(4), 0.0, 5.0)
    with pytest.raises(ValueError):
        m.segment_metrics(np.array([]), np.array([]), 0.0, 5.0)


# --------------------------------------------------------------------------- channel_metrics


def test_channel_metrics_two_segments():
    tau_s = 0.5
    n = 400
    t = _t(2 * n * DT)
    tl = _t(n * DT)  # local time within a segment
    y = np.concatenate([_first_order(tl, 10.0, tau_s), 10.0 - _first_order(tl, 20.0, tau_s)])
    sp = np.concatenate([np.full(n, 10.0), np.full(n, -10.0)])
    segs = m.channel_metrics(t, y, sp, [0, n], 5.0)
    assert len(segs) == 2
    assert all(isinstance(s, m.SegmentMetrics) for s in segs)
    # Segment 1: 0 -> 10, settles at tau ln 2.  Segment 2: 10 -> -10, settles at tau ln 4.
    assert abs(segs[0].settling_time_s - tau_s * math.log(2.0)) <= DT
    assert abs(segs[1].settling_time_s - tau_s * math.log(4.0)) <= DT
    assert abs(segs[0].rise_time_s - tau_s * math.log(9.0)) <= DT
    assert abs(segs[1].rise_time_s - tau_s * math.log(9.0)) <= DT
    assert segs[0].overshoot_pct == 0.0 and segs[1].overshoot_pct == 0.0
    assert segs[0].success and segs[1].success


def test_channel_metrics_rejects_bad_starts():
    t = _t(1.0)
    y = np.zeros(t.size)
    with pytest.raises(ValueError):
        m.channel_metrics(t, y, 0.0, [10, 50], 5.0)
    with pytest.raises(ValueError):
        m.channel_metrics(t, y, 0.0, [0, 50, 50], 5.0)
    with pytest.raises(ValueError):
        m.channel_metrics(t, y, 0.0, [0, t.size], 5.0)


# --------------------------------------------------------------------------- control & rmse


def test_control_variation_known_sequence():
    actions = np.array([[0.0, 0.0], [0.5, -0.5], [0.5, 0.5]])
    # |diffs| sum: 0.5 + 0.5 + 0 + 1.0 = 2.0 over (3 - 1) * 0.01 s
    assert m.control_variation(actions, DT, min_duration_s=0.0) == pytest.approx(100.0)


def test_control_variation_short_and_constant():
    assert math.isnan(m.control_variation(np.zeros((1, 3)), DT, min_duration_s=0.0))
    assert math.isnan(m.control_variation(np.zeros((0, 3)), DT))
    assert m.control_variation(np.ones((150, 3)), DT) == 0.0


def test_control_variation_undefined_under_one_second():
    # One full-scale jump in a flight that ended after 0.05 s would read 40 /s.
    a = np.zeros((6, 1))
    a[3:] = 2.0
    assert math.isnan(m.control_variation(a, DT))
    a = np.zeros((101, 1))  # 100 steps = exactly 1 s: defined
    a[50:] = 1.0
    assert m.control_variation(a, DT) == pytest.approx(1.0)
    assert math.isnan(m.control_variation(a[:100], DT))  # 99 steps
    with pytest.raises(ValueError, match="dt_s"):
        m.control_variation(a, 0.0)


def test_control_variation_sine_rate():
    # a = sin(w t): mean |da/dt| over whole periods is 2 w / pi per channel.
    w = 2.0 * math.pi
    t = _t(10.0 + DT)
    a = np.stack([np.sin(w * t), np.sin(w * t)], axis=1)
    assert m.control_variation(a, DT) == pytest.approx(2 * 2 * w / math.pi, rel=1e-3)


def test_rmse_known_value():
    assert m.rmse([3.0, 4.0], 0.0) == pytest.approx(math.sqrt(12.5))
    assert m.rmse([1.0, -1.0, 1.0, -1.0], [0.0, 0.0, 0.0, 0.0]) == pytest.approx(1.0)
    assert m.rmse(np.full(10, 2.0), 2.0) == 0.0


# --------------------------------------------------------------------------- episodes


def _episode():
    n = 400
    t = _t(2 * n * DT)
    tl = _t(n * DT)
    step = _first_order(tl, 10.0)
    signals = {
        # Two step segments: both have rise/overshoot.
        "roll": np.concatenate([step, 10.0 - 2.0 * step]),
        # Second segment starts inside the band: rise undefined there.
        "pitch": np.concatenate([step, np.full(n, 10.0)]),
        # Never gets into the 2 m/s band in the second segment.
        "airspeed": np.full(2 * n, 20.0),
    }
    setpoints = {
        "roll": np.concatenate([np.full(n, 10.0), np.full(n, -10.0)]),
        "pitch": np.concatenate([np.full(n, 10.0), np.full(n, 11.0)]),
        "airspeed": np.concatenate([np.full(n, 20.0), np.full(n, 25.0)]),
    }
    actions = np.zeros((2 * n, 3))
    actions[n:, 0] = 1.0  # one jump of 1.0
    return t, signals, setpoints, [0, n], actions


def test_episode_summary_keys_and_values():
    t, signals, setpoints, starts, actions = _episode()
    s = m.episode_summary(t, signals, setpoints, starts, actions, DT)
    expected = {"success_all", "success_strict_all", "control_variation"}
    for c in m.CHANNELS:
        expected |= {f"success_{c}", f"success_strict_{c}", f"rise_time_s_{c}", f"settling_time_s_{c}",
                     f"overshoot_pct_{c}", f"overshoot_{c}", f"transient_segments_{c}", f"rmse_{c}"}
    assert set(s) == expected

    assert s["success_roll"] is True and s["success_pitch"] is True
    assert s["success_airspeed"] is False
    assert s["success_all"] is False and s["success_strict_all"] is False
    assert s["success_strict_roll"] is True and s["success_strict_pitch"] is True
    # Pitch: only the first segment is a step (the second starts 1 deg off, inside the band),
    # so every transient mean is that segment's value, settling time included.
    pitch = m.channel_metrics(t, signals["pitch"], setpoints["pitch"], starts, 5.0)
    assert math.isnan(pitch[1].rise_time_s) and pitch[1].settling_time_s == 0.0
    assert s["transient_segments_pitch"] == 1
    assert s["rise_time_s_pitch"] == pytest.approx(pitch[0].rise_time_s)
    assert s["settling_time_s_pitch"] == pytest.approx(pitch[0].settling_time_s)  # not dragged to 0 by segment 2
    # Roll: both segments are steps; mean of their settling times (tau ln 2 and tau ln 4).
    assert s["transient_segments_roll"] == 2
    assert abs(s["settling_time_s_roll"] - 0.5 * (0.5 * math.log(2) + 0.5 * math.log(4))) <= DT
    assert s["overshoot_roll"] == 0.0 and s["overshoot_pct_roll"] == 0.0
    # Airspeed: segment 1 is a zero step, segment 2 never gets near: nothing measured.
    assert s["transient_segments_airspeed"] == 0
    assert all(math.isnan(s[f"{f}_airspeed"]) for f in m.TRANSIENT_FIELDS)
    assert s["rmse_airspeed"] == pytest.approx(math.sqrt(0.5 * 25.0))
    assert s["control_variation"] == pytest.approx(1.0 / ((2 * 400 - 1) * DT))


def test_episode_that_ended_early_fails_both_successes():
    t, signals, setpoints, starts, actions = _episode()
    signals = {**signals, "airspeed": setpoints["airspeed"].copy()}  # now every channel succeeds
    flown = m.episode_summary(t, signals, setpoints, starts, actions, DT)
    assert flown["success_all"] is True and flown["success_strict_all"] is True
    cut = m.episode_summary(t, signals, setpoints, starts, actions, DT, ended_early=True)
    assert not any(cut[f"{kind}_{c}"] for kind in ("success", "success_strict") for c in (*m.CHANNELS, "all"))
    assert cut["rise_time_s_roll"] == flown["rise_time_s_roll"]  # measured as flown, but out of the means


def _summary(success, rise, settle=1.0, overshoot=10.0, rmse=1.0, cv=0.5, strict=None):
    strict = success if strict is None else strict
    s = {"success_all": all(success.values()), "success_strict_all": all(strict.values()), "control_variation": cv}
    for c in m.CHANNELS:
        s[f"success_{c}"] = success[c]
        s[f"success_strict_{c}"] = strict[c]
        measured = not math.isnan(rise[c])
        s[f"rise_time_s_{c}"] = rise[c]
        s[f"settling_time_s_{c}"] = settle if measured else math.nan
        s[f"overshoot_pct_{c}"] = overshoot if measured else math.nan
        s[f"overshoot_{c}"] = overshoot / 20.0 if measured else math.nan
        s[f"transient_segments_{c}"] = int(measured)
        s[f"rmse_{c}"] = rmse
    return s


def test_aggregate_averages_only_successful_episodes():
    """As Bøhn et al.'s evaluation code: rise/settle/overshoot and control variation over the
    episodes that succeeded on every channel; success and RMSE over all episodes."""
    nan = math.nan
    all_ok = {"roll": True, "pitch": True, "airspeed": True}
    pitch_failed = {"roll": True, "pitch": False, "airspeed": True}
    summaries = [
        _summary(all_ok, {"roll": 1.0, "pitch": 4.0, "airspeed": nan}, rmse=1.0, cv=0.2),
        _summary(pitch_failed, {"roll": 3.0, "pitch": 9.0, "airspeed": 2.0}, rmse=3.0, cv=0.4),
        _summary(all_ok, {"roll": 2.0, "pitch": 6.0, "airspeed": nan}, rmse=2.0, cv=0.6,
                 strict={"roll": True, "pitch": True, "airspeed": False}),
    ]
    agg = m.aggregate(summaries, {"timeout": 3})
    assert list(agg) == [
        "episodes", "success", "success_strict", "rise_time_s", "settling_time_s", "overshoot_pct", "overshoot",
        "means_over", "rmse", "control_variation", "terminations",
    ]
    assert agg["episodes"] == 3
    assert agg["success"] == pytest.approx({"roll": 1.0, "pitch": 2 / 3, "airspeed": 1.0, "all": 2 / 3})
    assert agg["success_strict"] == pytest.approx({"roll": 1.0, "pitch": 2 / 3, "airspeed": 2 / 3, "all": 1 / 3})
    assert agg["rise_time_s"]["roll"] == pytest.approx(1.5)  # episode 2 failed on pitch: its roll 3.0 is out too
    assert agg["rise_time_s"]["pitch"] == pytest.approx(5.0)
    assert agg["rise_time_s"]["airspeed"] is None  # no measured airspeed step among the successful episodes
    assert agg["settling_time_s"]["pitch"] == pytest.approx(1.0)
    assert agg["overshoot_pct"]["roll"] == pytest.approx(10.0)
    assert agg["overshoot"] == pytest.approx({"roll_deg": 0.5, "pitch_deg": 0.5, "airspeed_mps": None})
    assert agg["means_over"] == {"roll": 2, "pitch": 2, "airspeed": 0, "control_variation": 2}
    assert agg["rmse"] == pytest.approx({"roll_deg": 2.0, "pitch_deg": 2.0, "airspeed_mps": 2.0})
    assert agg["control_variation"] == pytest.approx(0.4)  # (0.2 + 0.6) / 2
    assert agg["terminations"] == {"timeout": 3}
    assert m.aggregate([_summary(pitch_failed, {"roll": 1.0, "pitch": 1.0, "airspeed": 1.0})])["rise_time_s"] == {
        "roll": None, "pitch": None, "airspeed": None}

    text = json.dumps(agg, allow_nan=False)  # raises on NaN / numpy scalars
    assert json.loads(text)["rise_time_s"]["airspeed"] is None


def test_aggregate_takes_rise_settle_overshoot_over_the_same_flights():
    """The contradiction of issue #8 (airspeed rise 1.80 s, settling 0.24 s): flights whose
    airspeed starts inside the band settle in 0 s but have no rise time. Their settling time
    must not enter the mean beside rise times taken over other flights."""
    n = 300
    t = _t(n * DT)
    y_step = _first_order(t, 10.0, 0.5)

    def flight(airspeed, airspeed_sp):
        signals = {"roll": y_step, "pitch": y_step, "airspeed": airspeed}
        setpoints = {"roll": 10.0, "pitch": 10.0, "airspeed": airspeed_sp}
        return m.episode_summary(t, signals, setpoints, [0], np.zeros((n - 1, 3)), DT)

    step = flight(20.0 + _first_order(t, 4.0, 0.5), 24.0)  # a 4 m/s step: rise and settle
    held = flight(np.full(n, 20.5), 20.0)                 # starts 0.5 m/s off, inside the 2 m/s band
    agg = m.aggregate([step] + [held] * 9)
    assert agg["success"]["all"] == 1.0
    assert agg["means_over"]["airspeed"] == 1 and agg["means_over"]["roll"] == 10
    assert agg["rise_time_s"]["airspeed"] == pytest.approx(0.5 * math.log(9.0), abs=DT)
    # 4 e^{-t/0.5} <= 2  <=>  t >= 0.5 ln 2; the nine held flights (settling 0 s) are left out.
    assert agg["settling_time_s"]["airspeed"] == pytest.approx(0.5 * math.log(2.0), abs=DT)
    assert agg["overshoot_pct"]["airspeed"] == 0.0 and agg["overshoot"]["airspeed_mps"] == 0.0


def test_aggregate_plain_python_types():
    t, signals, setpoints, starts, actions = _episode()
    s = m.episode_summary(t, signals, setpoints, starts, actions, DT)
    agg = m.aggregate([s, s])

    def walk(x):
        if isinstance(x, dict):
            for v in x.values():
                yield from walk(v)
        else:
            yield x

    for v in walk(agg):
        assert v is None or type(v) in (int, float), (v, type(v))
    assert agg["terminations"] == {}
    json.dumps(agg, allow_nan=False)


def test_aggregate_empty():
    agg = m.aggregate([])
    assert agg["episodes"] == 0
    assert agg["success"] == {"roll": None, "pitch": None, "airspeed": None, "all": None}
    assert agg["success_strict"] == {"roll": None, "pitch": None, "airspeed": None, "all": None}
    assert agg["rmse"] == {"roll_deg": None, "pitch_deg": None, "airspeed_mps": None}
    assert agg["means_over"] == {"roll": 0, "pitch": 0, "airspeed": 0, "control_variation": 0}
    assert agg["control_variation"] is None
    json.dumps(agg, allow_nan=False)


# --------------------------------------------------------------------------- overshoot of small steps


def test_overshoot_of_a_step_that_starts_inside_the_band():
    t = _t(3.0)
    y = 9.0 + 1.5 * (1.0 - np.exp(-t / 0.2))  # setpoint 10 from 9 (inside the 5 band), peaks at 10.5
    res = m.segment_metrics(t, y, 10.0, 5.0)
    assert math.isnan(res.rise_time_s)
    assert math.isnan(res.overshoot_pct)  # was 50 %: a percentage of a step inside the band
    assert res.overshoot == pytest.approx(0.5, abs=0.01)


def test_tiny_airspeed_step_reads_in_mps_not_in_per_cent():
    # The 500 % of docs/RESULTS.md: a 0.2 m/s step that ends 1 m/s past its setpoint.
    t = _t(5.0)
    y = 20.0 + 1.2 * (1.0 - np.exp(-t / 0.3))
    res = m.segment_metrics(t, y, 20.2, 2.0)
    assert math.isnan(res.overshoot_pct) and math.isnan(res.rise_time_s)
    assert res.overshoot == pytest.approx(1.0, abs=0.01)
    assert res.success and res.success_strict


def test_zero_step_has_no_overshoot_direction():
    t = _t(2.0)
    y = 20.0 + 0.5 * np.sin(2 * math.pi * t)
    res = m.segment_metrics(t, y, 20.0, 2.0)
    assert res.step == 0.0
    assert math.isnan(res.overshoot) and math.isnan(res.overshoot_pct) and math.isnan(res.rise_time_s)
    assert res.settling_time_s == 0.0 and res.success_strict


def test_step_just_over_the_band_has_bounded_percentage():
    # |step| = 2.001 > band 2: the percentage is defined and at most 100 * overshoot / band.
    t = _t(5.0)
    y = np.full(t.size, 22.001 + 3.0)
    y[0] = 20.0
    res = m.segment_metrics(t, y, 22.001, 2.0)
    assert res.overshoot == pytest.approx(3.0)
    assert res.overshoot_pct == pytest.approx(100 * 3.0 / 2.001)
    assert res.overshoot_pct <= 100 * res.overshoot / 2.0


# --------------------------------------------------------------------------- strict success


def test_passing_through_the_band_is_not_strict_success():
    # Airspeed accelerating at 1.5 m/s^2 from 15 through a 20 m/s setpoint: 2.7 s inside the
    # 2 m/s band on the way, none at the end.
    t = _t(10.0)
    y = 15.0 + 1.5 * t
    res = m.segment_metrics(t, y, 20.0, 2.0)
    assert res.success is True
    assert res.success_strict is False
    assert math.isnan(res.settling_time_s)
    assert not res.transient


def test_strict_success_needs_the_whole_last_second():
    t, y = _in_band_run(100, start=400, n_total=500)  # in band exactly over the last 100 samples
    assert m.segment_metrics(t, y, 0.0, 5.0).success_strict is True
    t, y = _in_band_run(99, start=401, n_total=500)
    assert m.segment_metrics(t, y, 0.0, 5.0).success_strict is False
    t, y = _in_band_run(150, start=300, n_total=500)  # held 1.5 s, but left the band 0.5 s before the end
    res = m.segment_metrics(t, y, 0.0, 5.0)
    assert res.success is True and res.success_strict is False


def test_segment_shorter_than_the_hold_cannot_succeed():
    t = _t(0.5)
    y = np.zeros(t.size)
    res = m.segment_metrics(t, y, 0.0, 5.0)
    assert res.success is False and res.success_strict is False
    one = m.segment_metrics([0.0], [0.0], 0.0, 5.0)
    assert one.success is False and one.success_strict is False


def test_strict_success_per_segment_of_a_channel():
    n = 300
    t = _t(2 * n * DT)
    y = np.concatenate([np.zeros(n), np.linspace(0.0, 20.0, n)])  # holds, then ramps through the band
    segs = m.channel_metrics(t, y, np.concatenate([np.zeros(n), np.full(n, 8.0)]), [0, n], 5.0)
    assert [s.success_strict for s in segs] == [True, False]
    assert [s.success for s in segs] == [True, True]


# --------------------------------------------------------------------------- bad samples and magnitudes


def test_non_finite_samples_are_out_of_band_and_never_a_maximum():
    t = _t(3.0)
    y = _first_order(t, 10.0, 0.3)
    y[150] = np.inf
    y[160] = np.nan
    res = m.segment_metrics(t, y, 10.0, 5.0)
    assert math.isfinite(res.overshoot) and res.overshoot == 0.0
    assert res.settling_time_s == pytest.approx(1.61)  # re-enters after the NaN at 1.60 s
    assert res.success and res.success_strict
    y[-1] = np.nan
    res = m.segment_metrics(t, y, 10.0, 5.0)
    assert math.isnan(res.settling_time_s) and res.success_strict is False
    y[0] = np.nan
    res = m.segment_metrics(t, y, 10.0, 5.0)
    assert math.isnan(res.step) and math.isnan(res.overshoot_pct)
    assert math.isnan(m.rmse([1.0, np.inf], 0.0)) and math.isnan(m.rmse([1.0, np.nan], 0.0))


def test_bad_band_raises():
    with pytest.raises(ValueError, match="band"):
        m.segment_metrics(_t(1.0), np.zeros(100), 0.0, 0.0)


def test_no_metric_exceeds_its_physical_bound_on_random_flights():
    """Adversarial random segments (tiny and zero steps, short segments, noise, NaN samples):
    every metric stays within what the signal itself allows."""
    rng = np.random.default_rng(8)
    for _ in range(400):
        n = int(rng.integers(1, 400))
        t = _t(n * DT)
        band = float(rng.choice([2.0, 5.0]))
        sp = float(rng.uniform(-10, 10))
        y0 = sp - float(rng.choice([0.0, 1e-9, rng.uniform(-3 * band, 3 * band)]))
        y = y0 + (sp - y0) * (1 - np.exp(-t / rng.uniform(0.05, 2))) + rng.normal(0, rng.uniform(0, band), n)
        if rng.random() < 0.2:
            y[rng.integers(0, n)] = rng.choice([np.nan, np.inf, -np.inf])
        res = m.segment_metrics(t, y, sp, band)
        duration_s = t[-1] - t[0]
        finite = y[np.isfinite(y)]
        worst = float(np.max(np.abs(finite - sp))) if finite.size else 0.0
        assert not res.rise_time_s > duration_s and not res.settling_time_s > duration_s
        assert not res.overshoot > worst + 1e-12
        assert not res.overshoot_pct > 100.0 * worst / band + 1e-9
        assert math.isnan(res.overshoot_pct) or abs(res.step) > band
        actions = rng.uniform(-1, 1, size=(n, 3))
        cv = m.control_variation(actions, DT)
        assert math.isnan(cv) or cv <= 2 * 3 / DT  # full-scale swings on 3 channels every step
        assert math.isnan(cv) == (n - 1 < 100)


# --------------------------------------------------------------------------- feasibility


def _holds(pitch_deg, airspeed_mps):
    # A made-up envelope: pitch within [-3, 6] deg holds at 18-22 m/s, nothing else.
    return 18.0 <= airspeed_mps <= 22.0 and -3.0 <= pitch_deg <= 6.0


def test_segment_feasibility_per_segment():
    pitch = np.array([0.0] * 100 + [-10.0] * 100 + [5.0] * 100)
    airspeed = np.array([20.0] * 100 + [20.0] * 100 + [23.0] * 100)
    assert m.segment_feasibility(pitch, airspeed, [0, 100, 200], _holds) == (True, False, False)
    assert m.segment_feasibility(pitch[:100], airspeed[:100], [0], _holds) == (True,)


def test_segment_feasibility_checks_a_moving_setpoint_at_every_sample():
    t = _t(8.0)
    airspeed = np.full(t.size, 20.0)
    assert m.segment_feasibility(5.0 * np.sin(t), airspeed, [0], _holds) == (False,)  # dips below -3
    assert m.segment_feasibility(2.0 * np.sin(t), airspeed, [0], _holds) == (True,)


def test_segment_feasibility_rejects_bad_starts():
    with pytest.raises(ValueError, match="segment_starts"):
        m.segment_feasibility(np.zeros(10), np.zeros(10), [0, 10], _holds)


def test_aggregate_success_over_feasible_flights():
    ok = {"roll": True, "pitch": True, "airspeed": True}
    airspeed_failed = {"roll": True, "pitch": True, "airspeed": False}
    nan3 = {c: math.nan for c in m.CHANNELS}
    summaries = [_summary(ok, nan3), _summary(airspeed_failed, nan3), _summary(ok, nan3, strict=airspeed_failed),
                 _summary(airspeed_failed, nan3)]
    for s, infeasible in zip(summaries, (0, 0, 0, 2)):
        s["infeasible_segments"] = infeasible
    agg = m.aggregate(summaries)
    assert list(agg)[:7] == ["episodes", "success", "success_strict", "success_feasible", "success_strict_feasible",
                             "feasible_flights", "infeasible_segments"]
    assert agg["success"]["all"] == 0.5
    assert agg["success_feasible"] == pytest.approx({"roll": 1.0, "pitch": 1.0, "airspeed": 2 / 3, "all": 2 / 3})
    assert agg["success_strict_feasible"]["all"] == pytest.approx(1 / 3)
    assert (agg["feasible_flights"], agg["infeasible_segments"]) == (3, 2)
    for s in summaries:
        s["infeasible_segments"] = 1
    none = m.aggregate(summaries)
    assert none["feasible_flights"] == 0 and none["success_feasible"]["all"] is None
    assert "success_feasible" not in m.aggregate([_summary(ok, nan3)])  # not labelled: no feasibility keys
