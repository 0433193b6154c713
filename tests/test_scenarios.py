"""Tests for fwexp.eval.scenarios: the JSON file format, its errors, and the bundled sets."""
import copy
import dataclasses
import json

import numpy as np
import pytest
import yaml

from fwexp.eval import scenarios as S
from fwexp.resources import CONF_DIR

X8_AIRSPEED_MPS = (15.0, 25.0)
EXAMPLE = {"scenarios": [{
    "name": "s1", "duration_s": 20.0,
    "initial": {"roll_deg": 10, "pitch_deg": 0, "airspeed_mps": 18, "p_dps": 0, "q_dps": 0, "r_dps": 0},
    "setpoints": [{"t_s": 0.0, "roll_deg": -15, "pitch_deg": 5, "airspeed_mps": 20},
                  {"t_s": 10.0, "roll_deg": 0, "pitch_deg": 0, "airspeed_mps": 18}]}]}


def bundled(name: str) -> list[S.Scenario]:
    spec = yaml.safe_load((CONF_DIR / "scenarios" / f"{name}.yaml").read_text())
    return S.generate(spec, X8_AIRSPEED_MPS, source=name)


def write(tmp_path, data, name="flights.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


# --------------------------------------------------------------------------- the file format


def test_example_file_maps_onto_reset_options(tmp_path):
    (s,) = S.load_file(write(tmp_path, EXAMPLE))
    assert (s.name, s.duration_s) == ("s1", 20.0)
    options = s.reset_options()
    assert options["initial"] == {"roll_deg": 10.0, "pitch_deg": 0.0, "airspeed_mps": 18.0,
                                  "p_dps": 0.0, "q_dps": 0.0, "r_dps": 0.0}
    assert [p["t_s"] for p in options["setpoints"]] == [0.0, 10.0]
    assert "sines" not in options


def test_missing_initial_and_sines_pass_through(tmp_path):
    data = {"scenarios": [{"name": "wave", "duration_s": 5,
                           "sines": {"roll_deg": {"amplitude": 10, "period_s": 4, "phase_deg": 90}}}]}
    (s,) = S.load_file(write(tmp_path, data))
    assert s.reset_options() == {"initial": {}, "sines": {"roll_deg": {"amplitude": 10.0, "period_s": 4.0,
                                                                     "phase_deg": 90.0}}}


def _bad(mutate):
    data = copy.deepcopy(EXAMPLE)
    mutate(data["scenarios"][0])
    return data


MALFORMED = {
    "missing duration": (_bad(lambda s: s.pop("duration_s")), "'s1'", "duration_s: missing"),
    "negative duration": (_bad(lambda s: s.update(duration_s=-1)), "'s1'", "duration_s: must be > 0"),
    "unknown field": (_bad(lambda s: s.update(wind="calm")), "'s1'", ": wind: unknown field"),
    "unknown initial": (_bad(lambda s: s["initial"].update(yaw_deg=3)), "'s1'", "initial.yaw_deg: unknown"),
    "non-numeric initial": (_bad(lambda s: s["initial"].update(roll_deg="ten")), "'s1'", "initial.roll_deg"),
    "boolean value": (_bad(lambda s: s["setpoints"][0].update(pitch_deg=True)), "'s1'", "setpoints[0].pitch_deg"),
    "setpoints not a list": (_bad(lambda s: s.update(setpoints={"t_s": 0})), "'s1'", "setpoints: must be a"),
    "empty setpoints": (_bad(lambda s: s.update(setpoints=[])), "'s1'", "setpoints: must be a non-empty list"),
    "t_s beyond duration": (_bad(lambda s: s["setpoints"][1].update(t_s=25.0)), "'s1'", "setpoints[1].t_s"),
    "t_s negative": (_bad(lambda s: s["setpoints"][0].update(t_s=-1.0)), "'s1'", "setpoints[0].t_s"),
    "t_s not increasing": (_bad(lambda s: s["setpoints"][1].update(t_s=0.0)), "'s1'", "setpoints[1].t_s"),
    "t_s missing": (_bad(lambda s: s["setpoints"][1].pop("t_s")), "'s1'", "setpoints[1].t_s: missing"),
    "unknown setpoint key": (_bad(lambda s: s["setpoints"][0].update(yaw=1)), "'s1'", "setpoints[0].yaw"),
    "both schedules": (_bad(lambda s: s.update(sines={"roll_deg": {"amplitude": 1, "period_s": 1}})), "'s1'",
                       "exactly one of"),
    "sine without period": (_bad(lambda s: (s.pop("setpoints"), s.update(sines={"roll_deg": {"amplitude": 1}}))),
                            "'s1'", "sines.roll_deg.period_s: missing"),
    "sine zero period": (_bad(lambda s: (s.pop("setpoints"), s.update(
        sines={"pitch_deg": {"amplitude": 1, "period_s": 0}}))), "'s1'", "sines.pitch_deg.period_s"),
    "no name": (_bad(lambda s: s.pop("name")), "'#0'", "name: must be a non-empty string"),
    "no scenarios list": ({"flights": []}, "", "scenarios: missing"),
    "scenarios not a list": ({"scenarios": {"name": "s1"}}, "", "scenarios: must be a non-empty list"),
    "duplicate names": ({"scenarios": EXAMPLE["scenarios"] * 2}, "'s1'", "used by more than one"),
}


@pytest.mark.parametrize("case", MALFORMED, ids=list(MALFORMED))
def test_malformed_file_fails_with_one_line_naming_file_scenario_field(tmp_path, case):
    data, scenario, field = MALFORMED[case]
    path = write(tmp_path, data)
    with pytest.raises(S.ScenarioError) as err:
        S.load_file(path)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert scenario in message and field in message, message


def test_bad_json_and_missing_file_name_the_file(tmp_path):
    path = write(tmp_path, '{"scenarios": [ {"name": "s1",, } ]}')
    with pytest.raises(S.ScenarioError, match=r"flights\.json: not valid JSON: .* line 1 column"):
        S.load_file(path)
    with pytest.raises(S.ScenarioError, match=r"nope\.json: cannot read"):
        S.load_file(tmp_path / "nope.json")
    assert isinstance(S.ScenarioError("x"), ValueError)


def test_written_file_reads_back(tmp_path):
    flights = bundled("paper_steps") + bundled("paper_sines") + bundled("steps")[:3]
    S.write_file(flights, tmp_path / "out.json")
    assert S.load_file(tmp_path / "out.json") == flights


# --------------------------------------------------------------------------- bundled sets


@pytest.mark.parametrize("name", [p.stem for p in sorted((CONF_DIR / "scenarios").glob("*.yaml"))])
def test_every_bundled_set_is_deterministic_and_valid(name):
    first, again = bundled(name), bundled(name)
    assert first == again and first
    assert len({s.name for s in first}) == len(first)
    parsed = S.parse({"scenarios": [s.to_dict() for s in first]}, name)  # passes the file checks
    assert parsed == [dataclasses.replace(s, wind_salt=0) for s in first]  # the salt is the set's (its YAML), not a flight's


def _arrays(flights):
    initial = {k: np.array([s.initial.get(k, 0.0) for s in flights]) for k in S.INITIAL_KEYS}
    target = {k: np.array([s.setpoints[0][k] for s in flights]) for k in S.SETPOINT_KEYS}
    return initial, target


def _within(x, lo, hi):
    return bool(np.all((x >= lo) & (x <= hi)))


def test_steps_set_is_bohns_test_set():
    flights = bundled("steps")
    assert len(flights) == 100 and {s.duration_s for s in flights} == {15.0}
    assert all(len(s.setpoints) == 1 and s.setpoints[0]["t_s"] == 0.0 for s in flights)
    initial, target = _arrays(flights)
    assert _within(initial["roll_deg"], -60, 60) and _within(initial["pitch_deg"], -25, 25)
    assert _within(initial["airspeed_mps"], *X8_AIRSPEED_MPS)
    assert np.ptp(initial["roll_deg"]) > 100 and np.ptp(initial["pitch_deg"]) > 40  # spans, not a corner
    assert _within(target["roll_deg"], -15, 15) and _within(target["pitch_deg"], -10, 10)
    assert _within(target["airspeed_mps"], *X8_AIRSPEED_MPS)
    assert _within(np.abs(target["airspeed_mps"] - initial["airspeed_mps"]), 0, 3.0 + 1e-9)


def test_table1_set_spans_table_one():
    flights = bundled("table1")
    initial, target = _arrays(flights)
    assert len(flights) == 100 and {s.duration_s for s in flights} == {20.0}
    assert _within(target["roll_deg"], -30, 30) and _within(target["pitch_deg"], -30, 30)
    assert _within(target["airspeed_mps"], *X8_AIRSPEED_MPS) and np.ptp(target["airspeed_mps"]) > 8
    for rate in ("p_dps", "q_dps", "r_dps"):
        assert _within(initial[rate], -30, 30) and np.ptp(initial[rate]) > 40


def test_tuning_set_is_not_the_test_set():
    tuning, steps = bundled("tuning"), bundled("steps")
    assert not {tuple(s.initial.items()) for s in tuning} & {tuple(s.initial.items()) for s in steps}


def test_random_steps_follow_the_aircraft_airspeed_range():
    spec = yaml.safe_load((CONF_DIR / "scenarios" / "steps.yaml").read_text())
    initial, target = _arrays(S.generate(spec, (30.0, 50.0)))
    assert _within(initial["airspeed_mps"], 30, 50) and _within(target["airspeed_mps"], 30, 50)


def test_paper_steps_schedule():
    flights = {s.name: s for s in bundled("paper_steps")}
    assert set(flights) == {"roll_steps", "pitch_steps", "airspeed_steps"}
    for s in flights.values():
        assert s.duration_s == 20.0 and s.initial == {"roll_deg": 0.0, "airspeed_mps": 20.0}
        assert [p["t_s"] for p in s.setpoints] == [0.0, 7.0, 14.0]
    assert [p["roll_deg"] for p in flights["roll_steps"].setpoints] == [20.0, -20.0, 0.0]
    assert [p["pitch_deg"] for p in flights["pitch_steps"].setpoints] == [10.0, -10.0, 0.0]
    assert [p["airspeed_mps"] for p in flights["airspeed_steps"].setpoints] == [23.0, 17.0, 20.0]
    assert all(set(p) == {"t_s", "roll_deg"} for p in flights["roll_steps"].setpoints)  # others hold level


def test_paper_sines():
    flights = {s.name: s for s in bundled("paper_sines")}
    assert set(flights) == {"roll_sine", "pitch_sine", "airspeed_sine", "all_sines"}
    assert set(flights["all_sines"].sines) == set(S.SETPOINT_KEYS)
    assert flights["roll_sine"].reset_options()["sines"] == {
        "roll_deg": {"amplitude": 20.0, "period_s": 10.0, "phase_deg": 0.0}}


@pytest.mark.parametrize("change, field", [
    ({"generator": "zigzag"}, "generator: unknown 'zigzag'"),
    ({"colour": "red"}, "steps.yaml: colour: unknown field"),
    ({"count": 0}, "count: must be an integer >= 1"),
    ({"seed": 1.5}, "seed: must be an integer"),
    ({"duration_s": -2.0}, "duration_s: must be > 0"),
    ({"initial": {"roll_deg": [10, -10]}}, "initial.roll_deg: min 10 > max -10"),
    ({"initial": {"yaw_deg": [0, 1]}}, "initial.yaw_deg: unknown field"),
    ({"setpoint": {"roll_deg": 5}}, "setpoint.roll_deg: must be [min, max]"),
    ({"setpoint": {"airspeed_mps": [15, 20], "airspeed_delta_mps": [-1, 1]}}, "not both"),
])
def test_bad_set_description_names_the_key(change, field):
    spec = {**yaml.safe_load((CONF_DIR / "scenarios" / "steps.yaml").read_text()), **change}
    with pytest.raises(S.ScenarioError) as err:
        S.generate(spec, X8_AIRSPEED_MPS, source="conf/scenarios/steps.yaml")
    assert str(err.value).startswith("conf/scenarios/steps.yaml: ") and field in str(err.value)
