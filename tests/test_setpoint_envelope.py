"""The env's random setpoint draw and the flight envelope: ignore, resample, clamp."""
from __future__ import annotations

import pytest

from fwexp.envs import task
from fwexp.envs.attitude import AttitudeEnv
from fwexp.sim.envelope import envelope_for_roll

DRAWS = 150
RANGES = {"roll_deg": [-30.0, 30.0], "pitch_deg": [-30.0, 30.0], "airspeed_mps": None}  # Table I


def draws(mode: str, margin_deg: float = 1.0, seed: int = 0) -> tuple[AttitudeEnv, list]:
    env = AttitudeEnv(setpoint={**RANGES, "envelope": mode, "margin_deg": margin_deg})
    out = []
    for i in range(DRAWS):
        env.reset(seed=seed + i)
        out.append(list(env.setpoint))
    return env, out


@pytest.fixture(scope="module")
def x8_envelope():
    return envelope_for_roll("x8", 1000.0, 500, 30.0)


@pytest.fixture(scope="module")
def ignored():
    return draws("ignore")[1]


def test_ignore_draws_independently_and_most_table1_pairs_are_unholdable(ignored, x8_envelope):
    outside = sum(not x8_envelope.holds(p, v) for _, p, v in ignored) / DRAWS
    assert 0.6 < outside < 0.9  # the ranges, not the envelope, decide
    assert min(p for _, p, _ in ignored) < -20 and max(p for _, p, _ in ignored) > 20


def test_resample_draws_only_holdable_pairs(ignored, x8_envelope):
    env, drawn = draws("resample", margin_deg=1.0)
    assert env.task.envelope is not None
    assert all(x8_envelope.holds(p, v, margin_deg=1.0) for _, p, v in drawn)
    assert all(-30 <= r <= 30 for r, _, _ in drawn) and len({round(p, 6) for _, p, _ in drawn}) == DRAWS
    assert drawn != ignored


def test_clamp_keeps_the_draw_and_moves_only_the_airspeed(ignored, x8_envelope):
    _, clamped = draws("clamp", margin_deg=1.0)
    for (r0, p0, v0), (r, p, v) in zip(ignored, clamped):
        assert (r, p) == (r0, p0)  # the same seed draws the same roll and pitch
        assert v == pytest.approx(x8_envelope.clamp_airspeed(p0, v0, 1.0))
        holdable_somewhere = any(x8_envelope.holds(p0, s, 1.0) for s in (15 + k * 0.05 for k in range(201)))
        assert x8_envelope.holds(p, v, 1.0) == holdable_somewhere
        if x8_envelope.holds(p0, v0, 1.0):
            assert v == v0


def test_reset_options_are_flown_as_given():
    env = AttitudeEnv(setpoint={**RANGES, "envelope": "resample", "margin_deg": 1.0})
    env.reset(seed=0, options={"setpoints": [{"t_s": 0.0, "roll_deg": 0.0, "pitch_deg": -20.0, "airspeed_mps": 15.0}]})
    assert env.setpoint == [0.0, -20.0, 15.0]


def test_the_envelope_is_computed_at_construction_not_in_reset(monkeypatch):
    env = AttitudeEnv(setpoint={**RANGES, "envelope": "resample", "margin_deg": 1.0})

    def fail(*args, **kwargs):
        raise AssertionError("envelope computed in reset")

    monkeypatch.setattr(task, "envelope_for_roll", fail)
    env.reset(seed=1)


def test_bad_setpoint_options_name_the_key():
    with pytest.raises(ValueError, match="setpoint.envelope: unknown 'sometimes'"):
        AttitudeEnv(setpoint={"envelope": "sometimes"})
    with pytest.raises(ValueError, match="setpoint.margin_deg"):
        AttitudeEnv(setpoint={"margin_deg": -1.0})
    with pytest.raises(ValueError, match="setpoint: no pitch"):
        AttitudeEnv(setpoint={"pitch_deg": [-30.0, -20.0], "envelope": "resample"})
