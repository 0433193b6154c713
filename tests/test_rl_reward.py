"""Bøhn et al.'s action-smoothness term of the reward (fwexp.envs.rewards), off in `paper`."""
import pytest

from fwexp.envs import AttitudeEnv
from fwexp.envs.rewards import TrackingReward, load_reward


def test_smoothness_part_is_linear_then_capped():
    r = TrackingReward(smoothness={"mu": 0.5, "lam": 0.2})
    total, parts = r([0.0, 0.0, 0.0], action_change=0.05)
    assert parts[3] == pytest.approx(-0.1) and total == pytest.approx(-0.1)
    assert r([0.0, 0.0, 0.0], action_change=3.0)[1][3] == pytest.approx(-0.2)
    assert r.worst == pytest.approx(-1.2)
    assert TrackingReward()([0.0, 0.0, 0.0], action_change=2.0)[1][3] == 0.0  # the paper's reward: off


def test_bad_smoothness_values_name_the_key():
    with pytest.raises(ValueError, match=r"reward.smoothness.mu must be finite and > 0"):
        TrackingReward(smoothness={"mu": 0.0})
    with pytest.raises(ValueError, match=r"reward.smoothness: unknown \['weight'\]"):
        load_reward({"smoothness": {"weight": 1.0}})
    with pytest.raises(ValueError, match=r"unknown reward key\(s\) \['schedule'\]"):
        load_reward({"schedule": {"name": "linear"}})  # the trainer's key never reaches the env


def test_env_charges_the_summed_action_change():
    env = AttitudeEnv(reward={"smoothness": {"mu": 1.0, "lam": 0.5}}, episode_s=1.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.action)  # the trim action again: no change
    assert info["reward_components"]["smoothness"] == 0.0
    jump = env.action.copy()
    jump[0] = min(jump[0] + 0.3, 1.0) if jump[0] < 0.7 else jump[0] - 0.3
    _, reward, _, _, info = env.step(jump)
    assert info["reward_components"]["smoothness"] == pytest.approx(-0.3)
    assert sum(info["reward_components"].values()) == pytest.approx(reward)


def test_weights_scale_each_channels_change_in_the_sum():
    env = AttitudeEnv(reward={"smoothness": {"mu": 1.0, "lam": 5.0, "weights": {"aileron": 0.5, "throttle": 3.0}}},
                      episode_s=1.0)
    env.reset(seed=0)
    moved = env.action.copy()
    for i in range(3):  # each channel 0.2 towards the middle of its range
        moved[i] += -0.2 if moved[i] > 0 else 0.2
    _, _, _, _, info = env.step(moved)
    assert info["reward_components"]["smoothness"] == pytest.approx(-(0.5 + 1.0 + 3.0) * 0.2)
    assert env.reward.params()["smoothness"]["weights"] == {"aileron": 0.5, "throttle": 3.0}


def test_bad_weights_name_the_key():
    with pytest.raises(ValueError, match=r"reward.smoothness.weights.elevator must be finite and >= 0 \(got -1.0\)"):
        load_reward({"smoothness": {"weights": {"elevator": -1}}})
    with pytest.raises(ValueError, match=r"reward.smoothness.weights must be a mapping"):
        load_reward({"smoothness": {"weights": 2.0}})
    with pytest.raises(ValueError, match=r"reward.smoothness.weights.rudder: not a channel of this aircraft"):
        AttitudeEnv(reward={"smoothness": {"weights": {"rudder": 1.0}}}, episode_s=1.0)


def test_on_sample_charges_the_change_of_the_action_as_handed_not_as_applied():
    env = AttitudeEnv(reward={"smoothness": {"mu": 1.0, "lam": 5.0, "charge": "sample"}}, episode_s=1.0)
    env.reset(seed=0)
    beyond = env.action.copy()
    beyond[2] = 3.0  # a throttle sample beyond full power: full power is applied
    env.step(beyond)
    beyond[2] = 2.0  # still full power applied, but the sample moved by 1
    _, _, _, _, info = env.step(beyond)
    assert env.action[2] == 1.0
    assert info["reward_components"]["smoothness"] == pytest.approx(-1.0)
    flown = AttitudeEnv(reward={"smoothness": {"mu": 1.0, "lam": 5.0}}, episode_s=1.0)
    flown.reset(seed=0)
    flown.step(beyond)
    _, _, _, _, info = flown.step(beyond * [1, 1, 1.5])  # on the applied action: no change at the bound
    assert info["reward_components"]["smoothness"] == 0.0
    with pytest.raises(ValueError, match=r"reward.smoothness.charge must be one of flown, sample \(got 'raw'\)"):
        load_reward({"smoothness": {"charge": "raw"}})


def test_alive_bonus_is_added_to_steps_that_fly_on_and_not_to_the_last():
    r = TrackingReward(alive=1.0)
    total, parts = r([100.0, 50.0, 80.0])  # every channel beyond its cap
    assert total == pytest.approx(1.0 - 1.0) and parts[:3] == [-0.5, -0.25, -0.25]
    with pytest.raises(ValueError, match="reward.alive must be finite and >= 0"):
        TrackingReward(alive=-1)
    assert load_reward({"alive": 0.5}).alive == 0.5 and load_reward(None).alive == 0.0


def test_a_terminating_step_earns_no_alive_bonus():
    import gymnasium as gym
    import numpy as np

    import fwexp  # noqa: F401

    env = gym.make("fwexp/Attitude-v0", reward={"alive": 1.0}, max_pitch_deg=5.0).unwrapped
    env.reset(seed=0, options={"initial": {"pitch_deg": 4.9, "q_dps": 60.0}})
    for _ in range(200):
        _, reward, terminated, _, info = env.step(np.array([0.0, -1.0, 0.5]))
        if terminated:
            break
    assert terminated and info["termination"] == "pitch_limit"
    assert reward == pytest.approx(sum(info["reward_components"].values()))  # no +1 on the last step


def test_band_charge_is_zero_inside_the_band_then_ramps_to_its_weight_at_twice_it():
    plain, banded = TrackingReward(), TrackingReward(band=0.5)
    inside = [4.9, -4.9, 1.9]  # deg, deg, m/s: inside the 5 / 5 / 2 bands
    assert banded(inside) == plain(inside)
    _, p0 = plain([7.5, 0.0, -3.0])  # half-way to twice the band on roll and airspeed
    _, p1 = banded([7.5, 0.0, -3.0])
    assert [b - a for a, b in zip(p0, p1)] == pytest.approx([-0.25, 0.0, -0.25, 0.0])
    _, far = banded([100.0, 50.0, 80.0])  # beyond twice every band: the whole weight, on top of each cap
    assert far[:3] == pytest.approx([-1.0, -0.75, -0.75])
    assert banded.worst == pytest.approx(-2.5) and banded.worst_parts()[:3] == pytest.approx(far[:3])
    assert load_reward({"band": 0.5}).params()["band"] == 0.5 and load_reward(None).band == 0.0


def test_bad_band_weight_names_the_key():
    with pytest.raises(ValueError, match="reward.band must be finite and >= 0"):
        TrackingReward(band=-0.1)


def test_a_mean_s_channel_reads_its_errors_exponential_mean_from_the_first_error():
    r = TrackingReward(mu={"airspeed": 1.0}, lam={"airspeed": 10.0}, mean_s={"airspeed": 0.05})
    r.set_step(0.01)  # gain 0.2 a step
    r.start([0.0, 0.0, 2.0])
    mean = 2.0
    for e in (2.0, -3.0, 0.5, 0.5):
        mean += 0.2 * (e - mean)
        _, parts = r([1.0, 0.0, e])
        assert parts[2] == pytest.approx(-abs(mean))  # airspeed: the mean
        assert parts[0] == pytest.approx(-1.0 / 50.0)  # roll, not named: its error
    assert r.params()["mean_s"] == {"airspeed": 0.05} and TrackingReward().params()["mean_s"] == {}


def test_bad_mean_s_names_the_key_and_a_bare_reward_refuses_to_guess_the_step():
    with pytest.raises(ValueError, match=r"reward.mean_s.yaw: unknown channel"):
        TrackingReward(mean_s={"yaw": 0.5})
    with pytest.raises(ValueError, match=r"reward.mean_s.airspeed must be finite and > 0"):
        load_reward({"mean_s": {"airspeed": 0.0}})
    with pytest.raises(ValueError, match=r"reward.mean_s.airspeed must be >= the control step 0.01 s"):
        AttitudeEnv(reward={"mean_s": {"airspeed": 0.001}}, episode_s=1.0)
    with pytest.raises(RuntimeError, match=r"reward.mean_s: set_step\(\) was not called"):
        TrackingReward(mean_s={"airspeed": 0.5})([0.0, 0.0, 1.0])


def test_env_charges_the_airspeed_errors_mean_in_flight():
    """Real JSBSim, gusty air: the airspeed part is the exponential mean of the errors the env reports."""
    env = AttitudeEnv(wind="moderate", reward={"mean_s": {"airspeed": 0.5}, "mu": {"airspeed": 1.0},
                                               "lam": {"airspeed": 100.0}}, episode_s=2.0)
    _, info = env.reset(seed=3, options={"setpoints": [{"t_s": 0.0, "airspeed_mps": 22.0}]})
    mean, seen = info["errors"]["airspeed_mps"], []
    for _ in range(150):
        _, _, terminated, _, info = env.step(env.action)
        e = info["errors"]["airspeed_mps"]
        mean += 0.02 * (e - mean)
        assert info["reward_components"]["airspeed"] == pytest.approx(-abs(mean))
        seen.append(abs(e - mean))
        assert not terminated
    assert max(seen) > 0.05  # the turbulence moved the error off its mean: the test tells them apart


def test_huber_is_quadratic_within_h_then_linear_and_continuous():
    plain, rounded = TrackingReward(), TrackingReward(huber={"airspeed": 1.0})
    mu = 40.0  # the paper's airspeed mu
    for e, charged in ((0.0, 0.0), (0.5, 0.125), (-0.5, 0.125), (1.0, 0.5), (3.0, 2.5), (-3.0, 2.5)):
        assert rounded([0.0, 0.0, e])[1][2] == pytest.approx(-charged / mu)
    assert rounded([2.0, -1.0, 0.3])[1][:2] == plain([2.0, -1.0, 0.3])[1][:2]  # roll and pitch: |e|
    assert rounded([0.0, 0.0, 1e3])[1][2] == plain([0.0, 0.0, 1e3])[1][2] == -0.25  # the cap
    assert load_reward({"huber": {"airspeed": 1.0}}).params()["huber"] == {"airspeed": 1.0}
    with pytest.raises(ValueError, match=r"reward.huber.airspeed must be finite and > 0"):
        TrackingReward(huber={"airspeed": -1.0})
