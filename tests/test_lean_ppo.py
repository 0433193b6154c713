"""LeanPPO acts as SB3's PPO does: the same first rollout from the same seed, to float32 rounding."""
from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from fwexp.envs import make_env
from fwexp.rl.lean_ppo import LeanPPO, RolloutNets
from fwexp.rl.policies import CnnMlpExtractor, TanhMeanPolicy

CNN = {"features_extractor_class": CnnMlpExtractor, "share_features_extractor": False}
POLICIES = {"mlp": ("MlpPolicy", {}, True), "tanh_mean": (TanhMeanPolicy, {}, True), "cnn": ("MlpPolicy", CNN, False)}


def venv(flatten: bool, n: int = 2):
    env = DummyVecEnv([lambda: make_env({"episode_s": 0.3, "flatten": flatten})] * n)  # a 30-step time limit
    env.seed(3)
    return env


def model(cls, name: str, n_steps: int = 40, **kw):
    policy, policy_kwargs, flatten = POLICIES[name]
    return cls(policy, venv(flatten), n_steps=n_steps, batch_size=40, n_epochs=1, seed=7, device="cpu",
               policy_kwargs={"log_std_init": -0.5, **policy_kwargs}, **kw)


def learned(cls, name: str, steps: int, **kw):
    """A model built and trained at once: the seed sets torch's global generator, which the next
    model's construction would reseed."""
    m = model(cls, name, **kw)
    m.learn(steps)
    return m


@pytest.mark.parametrize("name", POLICIES)
def test_rollout_nets_compute_the_policy(name):
    m = model(LeanPPO, name)
    obs = m.env.reset().astype(np.float32)
    nets = RolloutNets(m.policy)
    mean, values = nets(obs)
    actions, log_probs = nets.sample(mean)
    with th.no_grad():
        dist = m.policy.get_distribution(th.as_tensor(obs))
        np.testing.assert_allclose(mean, dist.distribution.mean.numpy(), atol=1e-6)
        np.testing.assert_allclose(values, m.policy.predict_values(th.as_tensor(obs)).numpy().ravel(), atol=1e-5)
        np.testing.assert_allclose(log_probs, dist.log_prob(th.as_tensor(actions)).numpy(), atol=1e-5)
    np.testing.assert_allclose(nets.values(obs), values, atol=0)


@pytest.mark.parametrize("name", POLICIES)
def test_first_rollout_is_sb3s(name):
    """Episodes of 30 steps in a 40-step rollout: resets and time-limit bootstrapping are in it."""
    a, b = (learned(cls, name, 40).rollout_buffer for cls in (LeanPPO, PPO))  # after the rollout's update
    np.testing.assert_allclose(a.actions, b.actions, atol=1e-5)
    np.testing.assert_allclose(a.observations, b.observations, atol=1e-5)
    np.testing.assert_allclose(a.rewards, b.rewards, atol=1e-5)  # the bootstrapped time-limit steps too
    np.testing.assert_allclose(a.values, b.values, atol=1e-5)
    np.testing.assert_allclose(a.log_probs, b.log_probs, atol=1e-4)
    np.testing.assert_allclose(a.returns, b.returns, atol=1e-4)
    assert a.episode_starts[30].all()  # every flight reached its time limit inside the rollout


def test_a_seed_fixes_the_run():
    runs = []
    for _ in range(2):
        m = learned(LeanPPO, "mlp", 80)
        runs.append(th.cat([p.detach().flatten() for p in m.policy.parameters()]))
    assert th.equal(*runs)


def test_gsde_takes_sb3s_path():
    lean, sb3 = (learned(cls, "mlp", 40, use_sde=True) for cls in (LeanPPO, PPO))
    np.testing.assert_array_equal(lean.rollout_buffer.actions, sb3.rollout_buffer.actions)
