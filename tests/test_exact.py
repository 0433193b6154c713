"""Expectations computed by hand for the pieces training rests on: the reward of eq. (9), the
tracking errors (roll wrapped at ±180°), the observation rows and their order in time, the
physics clock, and the PID's integrators. Each number here is written from the paper or the
documented tables, not read back from the code under test."""
import numpy as np
import pytest
import yaml

from fwexp.controllers import build_controller
from fwexp.controllers.pid import LoopGains, PILoop
from fwexp.envs import AttitudeEnv
from fwexp.envs.rewards import TrackingReward
from fwexp.resources import CONF_DIR

# The X8's airspeed range is 15-25 m/s: airspeed features are centred on 20 and scaled by 5.
V_MID_MPS, V_HALF_MPS = 20.0, 5.0
# Scale of each default feature, from the AttitudeEnv docstring (action features: 1).
SCALES = {"roll_deg": 180.0, "pitch_deg": 85.0, "airspeed_mps": V_HALF_MPS, "p_dps": 180.0, "q_dps": 180.0,
          "r_dps": 180.0, "alpha_deg": 15.0, "beta_deg": 15.0, "roll_err_deg": 60.0, "pitch_err_deg": 60.0,
          "airspeed_err_mps": V_HALF_MPS}
START = {"roll_deg": 170.0, "pitch_deg": 3.0, "airspeed_mps": 18.0, "p_dps": 5.0, "q_dps": -4.0, "r_dps": 3.0}
TARGET = {"roll_deg": -170.0, "pitch_deg": 10.0, "airspeed_mps": 21.0}  # roll: 20° to the right of 170°, across ±180°
OPTIONS = {"initial": START, "setpoints": [{"t_s": 0.0, **TARGET}]}


# --------------------------------------------------------------------------- reward, eq. (9)
def test_reward_above_every_cap_is_minus_the_sum_of_the_caps():
    reward, parts = TrackingReward()([-100.0, 60.0, 50.0])  # |e|/mu = 2, 2.4, 1.25: all above lambda
    assert parts == [-0.5, -0.25, -0.25]
    assert reward == -1.0


def test_reward_below_the_caps_is_the_scaled_errors():
    reward, parts = TrackingReward()([10.0, -5.0, 4.0])  # 10/50, 5/25, 4/40
    assert parts == pytest.approx([-0.2, -0.2, -0.1], abs=1e-15)
    assert reward == pytest.approx(-0.5, abs=1e-15)


def test_reward_parameters_apply_per_channel():
    reward = TrackingReward(mu={"pitch": 10.0}, lam={"pitch": 1.0, "airspeed": 0.05})
    r, parts = reward([25.0, -5.0, 4.0])  # roll 25/50; pitch 5/10 under its new cap 1; airspeed 0.1 capped at 0.05
    assert parts == pytest.approx([-0.5, -0.5, -0.05], abs=1e-15)
    assert r == pytest.approx(-1.05, abs=1e-15)
    assert reward.worst == pytest.approx(-(0.5 + 1.0 + 0.05))


# --------------------------------------------------------------------------- errors and observation rows
def hand_errors(state):
    """Setpoint minus state; the roll error crosses ±180° here, so 360° comes back in."""
    roll_err = TARGET["roll_deg"] - state["roll_deg"] + 360.0
    assert -180.0 < roll_err < 180.0
    return {"roll_deg": roll_err, "pitch_deg": TARGET["pitch_deg"] - state["pitch_deg"],
            "airspeed_mps": TARGET["airspeed_mps"] - state["airspeed_mps"]}


def hand_row(state, action):
    e = hand_errors(state)
    values = {**state, "airspeed_mps": state["airspeed_mps"] - V_MID_MPS, "roll_err_deg": e["roll_deg"],
              "pitch_err_deg": e["pitch_deg"], "airspeed_err_mps": e["airspeed_mps"]}
    return [values[k] / s for k, s in SCALES.items()] + list(action)


def hand_reward(state):
    e = hand_errors(state)
    return -(min(abs(e["roll_deg"]) / 50.0, 0.5) + min(abs(e["pitch_deg"]) / 25.0, 0.25)
             + min(abs(e["airspeed_mps"]) / 40.0, 0.25))


@pytest.fixture(scope="module")
def env():
    env = AttitudeEnv()
    assert env.feature_names == (*SCALES, "action_aileron", "action_elevator", "action_throttle")
    return env


def test_errors_at_reset_are_setpoint_minus_the_start_with_the_roll_wrap(env):
    _, info = env.reset(seed=0, options=OPTIONS)
    assert info["errors"] == pytest.approx({"roll_deg": 20.0, "pitch_deg": 7.0, "airspeed_mps": 3.0}, abs=1e-9)


def test_reset_fills_the_history_with_the_first_row(env):
    obs, info = env.reset(seed=0, options=OPTIONS)
    assert info["state"] == pytest.approx({**START, "alpha_deg": info["state"]["alpha_deg"], "beta_deg": 0.0,
                                           "altitude_m": 1000.0}, abs=1e-6)
    first = [170 / 180, 3 / 85, (18 - 20) / 5, 5 / 180, -4 / 180, 3 / 180, info["state"]["alpha_deg"] / 15, 0.0,
             20 / 60, 7 / 60, 3 / 5, *env.action]
    assert obs.shape == (5, 14)
    for row in obs:
        assert row == pytest.approx(first, abs=1e-6)


def test_observation_rows_are_hand_scaled_and_oldest_first(env):
    obs, info = env.reset(seed=0, options=OPTIONS)
    rows = [hand_row(info["state"], env.action)]
    for k in range(8):  # actions that differ from step to step, so each row is told apart
        action = [0.25 - 0.1 * k, 0.05 * k, 0.2 + 0.05 * k]
        obs, reward, terminated, _, info = env.step(action)
        assert not terminated
        assert info["errors"] == pytest.approx(hand_errors(info["state"]), abs=1e-9)
        assert reward == pytest.approx(hand_reward(info["state"]), abs=1e-12)
        rows.append(hand_row(info["state"], action))
    assert abs(info["state"]["beta_deg"]) > 0.1 and abs(info["state"]["alpha_deg"]) > 0.1  # every column counts
    np.testing.assert_allclose(obs, np.array(rows[-5:]), rtol=0, atol=2e-6)


def test_flat_observation_is_the_rows_one_after_the_other():
    flat, rows = AttitudeEnv(flatten=True), AttitudeEnv()
    a, _ = flat.reset(seed=0, options=OPTIONS)
    b, _ = rows.reset(seed=0, options=OPTIONS)
    for k in range(3):
        a, *_ = flat.step([0.1 * k, 0.0, 0.5])
        b, *_ = rows.step([0.1 * k, 0.0, 0.5])
    assert np.array_equal(a, b.reshape(-1))


# --------------------------------------------------------------------------- the physics clock
@pytest.mark.parametrize("control_hz,sim_hz", [(100, 500), (50, 200)])
def test_jsbsim_time_advances_with_env_time(control_hz, sim_hz):
    env = AttitudeEnv(control_hz=control_hz, sim_hz=sim_hz)
    env.reset(seed=0, options=OPTIONS)
    t0_s = env.sim["simulation/sim-time-sec"]
    for _ in range(40):
        *_, info = env.step(env.action)
    assert info["t_s"] == pytest.approx(40 / control_hz, abs=1e-12)
    assert env.sim["simulation/sim-time-sec"] - t0_s == pytest.approx(40 / control_hz, abs=1e-9)


# --------------------------------------------------------------------------- the PID's integrators
def test_pi_loop_output_is_p_plus_the_running_integral():
    loop = PILoop(LoopGains(p=0.5, i=2.0, ff=0.0, i_max=0.3), dt_s=0.01)
    outputs = [loop(0.1, 0.0) for _ in range(10)]  # error 0.1: P part 0.05, the integral grows 0.002 a step
    assert outputs == pytest.approx([0.05 + 0.002 * (k + 1) for k in range(10)], abs=1e-12)
    for _ in range(2000):  # the integral stops at i_max
        out = loop(0.1, 0.0)
    assert out == pytest.approx(0.05 + 0.3, abs=1e-12)


def test_pi_loop_scales_p_and_i_by_the_square_of_the_scaler_and_ff_by_it():
    loop = PILoop(LoopGains(p=0.5, i=2.0, ff=0.3, i_max=0.3), dt_s=0.01)
    out = loop(0.2, 0.1, scaler=0.5, bias=0.1)  # e = 0.1: 0.1 + 0.25 (0.05 + 0.002) + 0.5 * 0.3 * 0.2
    assert out == pytest.approx(0.1 + 0.25 * 0.052 + 0.03, abs=1e-12)


def test_pid_without_trim_feedforward_holds_a_turn_without_steady_state_error():
    """With the trim table switched off the integrators must carry the trimmed surfaces: a
    P-only loop leaves about 0.5° of roll and pitch error here."""
    env = AttitudeEnv(episode_s=15.0)
    cfg = yaml.safe_load((CONF_DIR / "controller" / "pid.yaml").read_text())
    cfg.pop("file")
    controller = build_controller({**cfg, "trim_feedforward": False}, env)
    obs, info = env.reset(seed=0, options={"initial": {"roll_deg": 0.0, "airspeed_mps": 20.0}, "setpoints": [
        {"t_s": 0.0, "roll_deg": 10.0, "pitch_deg": 5.0, "airspeed_mps": 18.0}]})
    controller.reset()
    errors = []
    for _ in range(1500):
        obs, _, terminated, _, info = env.step(controller.act(obs, info))
        assert not terminated
        errors.append(list(info["errors"].values()))
    steady = np.mean(errors[-300:], axis=0)  # the last 3 s
    assert np.all(np.abs(steady) < 0.1), steady
