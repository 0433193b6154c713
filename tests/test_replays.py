"""Replays of flown scenarios: Tacview ACMI files written from real JSBSim flights and read back."""
import functools
import json
from pathlib import Path

import numpy as np
import pytest

from fwexp import cli, config
from fwexp.cli import main
from fwexp.envs import make_env
from fwexp.eval import acmi, rollout
from fwexp.eval.scenarios import Scenario
from fwexp.sim.properties import POSE_NAMES
from fwexp.eval import replay_html
from test_evaluate import FACTORY, FLIGHTS, MAKE, build_proportional

TURN = Scenario(name="turn", duration_s=2.0, setpoints=({"t_s": 0.0, "roll_deg": 25.0, "pitch_deg": 4.0},))


@pytest.fixture(scope="module")
def flown():
    """The same turn flown by two controllers (the second with half the gains), poses recorded."""
    env = make_env(config.env_kwargs(cli.compose_config("evaluate", [])), episode_s=TURN.duration_s)
    half = functools.partial(build_proportional, {"half_gain": True})
    out = [(label, rollout.fly(env, make(env), TURN, seed=3, poses=True)) for label, make in (("full", MAKE), ("half", half))]
    env.close()
    return out


def test_a_flight_records_its_pose_at_every_sample(flown):
    flight = flown[0][1]
    assert flight.poses.shape == (len(flight.t_s), len(POSE_NAMES))
    lon, lat, alt = flight.poses[:, 0], flight.poses[:, 1], flight.poses[:, 2]
    assert np.all(np.isfinite(flight.poses))
    assert np.ptp(lon) + np.ptp(lat) > 1e-5  # it flew somewhere (18 m/s for 2 s: ~ 36 m, 3e-4 deg)
    assert abs(alt[0] - 1000.0) < 50.0  # flown at the task's 1000 m (above a field near sea level)
    heading = flight.poses[:, 3]
    assert heading[-1] != heading[0]  # banked 25 deg: it turns


def test_fly_without_poses_records_none():
    env = make_env(config.env_kwargs(cli.compose_config("evaluate", [])), episode_s=1.0)
    result = rollout.fly(env, MAKE(env), Scenario(name="s", duration_s=0.2, setpoints=({"t_s": 0.0},)), seed=0)
    env.close()
    assert result.poses is None


def test_acmi_reads_back_equal_to_the_written_precision(flown, tmp_path):
    path = acmi.write(flown, tmp_path / "turn.acmi", title="full vs half — turn\nx8", aircraft="x8")
    back = acmi.read(path)
    assert back["global"]["Title"] == "full vs half — turn"
    assert back["global"]["Comments"] == "full vs half — turn\nx8"  # an escaped line end
    assert len(back["objects"]) == 2
    d = acmi.DECIMALS
    for k, (label, flight) in enumerate(flown):
        obj = back["objects"][f"{acmi.FIRST_ID + k:x}"]
        assert (obj["props"]["Pilot"], obj["props"]["Name"], obj["props"]["Type"]) == (label, "x8", "Air+FixedWing")
        np.testing.assert_allclose(obj["t_s"], flight.t_s, atol=0.5 * 10 ** -d["time"])
        names = list(flight.state_names)
        lat = flight.poses[:, 1]
        east_deg = k * acmi.SIDE_M / (acmi.M_PER_DEG_LAT * np.cos(np.radians(lat)))
        np.testing.assert_allclose(obj["T"][:, 0], flight.poses[:, 0] + east_deg, atol=0.6 * 10 ** -d["lonlat"], rtol=0)
        np.testing.assert_allclose(obj["T"][:, 1], lat, atol=0.6 * 10 ** -d["lonlat"], rtol=0)
        np.testing.assert_allclose(obj["T"][:, 2], flight.poses[:, 2], atol=0.5 * 10 ** -d["alt"], rtol=0)
        for j, name in ((3, "roll_deg"), (4, "pitch_deg")):
            np.testing.assert_allclose(obj["T"][:, j], flight.states[:, names.index(name)], atol=0.5 * 10 ** -d["angle"], rtol=0)
        np.testing.assert_allclose(obj["T"][:, 5], flight.poses[:, 3], atol=0.5 * 10 ** -d["angle"], rtol=0)
        np.testing.assert_allclose(obj["fields"]["TAS"], flight.states[:, names.index("airspeed_mps")], atol=0.005, rtol=0)
        for j, key in enumerate(acmi.SETPOINT_FIELDS):
            np.testing.assert_allclose(obj["fields"][key], flight.setpoints[:, j], atol=0.005, rtol=0)
        for c, channel in enumerate(flight.action_names):
            np.testing.assert_allclose(obj["fields"][f"Action_{channel}"], flight.actions[:, c], atol=0.5e-4, rtol=0)
    # the two controllers differ (half the gains), and fly side by side: SIDE_M apart to the east
    a, b = (back["objects"][f"{acmi.FIRST_ID + k:x}"]["T"] for k in range(2))
    assert not np.allclose(a[-1, 3], b[-1, 3], atol=0.5)
    assert back["objects"][f"{acmi.FIRST_ID + 1:x}"]["fields"]["SideOffsetEast"].tolist() == [acmi.SIDE_M]


def test_a_flight_without_poses_is_refused_by_name(flown, tmp_path):
    label, flight = flown[0]
    bare = rollout.EpisodeResult(**{**flight.__dict__, "poses": None})
    with pytest.raises(ValueError, match="^full: flight turn was flown without poses"):
        acmi.write([("full", bare)], tmp_path / "x.acmi")


def test_the_reader_refuses_another_file(tmp_path):
    (tmp_path / "x.acmi").write_text("FileType=text/csv\nFileVersion=2.2\n")
    with pytest.raises(ValueError, match="not an ACMI 2.x text file"):
        acmi.read(tmp_path / "x.acmi")


def evaluate(out_dir, *overrides):
    argv = ["evaluate", f"eval.controller_factory={FACTORY}", "eval.label=prop", "eval.progress=false",
            f"hydra.run.dir={out_dir}", *overrides]
    assert main(argv) == 0


def test_evaluate_writes_a_replay_of_the_first_n_flights_each_controller_in_it(tmp_path, capsys):
    flights = tmp_path / "three.json"
    flights.write_text(json.dumps(FLIGHTS))
    run = tmp_path / "run"
    evaluate(run, f"eval.scenario_file={flights}", "eval.compare=[pid]", "eval.plots=0", "eval.replays=2",
             "eval.workers=2")
    files = sorted(p.name for p in (run / "replays").iterdir())
    assert [f for f in files if f.endswith(".acmi")] == ["000_s1.acmi", "001_s2.acmi"]
    assert [f for f in files if f.endswith(".html")] == ["000_s1.html", "001_s2.html"]
    assert f"replays: {run / 'replays'} (000_s1.acmi, 000_s1.html, 001_s2.acmi, 001_s2.html)" in capsys.readouterr().out
    z = np.load(run / "trajectories.npz")
    back = acmi.read(run / "replays" / "001_s2.acmi")
    pilots = [o["props"]["Pilot"] for o in back["objects"].values()]
    assert pilots == ["prop", "pid"]
    prop = back["objects"][f"{acmi.FIRST_ID:x}"]
    names = list(z["state_names"])
    np.testing.assert_allclose(prop["t_s"], z["001/t_s"], atol=0.005)
    np.testing.assert_allclose(prop["T"][:, 3], z["001/states"][:, names.index("roll_deg")], atol=0.005)
    assert "prop vs pid" in back["global"]["Title"]


def test_evaluate_refuses_a_negative_replay_count(capsys):
    assert main(["evaluate", "eval.replays=-1"]) == 2
    assert capsys.readouterr().err.strip() == "fwexp: error: evaluate: eval.replays must be >= 0 (got -1)"


@pytest.mark.parametrize("multirun", [False, True])
def test_an_unwritable_run_dir_is_one_line_naming_the_key_and_nothing_is_made(tmp_path, capsys, multirun):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    argv = ["evaluate", "eval.replays=1", f"{key}={blocker / 'run'}", *(["-m", "eval.seed=0,1"] if multirun else [])]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"fwexp: error: evaluate: {key}: cannot make {blocker / 'run'} ({blocker} is a file, not a folder)"
    assert blocker.read_text() == "not a folder\n"


def test_a_flight_ended_on_a_non_finite_state_is_replayed_up_to_it(flown, tmp_path):
    (label, good), (_, other) = flown
    states, poses = good.states.copy(), good.poses.copy()
    states[-3:, 0] = np.nan  # the env ends a flight on a non-finite state (non_finite): its last samples
    poses[-3:, 2] = np.inf
    broken = rollout.EpisodeResult(**{**good.__dict__, "states": states, "poses": poses, "termination": "non_finite"})
    n = len(good.t_s) - 3
    assert acmi.finite_samples(broken) == n and acmi.finite_samples(other) == len(other.t_s)
    back = acmi.read(acmi.write([("other", other), (label, broken)], tmp_path / "x.acmi"))
    obj = back["objects"][f"{acmi.FIRST_ID + 1:x}"]
    assert len(obj["t_s"]) == n and np.isfinite(obj["T"]).all()
    assert obj["removed_s"] == pytest.approx(good.t_s[n])  # it leaves the replay at its first non-finite sample
    assert len(back["objects"][f"{acmi.FIRST_ID:x}"]["t_s"]) == len(other.t_s)  # the other flies on
    data = replay_html.page_data([("other", other), (label, broken)], "t")
    assert len(data["flights"][1]["roll_deg"]) == n and len(data["flights"][1]["actions"]["aileron"]) == n - 1
    replay_html.write([(label, broken)], tmp_path / "x.html", "__DATA__ in a title")  # no NaN in the JSON: writes
    assert "__DATA__ in a title" in (tmp_path / "x.html").read_text()
