"""Bad input through the Python API: every case is a one-line ValueError whose message starts
with the argument (or option, or action) it is about; misuse of the step order is a RuntimeError."""
import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import fwexp
from fwexp.envs import AttitudeEnv


NAN, INF = math.nan, math.inf
GOOD_SINE = {"amplitude": 10.0, "period_s": 4.0}


def raises_starting_with(prefix, call, *args, **kwargs):
    with pytest.raises(ValueError) as caught:
        call(*args, **kwargs)
    message = str(caught.value)
    assert message.startswith(prefix), message
    assert "\n" not in message
    return message


@pytest.mark.parametrize("kwargs,prefix", [
    ({"control_hz": 0}, "control_hz must be a positive integer (got 0)"),
    ({"control_hz": -100}, "control_hz must be a positive integer (got -100)"),
    ({"control_hz": 100.5}, "control_hz must be a positive integer (got 100.5)"),
    ({"control_hz": "100"}, "control_hz must be a positive integer (got '100')"),
    ({"control_hz": True}, "control_hz must be a positive integer (got True)"),
    ({"sim_hz": 0}, "sim_hz must be a positive integer (got 0)"),
    ({"sim_hz": NAN}, "sim_hz must be a positive integer (got nan)"),
    ({"sim_hz": 450}, "sim_hz (450) must be a multiple of control_hz (100)"),
    ({"episode_s": 0}, "episode_s must be > 0 (got 0)"),
    ({"episode_s": -20}, "episode_s must be > 0 (got -20)"),
    ({"episode_s": NAN}, "episode_s must be a finite number (got nan)"),
    ({"episode_s": INF}, "episode_s must be a finite number (got inf)"),
    ({"episode_s": 0.001}, "episode_s must hold one control step at least (got 0.001 s at 100 Hz)"),
    ({"history": 0}, "history must be a positive integer (got 0)"),
    ({"history": 2.5}, "history must be a positive integer (got 2.5)"),
    ({"features": []}, "features must be a non-empty list of feature names (got [])"),
    ({"features": "roll_deg"}, "features must be a non-empty list of feature names (got 'roll_deg')"),
    ({"features": ["roll_deg", "heading_deg"]}, "features: unknown ['heading_deg'] (allowed: roll_deg, pitch_deg, "
     "airspeed_mps, p_dps, q_dps, r_dps, alpha_deg, beta_deg, roll_err_deg, pitch_err_deg, airspeed_err_mps, "
     "roll_err_avg_deg, pitch_err_avg_deg, airspeed_err_avg_mps, roll_err_int_degs, pitch_err_int_degs, "
     "airspeed_err_int_m, setpoint_in_envelope, action)"),
    ({"error_avg_s": NAN}, "error_avg_s must be a finite number (got nan)"),
    ({"error_avg_s": 0}, "error_avg_s must be >= the control step 0.01 s (got 0.0)"),
    ({"flatten": "yes"}, "flatten must be True or False (got 'yes')"),
    ({"altitude_m": -5}, "altitude_m must be > 0 (got -5)"),
    ({"altitude_m": NAN}, "altitude_m must be a finite number (got nan)"),
    ({"altitude_m": 40000}, "altitude_m: no trimmed flight at 40000 m (JSBSim trim failed"),
    ({"altitude_floor_m": INF}, "altitude_floor_m must be a finite number (got inf)"),
    ({"max_pitch_deg": 0}, "max_pitch_deg must be > 0 (got 0)"),
    ({"max_rate_dps": -720}, "max_rate_dps must be > 0 (got -720)"),
    ({"setpoint": {"roll_deg": [NAN, 3]}}, "setpoint.roll_deg must be a finite number (got nan)"),
    ({"setpoint": {"pitch_deg": [-INF, 3]}}, "setpoint.pitch_deg must be a finite number (got -inf)"),
    ({"setpoint": {"roll_deg": [10, -10]}}, "setpoint.roll_deg: min 10.0 > max -10.0"),
    ({"setpoint": {"roll_deg": 5}}, "setpoint.roll_deg must be [min, max] (got 5)"),
    ({"setpoint": {"roll_deg": [1, 2, 3]}}, "setpoint.roll_deg must be [min, max] (got [1, 2, 3])"),
    ({"setpoint": {"roll_deg": None}}, "setpoint.roll_deg must be [min, max] (got None)"),
    ({"setpoint": {"yaw_deg": [0, 1]}}, "setpoint: unknown key 'yaw_deg' (allowed: roll_deg, pitch_deg, airspeed_mps, envelope, margin_deg, changes, min_hold_s)"),
    ({"termination": "crash"}, "termination: unknown 'crash' (allowed: end, penalty, none)"),
    ({"setpoint": {"changes": [2, 1]}}, "setpoint.changes must be [min, max], integers 0 <= min <= max"),
    ({"setpoint": {"changes": 1}}, "setpoint.changes must be [min, max]"),
    ({"setpoint": {"changes": [0, 1.5]}}, "setpoint.changes must be [min, max]"),
    ({"setpoint": {"min_hold_s": 0}}, "setpoint.min_hold_s must be > 0"),
    ({"episode_s": 10, "setpoint": {"changes": [0, 4]}}, "setpoint.changes: 5 setpoints held 3 s each"),
    ({"setpoint": [0, 1]}, "setpoint must be a mapping (got list)"),
    ({"initial": {"yaw_deg": [0, 1]}}, "initial: unknown key 'yaw_deg' (allowed: roll_deg, pitch_deg, airspeed_mps"),
    ({"initial": {"airspeed_mps": [5, 30]}}, "initial.airspeed_mps must lie in x8's airspeed range [15, 25] m/s (got [5.0, 30.0])"),
    ({"initial": {"p_dps": ["a", 1]}}, "initial.p_dps must be a finite number (got 'a')"),
    ({"render_mode": "ansi"}, "render_mode: unsupported 'ansi' (allowed: None, rgb_array, human)"),
    ({"aircraft": "b52"}, "unknown aircraft 'b52'"),
    ({"wind": "hurricane"}, "unknown wind 'hurricane'"),
    ({"reward": {"mu": {"roll": -1}}}, "reward.mu.roll must be finite and > 0 (got -1.0)"),
    ({"reward": {"lam": {"pitch": -0.5}}}, "reward.lam.pitch must be finite and >= 0 (got -0.5)"),
    ({"reward": {"mu": {"yaw": 1}}}, "reward.mu.yaw: unknown channel (allowed: roll, pitch, airspeed)"),
    ({"reward": {"mu": {}, "cap": {}}}, "unknown reward key(s) ['cap'] (allowed: alive, band, huber, lam, mean_s, mu, smoothness)"),
])
def test_bad_constructor_argument(kwargs, prefix):
    raises_starting_with(prefix, AttitudeEnv, **kwargs)


@pytest.mark.parametrize("kwargs", [
    {"episode_s": 0.01},                                   # one control step
    {"history": 1, "control_hz": 1, "sim_hz": 1},          # the smallest counts
    {"initial": {"roll_deg": [10.0, 10.0]}},               # a fixed value
    {"initial": {"airspeed_mps": [15.0, 25.0]}},           # the whole airspeed range
    {"control_hz": 100.0, "sim_hz": np.int64(500), "flatten": np.True_},
])
def test_edge_arguments_are_accepted(kwargs):
    AttitudeEnv(**kwargs).reset(seed=0)


def test_edge_options_are_accepted(env):
    _, info = env.reset(seed=0, options={"initial": {"roll_deg": 180.0, "airspeed_mps": 25.0},
                                         "setpoints": [{"t_s": 20.0, "roll_deg": 0.0}]})
    assert abs(info["state"]["roll_deg"]) == pytest.approx(180.0)


def test_gym_make_passes_the_same_errors():
    raises_starting_with("control_hz must be a positive integer (got 0)", gym.make, fwexp.ENV_ID, control_hz=0)


@pytest.fixture
def env():  # one per test: mutmut runs only the tests that build what it mutated
    return AttitudeEnv()


def point(**kw):
    return {"t_s": 0.0, **kw}


@pytest.mark.parametrize("options,prefix", [
    ({"foo": 1}, "options: unknown key 'foo' (allowed: initial, setpoints, sines)"),
    ({"setpoint": [point(roll_deg=5)]}, "options: unknown key 'setpoint' (allowed: initial, setpoints, sines)"),
    ("initial", "options must be a mapping (got str)"),
    ({"setpoints": [point(roll_deg=5)], "sines": {"roll_deg": GOOD_SINE}}, "options: give 'setpoints' or 'sines', not both"),
    # step commands
    ({"setpoints": [{"t_s": -5, "roll_deg": 20}]}, "options.setpoints[0].t_s must be >= 0 (got -5)"),
    ({"setpoints": [point(), {"t_s": 30, "roll_deg": 20}]}, "options.setpoints[1].t_s must be <= the episode's 20 s (got 30)"),
    ({"setpoints": [{"t_s": NAN, "roll_deg": 20}]}, "options.setpoints[0].t_s must be a finite number (got nan)"),
    ({"setpoints": [{"roll_deg": 20}]}, "options.setpoints[0].t_s: missing"),
    ({"setpoints": [point(roll_deg=5), point(roll_deg=6)]}, "options.setpoints[1].t_s: 0 s is also options.setpoints[0]'s time"),
    ({"setpoints": [point(roll_deg=NAN, pitch_deg=3)]}, "options.setpoints[0].roll_deg must be a finite number (got nan)"),
    ({"setpoints": [point(airspeed_mps=INF)]}, "options.setpoints[0].airspeed_mps must be a finite number (got inf)"),
    ({"setpoints": [point(pitch_deg="5")]}, "options.setpoints[0].pitch_deg must be a finite number (got '5')"),
    ({"setpoints": [point(roll_deg=True)]}, "options.setpoints[0].roll_deg must be a finite number (got True)"),
    ({"setpoints": [point(yaw_deg=10)]}, "options.setpoints[0]: unknown key 'yaw_deg' (allowed: t_s, roll_deg, pitch_deg, airspeed_mps)"),
    ({"setpoints": []}, "options.setpoints must be a non-empty list"),
    ({"setpoints": point(roll_deg=5)}, "options.setpoints must be a non-empty list"),
    ({"setpoints": None}, "options.setpoints must be a non-empty list"),
    ({"setpoints": [5]}, "options.setpoints[0] must be a mapping (got int)"),
    # sines
    ({"sines": {"yaw_deg": GOOD_SINE}}, "options.sines: unknown key 'yaw_deg' (allowed: roll_deg, pitch_deg, airspeed_mps)"),
    ({"sines": {"roll_deg": {"amplitude": 10, "period_s": 0}}}, "options.sines.roll_deg.period_s must be > 0 (got 0)"),
    ({"sines": {"roll_deg": {"amplitude": 10, "period_s": -4}}}, "options.sines.roll_deg.period_s must be > 0 (got -4)"),
    ({"sines": {"pitch_deg": {"amplitude": NAN, "period_s": 4}}}, "options.sines.pitch_deg.amplitude must be a finite number (got nan)"),
    ({"sines": {"roll_deg": {"amplitude": 10, "period_s": 4, "offset": INF}}}, "options.sines.roll_deg.offset must be a finite number (got inf)"),
    ({"sines": {"roll_deg": {"period_s": 4}}}, "options.sines.roll_deg.amplitude: missing"),
    ({"sines": {"roll_deg": {"amplitude": 10}}}, "options.sines.roll_deg.period_s: missing"),
    ({"sines": {"roll_deg": {**GOOD_SINE, "periode_s": 4}}}, "options.sines.roll_deg: unknown key 'periode_s' (allowed: amplitude, period_s, offset, phase_deg)"),
    ({"sines": {}}, "options.sines needs at least one channel"),
    ({"sines": [GOOD_SINE]}, "options.sines must be a mapping (got list)"),
    # initial state
    ({"initial": {"yaw_deg": 3}}, "options.initial: unknown key 'yaw_deg' (allowed: roll_deg, pitch_deg, airspeed_mps"),
    ({"initial": {"airspeed_mps": -5}}, "options.initial.airspeed_mps must lie in x8's airspeed range [15, 25] m/s (got -5"),
    ({"initial": {"airspeed_mps": 200}}, "options.initial.airspeed_mps must lie in x8's airspeed range [15, 25] m/s (got 200"),
    ({"initial": {"roll_deg": NAN}}, "options.initial.roll_deg must be a finite number (got nan)"),
    ({"initial": {"roll_deg": 200}}, "options.initial.roll_deg must lie in [-180, 180] (got 200)"),
    ({"initial": {"pitch_deg": -95}}, "options.initial.pitch_deg must lie in [-90, 90] (got -95)"),
    ({"initial": {"q_dps": INF}}, "options.initial.q_dps must be a finite number (got inf)"),
    ({"initial": "level"}, "options.initial must be a mapping (got str)"),
])
def test_bad_reset_option(env, options, prefix):
    raises_starting_with(prefix, env.reset, seed=0, options=options)


@pytest.mark.parametrize("action,prefix", [
    ([0.0, 0.0], "action has shape (2,), expected (3,) (aileron, elevator, throttle)"),
    (0.5, "action has shape (), expected (3,) (aileron, elevator, throttle)"),
    (np.zeros(4), "action has shape (4,), expected (3,) (aileron, elevator, throttle)"),
    (np.zeros((2, 3)), "action has shape (2, 3), expected (3,)"),
    (None, "action has shape (), expected (3,)"),
    ("abc", "action must be numbers, one per channel (aileron, elevator, throttle)"),
    ([0.0, [1.0, 2.0], 0.0], "action must be numbers, one per channel"),
    ([0.0, NAN, 0.0], "action for channel 'elevator' is nan (must be finite)"),
    ([0.0, 0.0, -INF], "action for channel 'throttle' is -inf (must be finite)"),
])
def test_bad_action(env, action, prefix):
    env.reset(seed=0)
    raises_starting_with(prefix, env.step, action)
    env.step(env.action)  # refused actions leave the episode flying


def test_step_before_reset_is_a_clear_error():
    with pytest.raises(RuntimeError, match=r"^call reset\(\) before step\(\)$"):
        AttitudeEnv().step(np.zeros(3))
    with pytest.raises(gym.error.ResetNeeded):  # gym.make's order-enforcing wrapper
        gym.make(fwexp.ENV_ID).step(np.zeros(3))


def test_step_after_terminated_is_refused_until_reset(env):
    limits = env.task.limits
    env.task.limits = replace(env.task.limits, max_pitch_deg=10.0)  # the start is outside: the first step terminates
    try:
        env.reset(seed=0, options={"initial": {"pitch_deg": 20.0}})
        *_, terminated, _, info = env.step(env.action)
        assert terminated and info["termination"] == "pitch_limit"
        with pytest.raises(RuntimeError, match=r"terminated \(pitch_limit\); call reset\(\) before step\(\)"):
            env.step(env.action)
    finally:
        env.task.limits = limits
    env.reset(seed=0)
    *_, terminated, _, _ = env.step(env.action)
    assert not terminated


def test_a_refused_reset_changes_nothing_and_needs_a_good_reset(env):
    env.reset(seed=3)
    before = env.state.copy()
    with pytest.raises(ValueError):
        env.reset(seed=4, options={"sines": {"roll_deg": {"amplitude": 10, "period_s": 0}}})
    assert np.array_equal(env.state, before)
    with pytest.raises(RuntimeError, match="call reset"):  # the old episode is over
        env.step(env.action)
    env.reset(seed=3)
    assert np.array_equal(env.state, before)
