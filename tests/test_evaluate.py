"""Tests for fwexp.evaluate: real JSBSim flights, shrunk to a few 2 s scenarios.

A small proportional controller of our own stands in for fwexp.controllers (it is reached
through ``eval.controller_factory``, as any user controller would be).
"""
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import functools

from fwexp import cli, config
from fwexp.envs.channels import SETPOINT_KEYS
from fwexp.eval import outputs, rollout
from fwexp.eval import metrics
from fwexp.cli import main
from fwexp.resources import CONF_DIR
from fwexp.eval.scenarios import Scenario

FACTORY = "test_evaluate:build_proportional"
METRICS_KEYS = ["controller", "aircraft", "wind", "scenarios", "perturb", "episodes", "success", "success_strict",
                "success_feasible", "success_strict_feasible", "feasible_flights", "infeasible_segments", "rise_time_s",
                "settling_time_s", "overshoot_pct", "overshoot", "means_over", "rmse", "control_variation",
                "terminations"]
FLIGHTS = {"scenarios": [
    {"name": "s1", "duration_s": 2.0,
     "initial": {"roll_deg": 10, "pitch_deg": 0, "airspeed_mps": 18, "p_dps": 0, "q_dps": 0, "r_dps": 0},
     "setpoints": [{"t_s": 0.0, "roll_deg": -15, "pitch_deg": 5, "airspeed_mps": 20},
                   {"t_s": 1.0, "roll_deg": 0, "pitch_deg": 0, "airspeed_mps": 18}]},
    {"name": "s2", "duration_s": 1.5, "initial": {"roll_deg": -20}, "setpoints": [{"t_s": 0.0, "roll_deg": 10}]},
    {"name": "s3", "duration_s": 2.0, "sines": {"roll_deg": {"amplitude": 10, "period_s": 2}}},
]}


class Proportional:
    """Trim plus proportional-derivative feedback on the env's info; enough to fly 2 s."""

    def __init__(self, env, gain=1.0):
        self.env, self.gain, self.trim = env.unwrapped, gain, None

    def reset(self):
        self.trim = self.env.action.copy()

    def act(self, observation, info):
        s, sp, k = info["state"], info["setpoint"], self.gain
        a = self.trim.copy()
        a[0] += k * (0.02 * (sp["roll_deg"] - s["roll_deg"]) - 0.005 * s["p_dps"])
        a[1] += k * (-0.03 * (sp["pitch_deg"] - s["pitch_deg"]) + 0.005 * s["q_dps"])
        a[2] += k * 0.3 * (sp["airspeed_mps"] - s["airspeed_mps"])
        return np.clip(a, -1.0, 1.0)


def build_proportional(controller_cfg, env):
    # a compared "controller" gets its own gain so overlays differ
    return Proportional(env, gain=0.5 if (controller_cfg or {}).get("half_gain") else 1.0)


MAKE = functools.partial(build_proportional, None)  # env -> controller, as rollout.fly_many takes it


def build_broken(controller_cfg, env):
    raise ValueError("controller.gain: must be > 0 (got -1)")


@pytest.fixture(scope="module")
def flights_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("flights") / "three.json"
    path.write_text(json.dumps(FLIGHTS))
    return path


def evaluate(out_dir, *overrides):
    argv = ["evaluate", f"eval.controller_factory={FACTORY}", "eval.label=prop", "eval.progress=false",
            f"hydra.run.dir={out_dir}", *overrides]
    assert main(argv) == 0
    return json.loads((Path(out_dir) / "metrics.json").read_text())


@pytest.fixture(scope="module")
def env_cfg():
    return config.env_kwargs(cli.compose_config("evaluate", ["wind=moderate"]))


def three(flights_file):
    from fwexp.eval.scenarios import load_file

    return load_file(flights_file)


# --------------------------------------------------------------------------- end to end


def test_evaluate_writes_metrics_csv_trajectories_plots(tmp_path, flights_file):
    row = evaluate(tmp_path, f"eval.scenario_file={flights_file}", "wind=moderate", "eval.workers=2")
    assert list(row) == METRICS_KEYS
    assert (row["controller"], row["aircraft"], row["wind"], row["scenarios"], row["episodes"]) == (
        "prop", "x8", "moderate", "three", 3)
    for key in ("success", "success_strict"):
        assert list(row[key]) == ["roll", "pitch", "airspeed", "all"]
    for key in ("rise_time_s", "settling_time_s", "overshoot_pct"):
        assert list(row[key]) == ["roll", "pitch", "airspeed"]
    for key in ("overshoot", "rmse"):
        assert list(row[key]) == ["roll_deg", "pitch_deg", "airspeed_mps"]
    assert list(row["means_over"]) == ["roll", "pitch", "airspeed", "control_variation"]
    assert all(0.0 <= v <= 1.0 for v in (*row["success"].values(), *row["success_strict"].values()))
    assert all(row["success_strict"][k] <= row["success"][k] for k in row["success"])  # holding implies passing
    assert list(row["success_feasible"]) == ["roll", "pitch", "airspeed", "all"]
    assert 0 <= row["feasible_flights"] <= 3 and row["infeasible_segments"] >= 3 - row["feasible_flights"]
    assert all(0 <= n <= row["episodes"] for n in row["means_over"].values())
    for c in ("roll", "pitch", "airspeed"):  # a mean over no flight is null, over some is a number
        assert (row["rise_time_s"][c] is None) == (row["means_over"][c] == 0)
    assert row["rmse"]["roll_deg"] > 0 and row["terminations"] == {}
    # averaged over the all-channel successes only (Bøhn): None when there is none
    assert (row["control_variation"] is None) == (row["success"]["all"] == 0.0)

    with open(tmp_path / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["scenario"], r["channel"]) for r in rows] == [
        (s, c) for s in ("s1", "s2", "s3") for c in ("roll", "pitch", "airspeed")]
    assert all(r["success_strict"] in ("0", "1") and r["unit"] in ("deg", "m/s") for r in rows)
    flags = {r["scenario"]: r["segments_feasible"] for r in rows}
    assert [len(flags[k].split(";")) for k in ("s1", "s2", "s3")] == [2, 1, 1]  # a flag per segment
    assert sum(f.count("0") for f in flags.values()) == row["infeasible_segments"]
    for r in rows:  # every number within what the flight allows (docs/METRICS.md)
        num = {k: float(r[k]) for k in ("rise_time_s", "settling_time_s", "overshoot_pct", "overshoot",
                                        "control_variation") if r[k] != ""}
        assert all(0.0 <= num.get(k, 0.0) <= 2.0 for k in ("rise_time_s", "settling_time_s"))  # flights of <= 2 s
        assert num.get("overshoot_pct", 0.0) <= 100.0 * num.get("overshoot", 0.0) / metrics.BAND[r["channel"]] + 1e-9
        assert num.get("control_variation", 0.0) <= 2 * 3 / 0.01
    # s3 tracks a roll sine: no step, so no transient metric and no percentage at all
    sine = rows[6]
    assert (sine["transient_segments"], sine["rise_time_s"], sine["overshoot_pct"], sine["overshoot"]) == ("0", "", "", "")

    z = np.load(tmp_path / "trajectories.npz")
    assert list(z["scenario"]) == ["s1", "s2", "s3"]
    t_s, states, setpoints, actions = (z[f"001/{k}"] for k in ("t_s", "states", "setpoints", "actions"))
    assert len(t_s) == 151 and t_s[-1] == pytest.approx(1.5)  # s2 flies its own 1.5 s
    assert states.shape == (151, len(z["state_names"])) and setpoints.shape == (151, 3)
    assert actions.shape == (150, len(z["action_names"])) and list(z["action_names"])[:3] == [
        "aileron", "elevator", "throttle"]
    assert states[0, list(z["state_names"]).index("roll_deg")] == pytest.approx(-20.0)
    assert setpoints[-1, 0] == 10.0

    plots = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert plots == ["000_s1.png", "001_s2.png", "002_s3.png"]
    assert all((tmp_path / "plots" / p).stat().st_size > 10_000 for p in plots)


def test_same_seed_same_numbers_other_seed_other_numbers(tmp_path, flights_file):
    common = (f"eval.scenario_file={flights_file}", "wind=moderate", "eval.workers=1")
    a = evaluate(tmp_path / "a", *common)
    b = evaluate(tmp_path / "b", *common)
    c = evaluate(tmp_path / "c", *common, "eval.seed=7")
    assert (tmp_path / "a" / "metrics.json").read_bytes() == (tmp_path / "b" / "metrics.json").read_bytes()
    assert a == b and a["rmse"] != c["rmse"]  # the wind seed reaches the turbulence


def test_results_do_not_depend_on_worker_count(env_cfg, flights_file):
    flights = three(flights_file)
    one = rollout.fly_many(env_cfg, MAKE, flights, workers=1, seed=3)
    two = rollout.fly_many(env_cfg, MAKE, flights, workers=2, seed=3)
    assert [r.index for r in two] == [0, 1, 2]
    for r1, r2 in zip(one, two):
        assert r1.wind_seed == r2.wind_seed
        np.testing.assert_array_equal(r1.states, r2.states)
        np.testing.assert_array_equal(r1.actions, r2.actions)
        assert json.dumps(r1.summary) == json.dumps(r2.summary)


def test_a_subsample_flies_as_in_the_full_set(env_cfg, flights_file):
    flights = three(flights_file)
    full = rollout.fly_many(env_cfg, MAKE, flights, workers=1, seed=0)
    last = rollout.fly_many(env_cfg, MAKE, flights[2:], workers=1, seed=0, indices=[2])
    np.testing.assert_array_equal(full[2].states, last[0].states)
    assert len({r.wind_seed for r in full}) == 3


def test_episodes_subsamples_a_bundled_set(tmp_path):
    row = evaluate(tmp_path, "scenarios=steps", "eval.episodes=2", "eval.plots=1")
    assert (row["scenarios"], row["episodes"]) == ("steps", 2)
    assert len(list((tmp_path / "plots").glob("*.png"))) == 1


def test_compare_overlays_a_second_controller(tmp_path, flights_file):
    evaluate(tmp_path, f"eval.scenario_file={flights_file}", "eval.compare=[pid]", "eval.plots=1")
    main_row = json.loads((tmp_path / "metrics.json").read_text())
    other = json.loads((tmp_path / "compare" / "pid" / "metrics.json").read_text())
    assert (main_row["controller"], other["controller"]) == ("prop", "pid")
    assert (tmp_path / "compare" / "pid" / "episodes.csv").is_file()
    assert [p.name for p in (tmp_path / "plots").glob("*.png")] == ["000_s1.png"]


def test_initial_keys_left_out_are_trimmed_level_flight(env_cfg):
    (r,) = rollout.fly_many(env_cfg, MAKE, [Scenario("lvl", 0.05, {"roll_deg": 12.0}, ({"t_s": 0.0},))])
    state = dict(zip(r.state_names, r.states[0]))
    assert state["roll_deg"] == pytest.approx(12.0)
    assert state["airspeed_mps"] == pytest.approx(20.0, abs=3.0)  # mid-range, up to the wind
    assert r.setpoints[0].tolist() == pytest.approx([0.0, state["pitch_deg"], 20.0], abs=1e-9)


def test_early_end_fails_every_channel():
    n = 300
    t_s = np.arange(n) * 0.01
    states = np.zeros((n, 3))  # perfect tracking of a zero setpoint ...
    r = rollout.EpisodeResult(0, "x", 1, "pitch_limit", t_s, states, np.zeros((n, 3)), np.zeros((n - 1, 3)), (0,),
                        state_names=SETPOINT_KEYS, action_names=("a", "e", "t"))
    ok = {**r.__dict__, "termination": None}
    assert rollout.summarise(rollout.EpisodeResult(**ok), 0.01)["success_all"] is True
    summary = rollout.summarise(r, 0.01)  # ... that ended early
    assert not any(summary[f"{kind}_{c}"] for kind in ("success", "success_strict") for c in (*metrics.CHANNELS, "all"))
    r.summary = summary
    row = outputs.metrics_row([r], controller="c")
    assert row["terminations"] == {"pitch_limit": 1} and row["success"]["all"] == 0.0


def test_bad_scenario_file_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"scenarios": [{"name": "s9", "duration_s": -3, "setpoints": []}]}))
    assert main(["evaluate", f"eval.scenario_file={bad}", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.json" in err and "'s9'" in err and "duration_s" in err
    assert not (tmp_path / "run").exists()  # refused before Hydra made a run directory


def test_unknown_controller_factory_exits_2(tmp_path, capsys, flights_file):
    assert main(["evaluate", f"eval.scenario_file={flights_file}", "eval.controller_factory=nowhere:build",
                 f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    assert "eval.controller_factory" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_wind_seed_is_stable():
    assert rollout.wind_seed(0, 0) == rollout.wind_seed(0, 0) != rollout.wind_seed(0, 1) != rollout.wind_seed(1, 0)
    assert math.isfinite(rollout.wind_seed(2**40, 99))


def test_controller_that_cannot_be_built_exits_2_with_its_message(tmp_path, capsys, flights_file):
    assert main(["evaluate", f"eval.scenario_file={flights_file}", "eval.controller_factory=test_evaluate:build_broken",
                 "eval.workers=2", "eval.progress=false", f"hydra.run.dir={tmp_path}"]) == 2
    assert capsys.readouterr().err.strip() == "fwexp: error: evaluate: controller.gain: must be > 0 (got -1)"


def test_the_real_pid_flies_through_build_controller(tmp_path):
    pytest.importorskip("fwexp.controllers")
    argv = ["evaluate", "controller=pid", "scenarios=paper_steps", "eval.episodes=1", "eval.plots=0",
            "eval.progress=false", f"hydra.run.dir={tmp_path}"]
    assert main(argv) == 0
    row = json.loads((tmp_path / "metrics.json").read_text())
    assert (row["controller"], row["episodes"], row["terminations"]) == ("pid", 1, {})
    assert row["success"]["roll"] == 1.0  # 0 -> 20 -> -20 -> 0 deg in calm air


def test_summary_table_prints_both_successes_units_and_counts():
    n = 300
    t_s = np.arange(n) * 0.01
    roll = 10.0 * (1.0 - np.exp(-t_s / 0.3))  # a 10 deg roll step; pitch held; airspeed passes through
    states = np.stack([roll, np.zeros(n), 15.0 + 2.0 * t_s], axis=1)
    r = rollout.EpisodeResult(0, "x", 1, None, t_s, states, np.tile([10.0, 0.0, 18.0], (n, 1)), np.zeros((n - 1, 3)),
                              (0,), state_names=SETPOINT_KEYS, action_names=("a", "e", "t"))
    r.summary = rollout.summarise(r, 0.01)
    row = outputs.metrics_row([r], controller="c", aircraft="x8", wind="calm", scenarios="s")
    assert row["success"]["airspeed"] == 1.0 and row["success_strict"]["airspeed"] == 0.0
    lines = outputs.summary_table(row).splitlines()
    assert lines[1].split() == ["channel", "success", "strict", "rise_s", "settle_s", "overshoot%", "overshoot",
                                "rmse", "over"]
    assert lines[4].split()[:3] == ["airspeed", "100.0%", "0.0%"]
    assert lines[5].split()[:3] == ["all", "100.0%", "0.0%"]
    roll, pitch = lines[2].split(), lines[3].split()
    assert roll[-1] == "1" and float(roll[3]) == pytest.approx(0.3 * math.log(9.0), abs=0.01)  # rise over 1 flight
    assert pitch[-1] == "0" and pitch[3:7] == ["-", "-", "-", "-"]  # no pitch step: no mean, shown as -


def _setpoint_flight(segments, n=100):
    """A flight of zeros whose setpoint rows follow ``segments`` [(roll, pitch, airspeed), ...]."""
    sp = np.concatenate([np.tile(seg, (n, 1)) for seg in segments]).astype(float)
    t_s = np.arange(len(sp)) * 0.01
    r = rollout.EpisodeResult(0, "x", 1, None, t_s, np.zeros((len(sp), 3)), sp, np.zeros((len(sp) - 1, 3)),
                              tuple(range(0, len(sp), n)), state_names=SETPOINT_KEYS, action_names=("a", "e", "t"))
    r.summary = rollout.summarise(r, 0.01)
    return r


def test_segments_are_labelled_from_the_envelope_at_their_bank():
    # X8 at 1000 m, 20 m/s: pitch -2.18..+13.8 deg holdable wings level, -2.08.. at 30 deg of bank
    # (docs/ENVELOPE.md); no pitch below -5 deg at any airspeed.
    mixed = _setpoint_flight([(0, 5, 20), (0, -10, 20), (0, -2.13, 20), (20, -2.13, 20)])
    holdable = _setpoint_flight([(0, 2, 20), (-10, 8, 18)])
    outputs.label_feasibility([mixed, holdable], "x8", 1000.0, 500)
    # roll 20 is checked up to 30 deg of bank, where -2.13 deg no longer holds
    assert mixed.summary["segments_feasible"] == (True, False, True, False)
    assert holdable.summary["segments_feasible"] == (True, True)
    row = outputs.metrics_row([mixed, holdable], controller="c")
    assert (row["infeasible_segments"], row["feasible_flights"]) == (2, 1)
    assert row["success_feasible"]["all"] == (1.0 if holdable.summary["success_all"] else 0.0)
