"""The policy's filters (fwexp.envs.lowpass), a low-pass, a rate command and a slew limit: each filter, the
training wrapper, and the controller that flies a policy trained through it while a PID on the
same flights does not."""
import math

import numpy as np
import pytest

from fwexp.envs import AttitudeEnv
from fwexp.envs.lowpass import ActionLowpass, LowpassWrapper, channel_values, filters

NAMES = ("aileron", "elevator", "throttle")


@pytest.mark.parametrize("flatten", [True, False])
def test_the_filter_moves_a_named_channel_a_fraction_of_the_way_from_the_observed_action(flatten):
    env = AttitudeEnv(episode_s=1.0, flatten=flatten)
    obs, _ = env.reset(seed=0)
    last = env.action.copy()
    lowpass = ActionLowpass({"throttle": 0.1}, env)
    alpha = 1.0 - math.exp(-0.01 / 0.1)
    out = lowpass(obs, np.array([0.5, -3.0, 3.0]))  # beyond the bounds: clipped first
    assert out == pytest.approx([0.5, -1.0, last[2] + alpha * (1.0 - last[2])], abs=1e-6)
    obs, *_ = env.step(np.array([0.1, 0.2, -0.4]))  # the newest row is read, not an older one
    assert ActionLowpass({"throttle": 1e9}, env)(obs, np.zeros(3)) == pytest.approx([0.0, 0.0, -0.4], abs=1e-6)
    assert ActionLowpass({"throttle": 0.0}, env).alpha.tolist() == [1.0, 1.0, 1.0]  # tau 0: no filter


@pytest.mark.parametrize("taus, message", [
    ({"rudder": 0.1}, "policy.lowpass_s.rudder: not a channel of this aircraft"),
    ({"throttle": -0.1}, "policy.lowpass_s.throttle must be a finite number of seconds >= 0"),
    ({"throttle": float("nan")}, "policy.lowpass_s.throttle must be a finite"),
    (0.1, "policy.lowpass_s must be a mapping"),
])
def test_bad_time_constants_name_the_key(taus, message):
    with pytest.raises(ValueError, match=message):
        channel_values(taus, NAMES)


def test_a_policy_that_does_not_observe_its_action_cannot_filter_it():
    env = AttitudeEnv(episode_s=1.0, features=["roll_err_deg", "pitch_err_deg", "airspeed_err_mps"])
    with pytest.raises(ValueError, match="policy.lowpass_s: the policy must observe the action it filters"):
        ActionLowpass({"throttle": 0.1}, env)


def test_the_wrapper_applies_the_filtered_action():
    env = LowpassWrapper(AttitudeEnv(episode_s=1.0), {"throttle": 0.2})
    env.reset(seed=0)
    before = env.unwrapped.action.copy()
    for _ in range(2):
        env.step(np.array([before[0], before[1], 1.0]))
    after = env.unwrapped.action
    alpha = 1.0 - math.exp(-0.05)
    assert after[:2] == pytest.approx(before[:2])
    assert 1.0 - after[2] == pytest.approx((1.0 - alpha) ** 2 * (1.0 - before[2]), abs=1e-6)


@pytest.mark.parametrize("flatten", [True, False])
def test_a_rate_channel_moves_in_proportion_to_the_action_and_holds_at_zero(flatten):
    env = AttitudeEnv(episode_s=1.0, flatten=flatten)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([0.1, 0.2, 0.3]))
    rate = ActionLowpass(None, env, rates={"throttle": 4.0})  # 0.04 a step at |u| = 1
    assert rate(obs, np.array([0.5, -3.0, 0.0])) == pytest.approx([0.5, -1.0, 0.3], abs=1e-6)  # 0 holds
    assert rate(obs, np.array([0.0, 0.0, 0.5]))[2] == pytest.approx(0.32, abs=1e-6)
    assert rate(obs, np.array([0.0, 0.0, -7.0]))[2] == pytest.approx(0.26, abs=1e-6)  # u clipped to -1 first
    obs, *_ = env.step(np.array([0.0, 0.0, 0.99]))
    assert ActionLowpass(None, env, rates={"throttle": 100.0})(obs, np.ones(3))[2] == 1.0  # a setting stays in [-1, 1]


def test_a_rate_and_a_low_pass_filter_their_own_channels():
    env = AttitudeEnv(episode_s=1.0)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([0.1, 0.2, 0.3]))
    both = ActionLowpass({"elevator": 0.1}, env, rates={"throttle": 1.0})
    alpha = 1.0 - math.exp(-0.1)
    assert both(obs, np.array([1.0, 1.0, 1.0])) == pytest.approx([1.0, 0.2 + alpha * 0.8, 0.31], abs=1e-6)


@pytest.mark.parametrize("taus, rates, message", [
    ({"throttle": 0.1}, {"throttle": 2.0}, "policy.rate_per_s.throttle: the channel has a low-pass"),
    (None, {"rudder": 2.0}, "policy.rate_per_s.rudder: not a channel of this aircraft"),
    (None, {"throttle": -1.0}, "policy.rate_per_s.throttle must be a finite number of action units per second"),
    (None, [2.0], "policy.rate_per_s must be a mapping"),
])
def test_bad_rates_name_the_key(taus, rates, message):
    with pytest.raises(ValueError, match=message):
        filters(taus, rates, NAMES)
    assert filters(None, {"throttle": 0.0}, NAMES) == {}  # 0: no filter


def test_a_slew_limit_bounds_each_step_after_the_low_pass():
    env = AttitudeEnv(episode_s=1.0)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([0.1, 0.2, 0.3]))
    slew = ActionLowpass(None, env, slews={"throttle": 1.0})  # 0.01 a step
    assert slew(obs, np.array([0.5, -3.0, 1.0])) == pytest.approx([0.5, -1.0, 0.31], abs=1e-6)
    assert slew(obs, np.array([0.0, 0.0, 0.295]))[2] == pytest.approx(0.295, abs=1e-6)  # inside the limit: as asked
    both = ActionLowpass({"throttle": 0.1}, env, slews={"throttle": 100.0})  # the low-pass alone binds
    alpha = 1.0 - math.exp(-0.1)
    assert both(obs, np.array([0.0, 0.0, 1.0]))[2] == pytest.approx(0.3 + alpha * 0.7, abs=1e-6)
    tight = ActionLowpass({"throttle": 0.1}, env, slews={"throttle": 0.5})
    assert tight(obs, np.array([0.0, 0.0, -1.0]))[2] == pytest.approx(0.295, abs=1e-6)


@pytest.mark.parametrize("rates, slews, message", [
    ({"throttle": 2.0}, {"throttle": 1.0}, "policy.rate_per_s.throttle: the channel has a slew limit"),
    (None, {"rudder": 1.0}, "policy.slew_per_s.rudder: not a channel of this aircraft"),
    (None, {"throttle": -1.0}, "policy.slew_per_s.throttle must be a finite number of action units per second"),
])
def test_bad_slew_limits_name_the_key(rates, slews, message):
    with pytest.raises(ValueError, match=message):
        filters(None, rates, NAMES, slews)
    assert filters({"throttle": 0.1}, None, NAMES, {"throttle": 1.0}) == {"lowpass_s": {"throttle": 0.1},
                                                                          "slew_per_s": {"throttle": 1.0}}
