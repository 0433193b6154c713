"""Tests for fwexp.controllers: the PID autopilot, the PPO policy controller and the factory."""
import math

import numpy as np
import pytest
import yaml

from fwexp.controllers import PIDController, PIDGains, PolicyController, build_controller
from fwexp.controllers.base import Controller
from fwexp.controllers.pid import LoopGains, PILoop, euler_to_body_rates, merge_gains
from fwexp.envs import AttitudeEnv
from fwexp.eval.metrics import BAND, segment_metrics
from fwexp.resources import CONF_DIR
from fwexp.sim.simulation import interp_columns, trim_table
from signing import sign

PID_CFG = yaml.safe_load((CONF_DIR / "controller" / "pid.yaml").read_text())
TRACKED = {"roll": "roll_deg", "pitch": "pitch_deg", "airspeed": "airspeed_mps"}


@pytest.fixture(scope="module")
def x8():
    return AttitudeEnv(aircraft="x8", wind="calm", episode_s=10.0)


@pytest.fixture(scope="module")
def c172p():
    return AttitudeEnv(aircraft="c172p", wind="calm", episode_s=16.0)


def fly(env, controller, initial, setpoints, seconds):
    """Fly one episode; per channel the state trace, the setpoint trace and the termination."""
    obs, info = env.reset(seed=0, options={"initial": initial, "setpoints": setpoints})
    controller.reset()
    states, targets, termination = [info["state"]], [info["setpoint"]], None
    for _ in range(int(round(seconds / env.dt_s))):
        action = controller.act(obs, info)
        assert env.action_space.contains(action)
        obs, _, terminated, _, info = env.step(action)
        states.append(info["state"])
        targets.append(info["setpoint"])
        if terminated:
            termination = info["termination"]
            break
    trace = {c: (np.array([s[k] for s in states]), np.array([t[k] for t in targets])) for c, k in TRACKED.items()}
    return trace, termination


def assert_tracks(trace, dt_s, max_settle_s, channels=TRACKED):
    """Each channel succeeds by the Bøhn band (1 s held) and has settled within max_settle_s."""
    for channel in channels:
        y, sp = trace[channel]
        m = segment_metrics(np.arange(len(y)) * dt_s, y, sp, BAND[channel])
        assert m.success, f"{channel} never held the band: last {y[-1]:.2f} vs setpoint {sp[-1]:.2f}"
        assert m.settling_time_s <= max_settle_s, f"{channel} settled only after {m.settling_time_s:.2f} s"


# --------------------------------------------------------------------------- PID on the X8
@pytest.mark.parametrize("step, channels", [
    ({"roll_deg": 15.0}, TRACKED),           # roll step, pitch and airspeed held
    ({"roll_deg": -15.0}, TRACKED),
    ({"pitch_deg": 10.0}, TRACKED),          # pitch up: needs negative (nose-up) elevator
    # 8 deg nose down is steeper than the X8's glide (L/D ~ 17): at idle it still speeds up,
    # so only the attitude is held.
    ({"pitch_deg": -8.0}, ("roll", "pitch")),
    ({"airspeed_mps": 23.0}, TRACKED),       # +3 m/s
    ({"airspeed_mps": 17.0}, TRACKED),       # -3 m/s
], ids=["roll+15", "roll-15", "pitch+10", "pitch-8", "airspeed+3", "airspeed-3"])
def test_pid_tracks_steps_on_x8(x8, step, channels):
    pid = build_controller(PID_CFG, x8)
    level = {"roll_deg": 0.0, "airspeed_mps": 20.0}
    trim_pitch_deg = trim_table(x8.aircraft, x8.sim_hz, x8.altitude_m).at(20.0).alpha_deg  # level flight
    setpoint = {"t_s": 0.0, "roll_deg": 0.0, "pitch_deg": trim_pitch_deg, "airspeed_mps": 20.0, **step}
    trace, termination = fly(x8, pid, level, [setpoint], 8.0)
    assert termination is None
    assert_tracks(trace, x8.dt_s, max_settle_s=6.0, channels=channels)


def test_pid_recovers_from_upset_on_x8(x8):
    pid = build_controller(PID_CFG, x8)
    upset = {"roll_deg": 55.0, "pitch_deg": 20.0, "airspeed_mps": 18.0}
    trace, termination = fly(x8, pid, upset, [{"t_s": 0.0, "roll_deg": -10.0, "pitch_deg": 3.0,
                                                "airspeed_mps": 19.0}], 10.0)
    assert termination is None
    assert_tracks(trace, x8.dt_s, max_settle_s=8.0)


def test_pid_flies_c172p_steps(c172p):
    pid = build_controller(PID_CFG, c172p)
    assert pid.gains.yaw.mode == "coordinated"
    level = {"roll_deg": 0.0, "airspeed_mps": 40.0}
    steps = [{"t_s": 0.0, "roll_deg": 20.0, "pitch_deg": 4.0, "airspeed_mps": 42.0},
             {"t_s": 8.0, "roll_deg": -15.0, "pitch_deg": 5.0, "airspeed_mps": 40.0}]
    obs, info = c172p.reset(seed=0, options={"initial": level, "setpoints": steps})
    pid.reset()
    t_s, errors, beta_deg = [], [], []
    for _ in range(int(16.0 / c172p.dt_s)):
        obs, _, terminated, _, info = c172p.step(pid.act(obs, info))
        assert not terminated, info["termination"]
        t_s.append(info["t_s"])
        errors.append([abs(e) for e in info["errors"].values()])
        beta_deg.append(abs(info["state"]["beta_deg"]))
    t_s, errors, beta_deg = np.array(t_s), np.array(errors), np.array(beta_deg)
    late = errors[((t_s > 7.0) & (t_s < 7.99)) | (t_s > 15.0)]  # the last second before each step ends
    assert late[:, 0].max() < BAND["roll"] and late[:, 1].max() < BAND["pitch"]
    assert late[:, 2].max() < BAND["airspeed"]
    # rudder at trim gives 6 deg of sideslip in the roll reversal and 1.6 deg in the steady turn
    steady_turn = (t_s > 3.0) & (t_s < 7.99)
    assert beta_deg[steady_turn].max() < 1.0, "turn coordination should hold the sideslip near zero"
    assert beta_deg.max() < 4.0, "turn coordination should limit the sideslip of roll reversals"


# --------------------------------------------------------------------------- PID internals
def test_the_scalar_interp_is_numpy_s_bit_for_bit(x8):
    table = trim_table(x8.aircraft, x8.sim_hz, x8.altitude_m)
    xs = table.airspeed_mps.tolist()
    rng = np.random.default_rng(0)
    points = [*rng.uniform(xs[0] - 3, xs[-1] + 3, 2000), *xs, xs[0] - 1e-12, xs[-1] + 1e-12, float("inf"), -float("inf")]
    for ys in (table.alpha_deg, *table.commands.values()):
        for x in points:
            assert interp_columns(float(x), xs, [ys.tolist()]) == [float(np.interp(x, table.airspeed_mps, ys))], x
    assert math.isnan(interp_columns(float("nan"), xs, [table.alpha_deg.tolist()])[0])


def test_the_table_s_columns_read_at_once_are_its_points(x8):
    table = trim_table(x8.aircraft, x8.sim_hz, x8.altitude_m)
    names = ("alpha_deg", *table.commands)
    columns = table.columns(*names)
    xs = table.airspeed_mps.tolist()
    for x in [*np.random.default_rng(1).uniform(xs[0] - 3, xs[-1] + 3, 500), *xs, float("inf"), -float("inf")]:
        point = table.at(x)
        assert table.values_at(x, columns) == [point.alpha_deg, *point.commands.values()], x
        assert point.alpha_deg == float(np.interp(x, table.airspeed_mps, table.alpha_deg)), x
    assert all(math.isnan(v) for v in table.values_at(float("nan"), columns))
    with pytest.raises(KeyError):
        table.columns("flaps")


def test_integrator_is_clamped_and_frozen_when_saturated():
    dt_s = 0.01
    clamp = PILoop(LoopGains(p=0.0, i=10.0, i_max=0.3), dt_s)
    for _ in range(1000):
        clamp(1.0, 0.0)
    assert clamp.integral == pytest.approx(0.3)  # clamp: never beyond i_max

    frozen = PILoop(LoopGains(p=2.0, i=1.0, i_max=100.0), dt_s)  # P alone saturates: the I must not wind up
    for _ in range(2000):
        out = frozen(1.0, 0.0)
    assert out == 1.0
    assert frozen.integral < 0.05
    # the error reverses: the output leaves the limit at once, not after unwinding 20 s of integral
    assert frozen(0.0, 0.4) < 0.0


def test_integrator_keeps_integrating_out_of_saturation():
    loop = PILoop(LoopGains(p=0.0, i=1.0, i_max=1.0), 0.01)
    for _ in range(100):
        loop(0.5, 0.0)
    assert loop.integral == pytest.approx(0.5)


def test_gains_scale_with_airspeed(x8):
    spec = {"roll": {"rate": {"p": 0.2, "i": 0.0, "ff": 0.0}}, "airspeed_ref_mps": 20.0}
    pid = PIDController(x8.aircraft, x8.dt_s, PIDGains.from_dict(spec), trim=None)
    assert pid.airspeed_scaler(20.0) == pytest.approx(1.0)
    assert pid.airspeed_scaler(10.0) == pytest.approx(20.0 / 15.0)  # clipped to the aircraft range
    # a roll-rate error with the attitude on its setpoint: P alone acts
    aileron = [_first_act(pid, _info(airspeed_mps=v, p_dps=-10.0))[0] for v in (16.0, 24.0)]
    assert aileron[0] / aileron[1] == pytest.approx((24.0 / 16.0) ** 2, rel=1e-6)  # dynamic pressure

    spec_ff = {"roll": {"tc_s": 0.5, "rate": {"p": 0.0, "i": 0.0, "ff": 0.2}}, "airspeed_ref_mps": 20.0}
    pid = PIDController(x8.aircraft, x8.dt_s, PIDGains.from_dict(spec_ff), trim=None)
    ff = [_first_act(pid, _info(airspeed_mps=v, roll_sp_deg=10.0))[0] for v in (16.0, 24.0)]
    assert ff[0] / ff[1] == pytest.approx(24.0 / 16.0, rel=1e-6)  # a steady rate needs deflection ~ 1/V


def test_euler_to_body_rates():
    # wings level: body rates are the Euler rates (plus the turn's yaw rate on r)
    assert euler_to_body_rates(0.1, 0.2, 0.3, 0.0, 0.0) == pytest.approx((0.1, 0.2, 0.3))
    # 90 deg bank: a pitch-angle rate is a yaw-axis body rate, the turn's yaw rate is pitch
    p, q, r = euler_to_body_rates(0.0, 0.2, 0.3, math.pi / 2, 0.0)
    assert (p, q, r) == pytest.approx((0.0, 0.3, -0.2))


def test_turn_compensation_pulls_the_nose_in_a_bank(x8):
    gains = PIDGains.from_dict(merge_gains(PID_CFG["gains"], "x8"))
    pid = PIDController(x8.aircraft, x8.dt_s, gains)
    _, q_sp, _ = pid.body_rate_setpoints(_info(roll_deg=30.0, roll_sp_deg=30.0)["state"],
                                         _info(roll_deg=30.0, roll_sp_deg=30.0)["setpoint"])
    expected = math.sin(math.radians(30)) * 9.80665 * math.tan(math.radians(30)) / 20.0
    assert q_sp == pytest.approx(expected, rel=1e-6)


def test_roll_error_takes_the_short_way_round_180():
    from fwexp.sim.aircraft import aircraft_spec

    # P alone on the roll rate, V = V_ref (scaler 1), wings-level pitch (p = phi_dot, no turn term)
    spec = {"roll": {"tc_s": 0.5, "rate_max_dps": 60.0, "rate": {"p": 0.2, "i": 0.0, "ff": 0.0}},
            "airspeed_ref_mps": 20.0}
    pid = PIDController(aircraft_spec("x8"), 0.01, PIDGains.from_dict(spec), trim=None)
    # roll 170, setpoint -170: 20 deg to the right across ±180 (not 340 to the left);
    # p_sp = 20 deg / 0.5 s = 40 deg/s (under the 60 deg/s limit); aileron = 0.2 * radians(40) = 0.13963
    right = _info(roll_deg=170.0, roll_sp_deg=-170.0)
    p_sp, _, _ = pid.body_rate_setpoints(right["state"], right["setpoint"])
    assert p_sp == pytest.approx(math.radians(40.0), rel=1e-9)
    assert _first_act(pid, right)[0] == pytest.approx(0.2 * math.radians(40.0), rel=1e-6)
    left = _info(roll_deg=-170.0, roll_sp_deg=170.0)  # the mirror: 20 deg to the left
    assert pid.body_rate_setpoints(left["state"], left["setpoint"])[0] == pytest.approx(-math.radians(40.0), rel=1e-9)
    assert _first_act(pid, left)[0] == pytest.approx(-0.2 * math.radians(40.0), rel=1e-6)


def test_euler_to_body_rates_at_a_pitch_and_a_bank():
    # phi 30, theta 20 deg; Euler rates 0.1, 0.2, 0.3 rad/s:
    # p = 0.1 - sin20 0.3 = 0.1 - 0.10261 = -0.00261; q = cos30 0.2 + sin30 cos20 0.3 = 0.17321 + 0.14095 = 0.31416;
    # r = -sin30 0.2 + cos30 cos20 0.3 = -0.1 + 0.24414 = 0.14414
    p, q, r = euler_to_body_rates(0.1, 0.2, 0.3, math.radians(30.0), math.radians(20.0))
    assert (p, q, r) == pytest.approx((-0.0026060, 0.3141590, 0.1441393), abs=1e-6)


def test_coordinated_yaw_rate_clips_the_bank_both_ways():
    from fwexp.controllers.pid import coordinated_yaw_rate

    # g tan(60) cos(20) / 20 = 9.80665 * 1.73205 * 0.93969 / 20 = 0.79806 rad/s: 70 deg of bank counts as 60
    for sign in (1.0, -1.0):
        rate = coordinated_yaw_rate(math.radians(70.0 * sign), math.radians(20.0), 20.0, math.radians(60.0))
        assert rate == pytest.approx(sign * 0.7980629, abs=1e-6)


def _state(**changes):
    state = {"roll_deg": 0.0, "pitch_deg": 0.0, "airspeed_mps": 20.0, "p_dps": 0.0, "q_dps": 0.0, "r_dps": 0.0,
             "alpha_deg": 0.0, "beta_deg": 0.0, "altitude_m": 1000.0}
    return {**state, **changes}


def _setpoint(roll_deg=0.0, pitch_deg=0.0, airspeed_mps=20.0):
    return {"roll_deg": roll_deg, "pitch_deg": pitch_deg, "airspeed_mps": airspeed_mps}


def test_rate_setpoints_are_limited_both_ways():
    from fwexp.sim.aircraft import aircraft_spec

    spec = {"roll": {"tc_s": 0.5, "rate_max_dps": 60.0}, "pitch": {"tc_s": 0.5, "rate_max_dps": 60.0},
            "yaw": {"mode": "damper"}}
    pid = PIDController(aircraft_spec("x8"), 0.01, PIDGains.from_dict(spec), trim=None)
    limit = math.radians(60.0)
    for sign in (1.0, -1.0):  # 90 deg / 0.5 s = 180 deg/s, limited to 60 (wings level: p, q are the Euler rates)
        p, q, r = pid.body_rate_setpoints(_state(), _setpoint(roll_deg=90.0 * sign, pitch_deg=90.0 * sign))
        assert (p, q, r) == pytest.approx((sign * limit, sign * limit, 0.0), abs=1e-12)  # damper: r -> 0


def test_turn_terms_by_option_and_airspeed():
    from fwexp.sim.aircraft import aircraft_spec

    bank = _state(roll_deg=30.0)
    on_setpoint = _setpoint(roll_deg=30.0)
    psi_dot = 9.80665 * math.tan(math.radians(30.0)) / 20.0  # 0.28310 rad/s at 20 m/s, pitch 0
    x8 = aircraft_spec("x8")
    off = PIDController(x8, 0.01, PIDGains.from_dict({"turn_compensation": False}), trim=None)
    assert off.body_rate_setpoints(bank, on_setpoint) == (0.0, 0.0, 0.0)  # no turn term, damper-less r = 0
    coordinated = PIDController(x8, 0.01, PIDGains.from_dict({"yaw": {"mode": "coordinated"}}), trim=None)
    p, q, r = coordinated.body_rate_setpoints(bank, on_setpoint)
    assert (p, q, r) == pytest.approx((0.0, 0.5 * psi_dot, math.cos(math.radians(30.0)) * psi_dot), abs=1e-12)
    # 10 m/s is below the X8's 15..25: the turn term uses 15 m/s, q = sin30 g tan30 / 15
    slow = coordinated.body_rate_setpoints(_state(roll_deg=30.0, airspeed_mps=10.0), _setpoint(30.0, 0.0, 10.0))
    assert slow[1] == pytest.approx(0.5 * 9.80665 * math.tan(math.radians(30.0)) / 15.0, abs=1e-12)


def test_the_throttle_sees_the_low_passed_airspeed():
    from fwexp.sim.aircraft import aircraft_spec

    spec = {"airspeed_filter_s": 0.09, "airspeed": {"p": 0.1, "i": 0.0}}  # k = 0.01 / (0.09 + 0.01) = 0.1
    pid = PIDController(aircraft_spec("x8"), 0.01, PIDGains.from_dict(spec), trim=None)
    pid.reset()
    first = pid.act(None, {"state": _state(), "setpoint": _setpoint()})
    assert first[2] == 0.0  # the first sample starts the filter: 20 m/s, no error
    # measured 30 m/s: filtered 20 + 0.1 * 10 = 21, throttle 0.1 * (20 - 21) = -0.1
    assert pid.act(None, {"state": _state(airspeed_mps=30.0), "setpoint": _setpoint()})[2] == pytest.approx(-0.1)


def test_trim_feedforward_surfaces_at_the_measured_throttle_at_the_commanded_airspeed(x8):
    zero = {"p": 0.0, "i": 0.0, "ff": 0.0}
    spec = {"roll": {"rate": zero}, "pitch": {"rate": zero}, "airspeed": zero, "climb_ff": 0.0}
    trim = trim_table(x8.aircraft, x8.sim_hz, x8.altitude_m)
    pid = PIDController(x8.aircraft, x8.dt_s, PIDGains.from_dict(spec), trim=trim)
    measured, commanded = trim.at(18.0), trim.at(22.0)
    # every loop at zero gain: the action is the trim, mapped as the env maps actions (aileron and
    # elevator -1..1 as they are, throttle 0..1 -> 2 t - 1)
    expected = [measured.commands["aileron"], measured.commands["elevator"], 2.0 * commanded.commands["throttle"] - 1.0]
    got = _first_act(pid, {"state": _state(airspeed_mps=18.0), "setpoint": _setpoint(airspeed_mps=22.0)})
    assert got == pytest.approx(expected, abs=1e-6)
    assert abs(measured.commands["throttle"] - commanded.commands["throttle"]) > 0.01  # the two airspeeds differ
    # a 10 deg climb adds climb_ff sin(10 - alpha_trim(22)) to the trimmed throttle
    climb = PIDController(x8.aircraft, x8.dt_s, PIDGains.from_dict({**spec, "climb_ff": 5.0}), trim=trim)
    got = _first_act(climb, {"state": _state(airspeed_mps=18.0), "setpoint": _setpoint(pitch_deg=10.0, airspeed_mps=22.0)})
    assert got[2] == pytest.approx(expected[2] + 5.0 * math.sin(math.radians(10.0 - commanded.alpha_deg)), abs=1e-6)


def test_rudder_off_stays_at_trim_on_an_aircraft_with_a_rudder():
    from fwexp.sim.aircraft import aircraft_spec

    spec = {"yaw": {"mode": "off", "rate": {"p": 1.0}}}  # a yaw-rate gain that "off" must ignore
    pid = PIDController(aircraft_spec("c172p"), 0.01, PIDGains.from_dict(spec), trim=None)
    action = _first_act(pid, {"state": _state(airspeed_mps=40.0, r_dps=10.0), "setpoint": _setpoint(airspeed_mps=40.0)})
    assert action.shape == (4,) and action[3] == 0.0  # the trim (0 without the feed-forward), not the loop


def test_integrator_clamps_below_and_freezes_between_1_and_2():
    low = PILoop(LoopGains(p=0.0, i=10.0, i_max=0.3), 0.01)
    for _ in range(1000):
        low(-1.0, 0.0)
    assert low.integral == pytest.approx(-0.3)
    # P alone gives 1.5 > 1: saturated after the first step, the integral stays at 1 * 1 * 0.01
    frozen = PILoop(LoopGains(p=1.5, i=1.0, i_max=100.0), 0.01)
    for _ in range(100):
        frozen(1.0, 0.0)
    assert frozen.integral == pytest.approx(0.01)


def test_unknown_gain_key_names_it():
    with pytest.raises(ValueError, match=r"controller.gains.roll.rate: unknown \['kp'\]"):
        PIDGains.from_dict({"roll": {"rate": {"kp": 1.0}}})


def _first_act(pid, info):
    pid.reset()
    return pid.act(None, info)


def _info(airspeed_mps=20.0, p_dps=0.0, roll_deg=0.0, roll_sp_deg=0.0):
    state = {"roll_deg": roll_deg, "pitch_deg": 0.0, "airspeed_mps": airspeed_mps, "p_dps": p_dps, "q_dps": 0.0,
             "r_dps": 0.0, "alpha_deg": 0.0, "beta_deg": 0.0, "altitude_m": 1000.0}
    return {"state": state, "setpoint": {"roll_deg": roll_sp_deg, "pitch_deg": 0.0, "airspeed_mps": airspeed_mps}}


# --------------------------------------------------------------------------- factory and policy
@pytest.fixture(scope="module")
def ppo_zip(tmp_path_factory, x8):
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", x8, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    sign(model, x8, task=False)  # a zip that says nothing of its task: the shapes are checked
    path = tmp_path_factory.mktemp("ppo") / "tiny_ppo.zip"
    model.save(path)
    return path


def test_build_controller_dispatches(x8, ppo_zip):
    from omegaconf import OmegaConf

    pid = build_controller(OmegaConf.create(PID_CFG), x8)  # a composed DictConfig works as well
    assert isinstance(pid, PIDController) and isinstance(pid, Controller)
    ppo_cfg = yaml.safe_load((CONF_DIR / "controller" / "ppo.yaml").read_text())
    policy = build_controller({**ppo_cfg, "checkpoint": str(ppo_zip)}, x8)
    assert isinstance(policy, PolicyController) and isinstance(policy, Controller)
    with pytest.raises(ValueError, match=r"controller: unknown \['trim_ff'\]"):
        build_controller({**PID_CFG, "trim_ff": False}, x8)  # a typo must not fly silently
    with pytest.raises(ValueError, match="controller.type: unknown 'lqr' \\(allowed: pid, ppo\\)"):
        build_controller({"type": "lqr"}, x8)
    with pytest.raises(ValueError, match="controller.checkpoint"):
        build_controller(ppo_cfg, x8)  # the bundled ppo.yaml leaves the checkpoint to the command line


def test_policy_round_trip_acts_in_the_action_space(x8, ppo_zip):
    policy = PolicyController(ppo_zip, x8)
    obs, info = x8.reset(seed=3)
    policy.reset()
    action = policy.act(obs, info)
    assert action.shape == x8.action_space.shape and x8.action_space.contains(action)
    np.testing.assert_array_equal(action, policy.act(obs, info))  # deterministic
    assert PolicyController(str(ppo_zip)[:-4], x8).checkpoint == ppo_zip  # SB3-style path without .zip


def test_policy_shape_mismatch_names_file_and_shapes(ppo_zip):
    other = AttitudeEnv(aircraft="x8", wind="calm", history=3)
    with pytest.raises(ValueError) as err:
        PolicyController(ppo_zip, other)
    message = str(err.value)
    assert "tiny_ppo.zip" in message and "(5, 14)" in message and "(3, 14)" in message


def test_policy_missing_file_names_it(tmp_path, x8):
    missing = tmp_path / "nowhere" / "model.zip"
    with pytest.raises(FileNotFoundError, match="model.zip"):
        PolicyController(missing, x8)
