"""The CnnMlp extractor's shapes and the tanh-mean policy (fwexp.nets.policies)."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from fwexp.nets.policies import CnnMlpExtractor, TanhMeanPolicy, policy_spec


def box(shape):
    return gym.spaces.Box(-1.0, 1.0, shape, dtype=np.float32)


@pytest.mark.parametrize("history,features,kernels,out", [(5, 14, (3, 3), 64), (10, 12, (4, 2), 32), (3, 14, (2, 2), 16)])
def test_extractor_output_shapes(history, features, kernels, out):
    ex = CnnMlpExtractor(box((history, features)), conv_channels=(8, 16), kernel_sizes=kernels, linear=(48, out))
    assert ex.features_dim == out
    y = ex(torch.zeros(7, history, features))
    assert tuple(y.shape) == (7, out)
    conv_out = ex.conv(torch.zeros(7, features, history))  # features are the conv channels, time the length
    assert tuple(conv_out.shape) == (7, 16 * (history - sum(k - 1 for k in kernels)))


def test_extractor_convolves_along_time_not_features():
    ex = CnnMlpExtractor(box((5, 14)), conv_channels=(4, 4), kernel_sizes=(3, 3), linear=(8, 8))
    first = ex.conv[0]
    assert first.in_channels == 14 and first.kernel_size == (3,)


@pytest.mark.parametrize("kwargs,message", [
    ({"observation_space": box((70,))}, "task.flatten=false"),
    ({"observation_space": box((5, 14)), "kernel_sizes": (3, 4)}, "policy.extractor.kernel_sizes"),
    ({"observation_space": box((5, 14)), "linear": (64,)}, "policy.extractor.linear"),
    ({"observation_space": box((5, 14)), "activation": "gelu"}, "policy.extractor.activation"),
])
def test_extractor_bad_sizes_name_the_key(kwargs, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        CnnMlpExtractor(**kwargs)


def test_tanh_mean_policy_bounds_the_deterministic_action():
    cls, kwargs, extra = policy_spec({"squash": "tanh_mean", "activation": "tanh", "net_arch": [], "log_std_init": 0.0,
                                      "ortho_init": True, "share_features_extractor": True, "extractor": None})
    assert cls is TanhMeanPolicy and extra == {}
    policy = cls(box((5, 14)), gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32), lambda _: 1e-3, **kwargs)
    with torch.no_grad():
        for p in policy.action_net.parameters():
            p.fill_(50.0)  # a mean far outside [-1, 1] before the tanh
        action, _ = policy.predict(np.ones((5, 14), dtype=np.float32), deterministic=True)
    assert np.all(np.abs(action) <= 1.0) and np.all(np.abs(action) > 0.99)


def test_policy_spec_modes():
    base = {"activation": "relu", "net_arch": {"pi": [8], "vf": [8]}, "log_std_init": -1.0, "ortho_init": False,
            "share_features_extractor": False, "extractor": {"conv_channels": [4, 4], "kernel_sizes": [3, 3], "linear": [8, 8]}}
    cls, kwargs, extra = policy_spec({**base, "squash": "sde"})
    assert kwargs["squash_output"] and extra == {"use_sde": True} and kwargs["features_extractor_class"] is CnnMlpExtractor
    with pytest.raises(ValueError, match="policy.squash: unknown 'sigmoid'"):
        policy_spec({**base, "squash": "sigmoid"})


def test_time_conv_is_conv1d():
    from fwexp.nets.policies import TimeConv1d

    torch.manual_seed(0)
    conv = TimeConv1d(14, 8, 3)
    x = torch.randn(6, 14, 5)
    expected = torch.nn.functional.conv1d(x, conv.weight, conv.bias)
    torch.testing.assert_close(conv(x), expected)
    assert isinstance(conv, torch.nn.Conv1d)  # same parameters and state dict keys
    assert set(conv.state_dict()) == {"weight", "bias"}  # its gather index is not saved with a model
    for length in (5, 7):  # one dense matrix per input length
        x = torch.randn(3, 14, length)
        ours = torch.autograd.grad((conv(x) ** 2).sum(), (conv.weight, conv.bias))
        plain = torch.autograd.grad((torch.nn.functional.conv1d(x, conv.weight, conv.bias) ** 2).sum(),
                                    (conv.weight, conv.bias))
        for a, b in zip(ours, plain):
            torch.testing.assert_close(a, b)


def test_the_foreach_adam_updates_as_sb3s_adam_bit_for_bit():
    """policy_spec's Adam (foreach) against the one SB3 builds for PPO (eps 1e-5): one update each."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from fwexp.envs import make_env
    from fwexp.nets.policies import ADAM

    def updated(policy_kwargs):
        env = DummyVecEnv([lambda: make_env({"episode_s": 0.3})] * 2)
        env.seed(3)
        m = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=7, device="cpu", policy_kwargs=policy_kwargs)
        m.learn(64)
        return m.policy.optimizer, torch.cat([p.detach().flatten() for p in m.policy.parameters()])

    ours, after = updated({"optimizer_kwargs": dict(ADAM)})
    sb3s, expected = updated({})
    assert ours.defaults["foreach"] and not sb3s.defaults["foreach"]
    assert ours.defaults["eps"] == sb3s.defaults["eps"] == 1e-5
    assert torch.equal(after, expected)
