"""FlightGear live: JSBSim's own FLIGHTGEAR output received over UDP on localhost from real flights."""
import json
import socket

import numpy as np
import pytest

from fwexp import cli, config
from fwexp.cli import main
from fwexp.envs import make_env
from fwexp.eval import flightgear, rollout
from fwexp.eval.scenarios import Scenario
from test_evaluate import FACTORY, FLIGHTS, MAKE

TURN = Scenario(name="turn", duration_s=2.0, setpoints=({"t_s": 0.0, "roll_deg": 25.0, "pitch_deg": 4.0},))


@pytest.fixture
def receiver():
    """A UDP socket on a free localhost port, and a function draining what reached it."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)  # a bound on the wait for the first packet, not a timing assertion

    def drain():
        packets = [sock.recv(4096)]
        sock.setblocking(False)
        try:
            while True:
                packets.append(sock.recv(4096))
        except BlockingIOError:
            pass
        finally:
            sock.settimeout(2.0)
        return [flightgear.decode(p) for p in packets]

    yield sock.getsockname()[1], drain
    sock.close()


def test_a_flight_streams_fgnetfdm_packets_whose_attitude_is_the_flights(receiver, tmp_path):
    port, drain = receiver
    directive = flightgear.output_directive("127.0.0.1", port, tmp_path / "fg.xml")
    env = make_env(config.env_kwargs(cli.compose_config("evaluate", [])), episode_s=TURN.duration_s,
                   jsbsim_outputs=[str(directive)])
    result = rollout.fly(env, MAKE(env), TURN, seed=1, poses=True)
    env.close()
    got = drain()
    names = list(result.state_names)
    roll, pitch = result.states[:, names.index("roll_deg")], result.states[:, names.index("pitch_deg")]
    # 50 packets a second of a 2 s flight (and a few of its start); each carries the attitude of a
    # sample of the flight, in order, to float32's precision
    flown = [g for g in got if abs(g["roll_deg"] - roll[0]) > 1e-3 or g is got[-1]]
    assert len(flown) >= TURN.duration_s * flightgear.RATE_HZ - 2
    j = 0
    for g in flown:
        match = j + int(np.argmin(np.abs(roll[j:] - g["roll_deg"]) + np.abs(pitch[j:] - g["pitch_deg"])))
        assert abs(roll[match] - g["roll_deg"]) < 1e-4 and abs(pitch[match] - g["pitch_deg"]) < 1e-4
        j = match
    assert roll.max() > 15.0 and max(g["roll_deg"] for g in got) > 15.0  # it banked, and the stream shows it
    pose = result.poses[j]
    assert got[-1]["lat_deg"] == pytest.approx(pose[1], abs=1e-9) and got[-1]["alt_m"] == pytest.approx(pose[2], abs=1e-3)


def test_decode_refuses_another_packet():
    with pytest.raises(ValueError, match="not an FGNetFDM packet: 8 bytes"):
        flightgear.decode(b"\x00" * 8)
    with pytest.raises(ValueError, match="FGNetFDM version 7, expected 24"):
        flightgear.decode((7).to_bytes(4, "big") + b"\x00" * 200)


def test_paced_waits_for_the_wall_clock_at_the_speed_asked(monkeypatch):
    now, slept = [100.0], []
    monkeypatch.setattr(flightgear.time, "monotonic", lambda: now[0])
    monkeypatch.setattr(flightgear.time, "sleep", lambda s: slept.append(s))

    class Still:
        def reset(self):
            pass

        def act(self, obs, info):
            return info["t_s"]

    for speed, expected in ((1.0, [1.0]), (2.0, [1.25 / 2 - 0.25]), (0.0, [])):
        slept.clear()
        paced = flightgear.Paced(Still(), speed)
        paced.reset()
        now[0] += 0.25  # a quarter second of wall clock went by (flying it)
        assert paced.act(None, {"t_s": 1.25}) == 1.25
        assert slept == pytest.approx(expected)


def test_evaluate_streams_its_flights_to_flightgear(receiver, tmp_path, capsys):
    port, drain = receiver
    flights = tmp_path / "three.json"
    flights.write_text(json.dumps(FLIGHTS))
    run = tmp_path / "run"
    argv = ["evaluate", f"eval.controller_factory={FACTORY}", "eval.label=prop", "eval.progress=false",
            f"hydra.run.dir={run}", f"eval.scenario_file={flights}", "eval.plots=0", "eval.episodes=2",
            f"eval.flightgear=127.0.0.1:{port}", "eval.flightgear_speed=0"]
    assert main(argv) == 0
    assert f"flightgear: streaming 2 flights of prop to 127.0.0.1:{port} (speed 0)" in capsys.readouterr().out
    assert f'port="{port}"' in (run / "flightgear.xml").read_text()
    got = drain()
    z = np.load(run / "trajectories.npz")
    roll = z["001/states"][:, list(z["state_names"]).index("roll_deg")]
    assert len(got) >= (2.0 + 1.5) * flightgear.RATE_HZ - 4  # both flights (2 s and 1.5 s)
    assert np.abs(roll - got[-1]["roll_deg"]).min() < 1e-4  # the last packet: a sample of the last flight


@pytest.mark.parametrize("value, message", [
    ("localhost", "eval.flightgear must be HOST:PORT, e.g. localhost:5550 (got 'localhost')"),
    ("localhost:99999", "eval.flightgear: port must be an integer in 1-65535 (got '99999')"),
    ("localhost:udp", "eval.flightgear: port must be an integer in 1-65535 (got 'udp')"),
    ("no-such-host.invalid:5550", "eval.flightgear: unknown host 'no-such-host.invalid' ("),
])
def test_a_bad_flightgear_address_is_one_line_and_leaves_no_run_dir(value, message, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["evaluate", f"eval.flightgear={value}", f"hydra.run.dir={run}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fwexp: error: evaluate: {message}") and "\n" not in err
    assert not run.exists()


def test_a_negative_speed_is_refused(tmp_path, capsys):
    assert main(["evaluate", "eval.flightgear_speed=-1", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    assert "eval.flightgear_speed must be >= 0" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
