"""The attitude environment, flying the real JSBSim X8."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import fwexp
from fwexp.envs import AttitudeEnv
from fwexp.sim.simulation import trim_table

LEVEL_20 = {"initial": {"airspeed_mps": 20.0}, "setpoints": [{"t_s": 0.0, "roll_deg": 0.0, "airspeed_mps": 20.0}]}


def fly(env, actions, seed, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return np.array(out)


def test_registered_and_passes_both_checkers():
    env = gym.make(fwexp.ENV_ID)
    assert env.spec.max_episode_steps == 2000
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(AttitudeEnv(flatten=True))


def test_spaces_are_history_by_features_or_flat():
    env = AttitudeEnv(history=7)
    assert env.observation_space.shape == (7, 14)  # 11 states/errors + 3 previous actions
    assert env.action_space.shape == (3,)
    flat = AttitudeEnv(history=7, flatten=True)
    assert flat.observation_space.shape == (98,)
    obs, _ = flat.reset(seed=0)
    assert flat.observation_space.contains(obs)


AVG = ("roll_err_avg_deg", "pitch_err_avg_deg", "airspeed_err_avg_mps")


def test_error_means_follow_their_recursion_from_the_first_error():
    features = ["roll_err_deg", "pitch_err_deg", "airspeed_err_mps", *AVG]
    env = AttitudeEnv(wind="moderate", features=features, history=2, error_avg_s=0.5)
    obs, _ = env.reset(seed=4)
    assert np.array_equal(obs[-1, 3:], obs[-1, :3])  # the mean starts at the first error
    gain = env.dt_s / 0.5
    mean = obs[-1, 3:].astype(np.float64)
    for a in np.random.default_rng(0).uniform(-0.5, 0.5, (150, 3)):
        prev, (obs, *_) = obs, env.step(a)
        mean = mean + gain * (obs[-1, :3] - mean)  # a mean and its error share their scale
        np.testing.assert_allclose(obs[-1, 3:], mean, atol=1e-5)
        assert np.array_equal(obs[0], prev[-1])  # the history holds the means as it holds every feature
    assert not np.allclose(obs[-1, 3:], obs[-1, :3], atol=1e-2)  # it lags its error


INT = ("roll_err_int_degs", "pitch_err_int_degs", "airspeed_err_int_m")


def test_error_integrals_sum_each_error_from_zero_within_their_bound():
    features = ["roll_err_deg", "pitch_err_deg", "airspeed_err_mps", *INT]
    env = AttitudeEnv(wind="moderate", features=features, history=1, error_avg_s=0.3)
    obs, _ = env.reset(seed=4)
    assert np.array_equal(obs[0, 3:], np.zeros(3, dtype=np.float32))  # it starts at 0, not at the first error
    from fwexp.envs.observation import feature_catalogue
    cat = feature_catalogue(env.aircraft, 0.3)
    err_scale = np.array([cat[n].scale for n in features[:3]])
    bound = np.array([cat[n].hi for n in INT])
    np.testing.assert_allclose(bound, err_scale * 0.3)  # the error's scale times error_avg_s
    total, held = np.zeros(3), 0
    for a in np.random.default_rng(0).uniform(-0.5, 0.5, (300, 3)):
        obs, *_ = env.step(a)
        error = obs[0, :3].astype(np.float64) * err_scale  # back to deg and m/s (the errors are unclipped here)
        total = np.clip(total + error * env.dt_s, -bound, bound)
        held += int(np.any(np.abs(total) == bound))
        np.testing.assert_allclose(obs[0, 3:] * bound, total, atol=1e-4 * bound.max())
    assert held > 0  # some integral reached its bound and was held there


def test_error_avg_s_changes_nothing_when_no_feature_reads_a_mean():
    actions = np.random.default_rng(3).uniform(-0.3, 0.3, (100, 3))
    a = fly(AttitudeEnv(wind="moderate", error_avg_s=0.3), actions, seed=2)
    b = fly(AttitudeEnv(wind="moderate", error_avg_s=30.0), actions, seed=2)
    assert np.array_equal(a, b)
    with pytest.raises(ValueError, match=r"error_avg_s must be >= the control step 0.01 s \(got 0.001\)"):
        AttitudeEnv(error_avg_s=0.001)


def test_envelope_position_spans_the_pitches_held_at_the_airspeed():
    from fwexp.envs.observation import envelope_position
    from fwexp.sim.envelope import Envelope
    env = Envelope(airspeeds_mps=(15.0, 25.0), pitch_min_deg=(-10.0, -6.0), pitch_max_deg=(10.0, 14.0),
                   altitude_m=1000.0, aircraft="x8")
    assert envelope_position(env, -10.0, 15.0) == -1.0 and envelope_position(env, 10.0, 15.0) == 1.0
    assert envelope_position(env, 2.0, 20.0) == pytest.approx(0.0)  # range [-8, 12] at 20 m/s
    assert envelope_position(env, 14.0, 30.0) == 1.0  # the airspeed clamped into the trimmed ones


def test_setpoint_in_envelope_is_the_setpoints_place_and_moves_with_it():
    from fwexp.envs.observation import envelope_position
    from fwexp.sim.envelope import envelope
    env = AttitudeEnv(features=["pitch_err_deg", "setpoint_in_envelope"], history=1)
    level = envelope("x8", 1000.0, 500)
    options = {"setpoints": [{"t_s": 0.0, "roll_deg": 0.0, "pitch_deg": 2.0, "airspeed_mps": 17.0},
                             {"t_s": 0.1, "pitch_deg": 8.0, "airspeed_mps": 21.0}]}
    obs, _ = env.reset(seed=0, options=options)
    seen = [obs[0, 1]] + [env.step(env.action)[0][0, 1] for _ in range(20)]
    first, second = (envelope_position(level, p, v) for p, v in ((2.0, 17.0), (8.0, 21.0)))
    np.testing.assert_allclose(seen, [first] * 10 + [second] * 11, rtol=1e-6)
    assert first != pytest.approx(second)


def test_nan_action_names_the_channel_and_large_actions_are_clipped():
    env = AttitudeEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="elevator"):
        env.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="throttle"):
        env.step(np.array([0.0, 0.0, np.inf]))
    env.step(np.array([5.0, -7.0, 0.5]))
    assert env.action.tolist() == [1.0, -1.0, 0.5]


def test_same_seed_replays_exactly_and_other_seeds_differ():
    env = AttitudeEnv(wind="moderate")
    actions = np.random.default_rng(3).uniform(-0.3, 0.3, (200, 3))
    a = fly(env, actions, seed=11)
    fly(env, actions[::-1], seed=5)  # an unrelated episode in between must leave no trace
    b = fly(env, actions, seed=11)
    c = fly(env, actions, seed=12)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_fixed_initial_state_and_step_schedule_are_honoured():
    env = AttitudeEnv()
    options = {"initial": {"roll_deg": 12.0, "pitch_deg": 3.0, "airspeed_mps": 18.0, "p_dps": 5.0},
               "setpoints": [{"t_s": 0.0, "roll_deg": -10.0, "pitch_deg": 2.0, "airspeed_mps": 19.0},
                             {"t_s": 0.5, "roll_deg": 15.0}]}
    _, info = env.reset(seed=0, options=options)
    s = info["state"]
    assert s["roll_deg"] == pytest.approx(12.0, abs=1e-6)
    assert s["pitch_deg"] == pytest.approx(3.0, abs=1e-6)
    assert s["airspeed_mps"] == pytest.approx(18.0, abs=1e-6)
    assert s["p_dps"] == pytest.approx(5.0, abs=1e-6)
    assert info["setpoint"] == {"roll_deg": -10.0, "pitch_deg": 2.0, "airspeed_mps": 19.0}
    for _ in range(50):
        _, _, _, _, info = env.step(env.action)
    assert info["t_s"] == pytest.approx(0.5)
    assert info["setpoint"] == {"roll_deg": 15.0, "pitch_deg": 2.0, "airspeed_mps": 19.0}


def test_missing_initial_fields_mean_trimmed_level_flight():
    env = AttitudeEnv()
    _, info = env.reset(seed=0, options=LEVEL_20)
    for _ in range(300):  # 3 s holding the trim commands
        _, _, terminated, _, info = env.step(env.action)
    s = info["state"]
    assert not terminated
    assert abs(s["roll_deg"]) < 2 and abs(s["q_dps"]) < 2 and abs(s["airspeed_mps"] - 20) < 0.5


def test_sine_schedule():
    env = AttitudeEnv()
    _, info = env.reset(seed=0, options={"sines": {"roll_deg": {"amplitude": 10.0, "period_s": 4.0, "offset": 0.0}}})
    values = []
    for _ in range(100):
        *_, info = env.step(env.action)
        values.append(info["setpoint"]["roll_deg"])
    assert values[99] == pytest.approx(10.0 * np.sin(2 * np.pi * 1.0 / 4.0))
    assert max(values) == pytest.approx(10.0, abs=1e-6)


def test_reward_is_eq9_with_components_in_info():
    env = AttitudeEnv()
    env.reset(seed=0, options={"initial": {"roll_deg": 0.0, "airspeed_mps": 20.0},
                               "setpoints": [{"t_s": 0.0, "roll_deg": 40.0, "pitch_deg": 5.0, "airspeed_mps": 25.0}]})
    _, reward, _, _, info = env.step(env.action)
    s = info["state"]  # the expectation: from the commanded setpoint and the flown state, by eq. (9)
    roll = min(abs(40.0 - s["roll_deg"]) / 50, 0.5)  # ~0.8, capped
    pitch = min(abs(5.0 - s["pitch_deg"]) / 25, 0.25)
    airspeed = min(abs(25.0 - s["airspeed_mps"]) / 40, 0.25)
    assert roll == 0.5 and 0 < pitch < 0.25 and 0 < airspeed < 0.25
    assert reward == pytest.approx(-(roll + pitch + airspeed), abs=1e-12)
    assert info["reward_components"] == pytest.approx({"roll": -roll, "pitch": -pitch, "airspeed": -airspeed, "smoothness": 0.0}, abs=1e-12)


def test_reward_params_change_at_run_time_through_a_vecenv():
    venv = DummyVecEnv([lambda: AttitudeEnv()])
    venv.reset()
    new = venv.env_method("set_reward_params", mu={"roll": 5.0}, lam={"pitch": 1.0})[0]
    assert new["mu"]["roll"] == 5.0 and new["lam"]["pitch"] == 1.0 and new["mu"]["pitch"] == 25.0
    with pytest.raises(ValueError, match="mu.roll"):
        venv.env_method("set_reward_params", mu={"roll": 0.0})
    with pytest.raises(ValueError, match="lam.airspeed"):
        venv.env_method("set_reward_params", lam={"airspeed": -0.1})


@pytest.mark.parametrize("kwargs,options,reason", [
    ({"max_pitch_deg": 10.0}, {"initial": {"pitch_deg": 20.0}}, "pitch_limit"),
    ({"max_rate_dps": 20.0}, {"initial": {"p_dps": 40.0}}, "rate_limit"),
    ({"altitude_floor_m": 1500.0}, None, "altitude_floor"),
])
def test_termination_names_its_reason(kwargs, options, reason):
    env = AttitudeEnv(**kwargs)
    env.reset(seed=0, options=options)
    _, _, terminated, truncated, info = env.step(env.action)
    assert terminated and not truncated
    assert info["termination"] == reason


def test_non_finite_state_terminates_without_crashing():
    env = AttitudeEnv()
    env.reset(seed=0)
    env._read[0] = lambda: float("nan")  # a JSBSim blow-up, injected
    obs, reward, terminated, _, info = env.step(env.action)
    assert terminated and info["termination"] == "non_finite"
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert obs[-1][0] == 0.0  # the NaN roll is written as 0
    assert reward == -1.0


def test_time_limit_truncates_at_2000_steps():
    env = gym.make(fwexp.ENV_ID)
    env.reset(seed=0, options=LEVEL_20)
    trim = env.unwrapped.action.copy()
    for k in range(2000):
        _, _, terminated, truncated, _ = env.step(trim)
        assert not terminated
    assert truncated


def test_conventional_aircraft_has_a_rudder_channel():
    env = gym.make(fwexp.ENV_ID, aircraft="c172p")
    assert env.unwrapped.aircraft.channel_names == ("aileron", "elevator", "throttle", "rudder")
    assert env.action_space.shape == (4,)
    _, info = env.reset(seed=0)
    lo, hi = env.unwrapped.aircraft.airspeed_mps
    assert lo <= info["state"]["airspeed_mps"] <= hi
    for _ in range(100):
        env.step(env.action_space.sample())


def test_initial_airspeed_is_relative_to_the_mean_wind():
    from fwexp.sim.wind import ConstantWind

    env = AttitudeEnv(wind=ConstantWind(speed_mps=(8.0, 10.0), direction_deg=(0.0, 360.0)))
    for seed in range(3):
        _, info = env.reset(seed=seed, options={"initial": {"airspeed_mps": 17.0, "roll_deg": 20.0, "pitch_deg": 5.0}})
        assert info["state"]["airspeed_mps"] == pytest.approx(17.0, abs=1e-6)
        assert info["state"]["beta_deg"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("options", [
    {"sines": {"roll_deg": {"amplitude": 10.0, "period_s": 4.0}}},
    {"setpoints": [{"t_s": 0.0, "roll_deg": 10.0}]},
])
def test_a_schedule_without_initial_starts_in_trimmed_level_flight(options):
    """As a scenario file does: wings level at mid airspeed, trimmed pitch, no rates, whatever
    the seed; the channels the schedule leaves out hold that flight."""
    env = AttitudeEnv()
    trim = trim_table(env.aircraft, env.sim_hz, env.altitude_m).at(20.0)
    for seed in (0, 1):
        _, info = env.reset(seed=seed, options=options)
        level = {"roll_deg": 0.0, "pitch_deg": trim.alpha_deg, "airspeed_mps": 20.0, "p_dps": 0.0, "q_dps": 0.0,
                 "r_dps": 0.0}
        assert {k: info["state"][k] for k in level} == pytest.approx(level, abs=1e-6)
        assert info["setpoint"]["pitch_deg"] == pytest.approx(trim.alpha_deg)
        assert info["setpoint"]["airspeed_mps"] == 20.0


def test_without_options_start_and_setpoint_are_drawn_from_the_task_ranges():
    env = AttitudeEnv(initial={"roll_deg": [10.0, 11.0], "airspeed_mps": [16.0, 17.0]},
                      setpoint={"pitch_deg": [-3.0, -2.0]})
    starts = set()
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert 10.0 <= info["state"]["roll_deg"] <= 11.0 and 16.0 <= info["state"]["airspeed_mps"] <= 17.0
        assert -3.0 <= info["setpoint"]["pitch_deg"] <= -2.0
        starts.add(info["state"]["roll_deg"])
    assert len(starts) == 3


def _elevator_cmds(env, actions):
    """The elevator command JSBSim holds after each step (normalised, as the action)."""
    out = []
    for a in actions:
        env.step(a)
        out.append(env.sim["fcs/elevator-cmd-norm"])
    return out


def test_an_action_delay_holds_each_command_that_many_steps_then_flies_it():
    env = AttitudeEnv(episode_s=1.0, action_delay_s=0.03)  # 3 control steps at 100 Hz
    env.reset(seed=0)
    trim = env.action.copy()
    actions = [np.array([trim[0], e, trim[2]]) for e in (0.1, 0.2, 0.3, 0.4, 0.5)]
    flown = _elevator_cmds(env, actions)
    assert flown[:3] == pytest.approx([trim[1]] * 3)  # the delay's first steps fly the trim
    assert flown[3:] == pytest.approx([0.1, 0.2])
    assert env.action[1] == pytest.approx(0.5)  # the observation's previous action: the command
    undelayed = AttitudeEnv(episode_s=1.0)
    undelayed.reset(seed=0)
    assert _elevator_cmds(undelayed, actions) == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])


def test_a_delay_range_draws_per_reset_from_its_own_stream():
    ranged, fixed = AttitudeEnv(episode_s=1.0, action_delay_s=[0.0, 0.05]), AttitudeEnv(episode_s=1.0)
    drawn = []
    for seed in range(12):
        obs, _ = ranged.reset(seed=seed)
        drawn.append(ranged.commands.delay_steps)
        np.testing.assert_array_equal(obs, fixed.reset(seed=seed)[0])  # the start and setpoint draws unmoved
    assert set(drawn) <= set(range(6)) and len(set(drawn)) > 2
    assert [ranged.reset(seed=s)[1] and ranged.commands.delay_steps for s in range(12)] == drawn  # seeded


@pytest.mark.parametrize("bad", [-0.01, [0.05, 0.01], "x", [0.0], float("nan")])
def test_a_bad_action_delay_names_the_key(bad):
    with pytest.raises(ValueError, match="action_delay_s must be seconds >= 0"):
        AttitudeEnv(episode_s=1.0, action_delay_s=bad)
