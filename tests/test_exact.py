"""Expectations computed by hand for the pieces training rests on: the reward of eq. (9), the
tracking errors (roll wrapped at ±180°), the observation rows and their order in time, the
physics clock, and the PID's integrators. Each number here is written from the paper or the
documented tables, not read back from the code under test."""
import math

import numpy as np
import pytest
import yaml

from fwexp.controllers import build_controller
from fwexp.controllers.pid import LoopGains, PILoop
from fwexp.envs import AttitudeEnv
from fwexp.envs.rewards import TrackingReward
from fwexp.eval import metrics
from fwexp.resources import CONF_DIR
from fwexp.sim.simulation import trim_table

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
    assert parts == [-0.5, -0.25, -0.25, 0.0]  # the last: the smoothness term, off by default
    assert reward == -1.0


def test_reward_below_the_caps_is_the_scaled_errors():
    reward, parts = TrackingReward()([10.0, -5.0, 4.0])  # 10/50, 5/25, 4/40
    assert parts == pytest.approx([-0.2, -0.2, -0.1, 0.0], abs=1e-15)
    assert reward == pytest.approx(-0.5, abs=1e-15)


def test_reward_parameters_apply_per_channel():
    reward = TrackingReward(mu={"pitch": 10.0}, lam={"pitch": 1.0, "airspeed": 0.05})
    r, parts = reward([25.0, -5.0, 4.0])  # roll 25/50; pitch 5/10 under its new cap 1; airspeed 0.1 capped at 0.05
    assert parts == pytest.approx([-0.5, -0.5, -0.05, 0.0], abs=1e-15)
    assert r == pytest.approx(-1.05, abs=1e-15)
    assert reward.worst == pytest.approx(-(0.5 + 1.0 + 0.05))


def test_small_mu_and_zero_lambda_are_allowed():
    r, parts = TrackingReward(mu={"roll": 0.5}, lam={"pitch": 0.0})([0.1, 30.0, 0.0])  # lam 0: pitch switched off
    assert parts == pytest.approx([-0.2, 0.0, 0.0, 0.0], abs=1e-15)


def test_env_takes_lambda_from_its_reward_mapping():
    env = AttitudeEnv(reward={"mu": {"roll": 10.0}, "lam": {"pitch": 1.0}})
    params = env.reward.params()
    assert params["mu"] == {"roll": 10.0, "pitch": 25.0, "airspeed": 40.0}
    assert params["lam"] == {"roll": 0.5, "pitch": 1.0, "airspeed": 0.25}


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


@pytest.fixture
def env():  # one per test: mutmut runs only the tests that build what it mutated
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


def test_defaults_are_the_papers_task():
    env = AttitudeEnv()
    assert (env.control_hz, env.sim_hz, env.episode_steps, env.altitude_m) == (100, 500, 2000, 1000.0)
    assert (env.task.limits.altitude_floor_m, env.task.limits.max_pitch_deg, env.task.limits.max_rate_dps) == (100.0, 85.0, 720.0)
    assert env.observation_space.shape == (5, 14)


def test_space_bounds_are_the_documented_clips_over_the_scales():
    env = AttitudeEnv()
    # roll ±180/180, pitch ±85/85, airspeed 20 ± 20 over 5, rates ±720/180, alpha/beta ±45/15,
    # roll error ±180/60, pitch error ±120/60, airspeed error ±20/5, actions ±1
    high = [1, 1, 4, 4, 4, 4, 3, 3, 3, 2, 4, 1, 1, 1]
    for row_low, row_high in zip(env.observation_space.low, env.observation_space.high):
        assert row_high.tolist() == high and row_low.tolist() == [-h for h in high]
    assert env.action_space.low.tolist() == [-1, -1, -1] and env.action_space.high.tolist() == [1, 1, 1]


def test_observation_clips_each_feature_at_its_bound(env):
    obs, _ = env.reset(seed=0, options={
        "initial": {"pitch_deg": -30.0, "p_dps": 1000.0, "q_dps": -1000.0, "r_dps": 900.0},
        "setpoints": [{"t_s": 0.0, "pitch_deg": 100.0, "airspeed_mps": 60.0}]})
    assert obs[-1, 3:6].tolist() == [4.0, -4.0, 4.0]           # rates clipped at ±720 deg/s
    assert obs[-1, 9:11].tolist() == pytest.approx([2.0, 4.0])  # pitch error 130 -> 120; airspeed error 40 -> 20
    obs, _ = env.reset(seed=0, options={"setpoints": [{"t_s": 0.0, "airspeed_mps": -30.0}]})
    assert obs[-1, 10] == pytest.approx(-4.0)                  # airspeed error -50 -> -20
    env.step([-1.5, 1.5, 0.5])
    assert env.action.tolist() == [-1.0, 1.0, 0.5]             # actions just beyond ±1 are clipped too


def test_reset_starts_at_the_trimmed_alpha_with_the_schedule_in_place(env):
    _, info = env.reset(seed=0, options={"initial": {"airspeed_mps": 18.0}, "sines": {
        "roll_deg": {"amplitude": 10.0, "period_s": 4.0, "phase_deg": 30.0}}})
    trim = trim_table(env.aircraft, env.sim_hz, env.altitude_m).at(18.0)
    assert info["state"]["alpha_deg"] == pytest.approx(trim.alpha_deg, abs=1e-6)
    assert info["setpoint"]["roll_deg"] == pytest.approx(10.0 * math.sin(math.radians(30.0)))  # t = 0
    assert info["reward_components"] == {"roll": 0.0, "pitch": 0.0, "airspeed": 0.0, "smoothness": 0.0}
    assert env.state.tolist() == list(info["state"].values())
    env.reset(seed=0, options={"setpoints": [{"t_s": 0.5, "roll_deg": 5.0}, {"t_s": 0.0, "roll_deg": -5.0}]})
    assert env.segment_starts == (0, 50)  # given out of order, flown in order
    rolls = [env.step(env.action)[-1]["setpoint"]["roll_deg"] for _ in range(50)]
    assert rolls[0] == -5.0 and rolls[48] == -5.0 and rolls[49] == 5.0  # steps 1, 49, 50


def test_a_command_at_the_episodes_end_is_flown_at_its_last_step():
    env = AttitudeEnv(episode_s=0.05)
    env.reset(seed=0, options={"setpoints": [{"t_s": 0.0, "roll_deg": 0.0}, {"t_s": 0.05, "roll_deg": 5.0}]})
    assert env.segment_starts == (0, 5)
    assert [env.step(env.action)[-1]["setpoint"]["roll_deg"] for _ in range(5)] == [0.0, 0.0, 0.0, 0.0, 5.0]


@pytest.mark.parametrize("options", [None, {"initial": {"roll_deg": 5.0}}])
def test_the_start_is_at_the_altitude_asked(options):
    _, info = AttitudeEnv(altitude_m=500.0).reset(seed=0, options=options)
    assert info["state"]["altitude_m"] == pytest.approx(500.0, abs=1e-6)


def test_the_raw_env_holds_the_last_setpoint_past_the_episode():
    env = AttitudeEnv(episode_s=0.05)  # 5 steps
    env.reset(seed=0, options={"sines": {"roll_deg": {"amplitude": 10.0, "period_s": 1.0}}})
    rolls = [env.step(env.action)[-1]["setpoint"]["roll_deg"] for _ in range(7)]
    expected = [10.0 * math.sin(2 * math.pi * k * 0.01) for k in (1, 2, 3, 4, 5, 5, 5)]
    assert rolls == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("kwargs,initial,reason", [
    ({"max_pitch_deg": 19.0}, {"pitch_deg": 25.0}, "pitch_limit"),
    ({"max_pitch_deg": 19.0}, {"pitch_deg": 15.0}, None),  # airspeed (20 m/s) above 19 is no pitch limit
    ({"max_rate_dps": 30.0}, {"p_dps": 100.0}, "rate_limit"),  # roll damping takes p down fast
    ({"max_rate_dps": 30.0}, {"q_dps": -100.0}, "rate_limit"),
    ({"max_rate_dps": 30.0}, {"r_dps": 100.0}, "rate_limit"),
    ({"max_rate_dps": 1.5}, {"pitch_deg": 2.0}, None),  # alpha (about 2 deg) is no rate
])
def test_each_limit_ends_the_episode_alone(kwargs, initial, reason):
    env = AttitudeEnv(**kwargs)
    env.reset(seed=0, options={"initial": initial, "setpoints": [{"t_s": 0.0, "pitch_deg": 0.0}]})
    *_, terminated, _, info = env.step(env.action)
    assert info["termination"] == reason and terminated == (reason is not None)


def test_a_jsbsim_exception_ends_the_episode_as_non_finite(env):
    env.reset(seed=0)

    def blow_up(steps):
        raise RuntimeError("integrator diverged")

    env.sim.run = blow_up
    obs, reward, terminated, _, info = env.step(env.action)
    assert terminated and info["termination"] == "non_finite" and reward == -1.0
    assert info["reward_components"] == {"roll": -0.5, "pitch": -0.25, "airspeed": -0.25, "smoothness": 0.0}


# --------------------------------------------------------------------------- metrics edges (Bøhn et al. 2019)
def test_overshoot_and_rise_time_by_hand():
    t_s = np.arange(13) * 0.1
    y = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 10], dtype=float)  # 10 % over a step of 10
    m = metrics.segment_metrics(t_s, y, 10.0, band=0.5)
    assert m.overshoot_pct == pytest.approx(10.0)
    assert m.rise_time_s == pytest.approx(0.8)  # 10 % at sample 1, 90 % at sample 9


def test_no_rise_time_when_the_step_is_within_the_band():
    m = metrics.segment_metrics(np.arange(5) * 0.1, [9.0, 9.5, 10.0, 10.0, 10.0], 10.0, band=1.0)
    assert math.isnan(m.rise_time_s)


@pytest.mark.parametrize("run,success", [(99, False), (100, True)])
def test_success_needs_one_second_in_band_on_a_segment_starting_late(run, success):
    t_s = 5.0 + np.arange(150) * 0.01
    y = np.where(np.arange(150) >= 150 - run, 0.0, 9.0)
    m = metrics.segment_metrics(t_s, y, 0.0, band=1.0)
    assert m.success is success
    assert m.settling_time_s == pytest.approx((150 - run) * 0.01)


def test_two_samples_in_band_hold_two_samples():
    assert metrics.segment_metrics([0.0, 0.01], [0.0, 0.0], 0.0, band=1.0, hold_s=0.01).success


def test_settling_is_undefined_when_the_segment_ends_outside_the_band():
    m = metrics.segment_metrics([0.0, 0.01, 0.02], [9.0, 0.0, 9.0], 0.0, band=1.0, hold_s=0.01)
    assert m.success and math.isnan(m.settling_time_s)  # one sample holds 0.01 s


@pytest.mark.parametrize("y,hold_s,success", [(0.0, 0.0, True), (0.0, 0.5, False), (5.0, 0.0, False)])
def test_a_single_sample_succeeds_only_in_band_and_without_hold(y, hold_s, success):
    assert metrics.segment_metrics([0.0], [y], 0.0, band=1.0, hold_s=hold_s).success is success


@pytest.mark.parametrize("starts", [(0, 3, 3), (0, 5, 4), (0, 10)])
def test_segment_starts_must_increase_within_the_signal(starts):
    with pytest.raises(ValueError, match="strictly increasing"):
        metrics.channel_metrics(np.arange(10) * 0.1, np.zeros(10), 0.0, starts, band=1.0)


def test_control_variation_of_one_channel_and_two_samples():
    assert metrics.control_variation([0.0, 0.5], dt_s=0.01, min_duration_s=0.0) == pytest.approx(50.0)
    assert math.isnan(metrics.control_variation([0.0, 0.5], dt_s=0.01))  # one jump over 10 ms is no rate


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


def test_gusts_run_on_env_time():
    env = AttitudeEnv(wind="gusty")
    env.wind.gust_rate_per_min = 600.0  # 10 gust starts per second on average
    env.reset(seed=0, options=OPTIONS)
    for _ in range(100):  # 1 s
        env.step(env.action)
    starts_s = [g[0] for g in env.wind.gusts]
    assert 3 <= len(starts_s) <= 30 and max(starts_s) <= 1.0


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
