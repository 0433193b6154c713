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
