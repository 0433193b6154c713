"""The deterministic actor of a trained SB3 policy as one plain ``torch.nn.Module``, for export.

:class:`DeterministicActor` computes what ``PolicyController.act`` flies: VecNormalize's
``normalize_obs`` (when training used it), SB3's ``policy.predict(obs, deterministic=True)``
(the Gaussian's mean; tanh-squashed for ``policy.squash=sde``, while ``tanh_mean`` has the
tanh inside ``action_net``; clipped to the action space) and the controller's clip to [-1, 1].
It holds copies of the policy's layers, so the model it came from is left as it is.
"""
from __future__ import annotations

import copy

import numpy as np
import torch as th
from torch import nn

from fwexp.nets.policies import TimeConv1d


def normalisation(normalizer, shape: tuple) -> tuple[np.ndarray, np.ndarray, float]:
    """(mean, 1 / std, clip) of VecNormalize's ``normalize_obs``: the identity without one."""
    if normalizer is None or not getattr(normalizer, "norm_obs", False):
        return np.zeros(shape), np.ones(shape), float("inf")
    rms = normalizer.obs_rms
    inv_std = 1.0 / np.sqrt(np.asarray(rms.var).reshape(shape) + normalizer.epsilon)
    return np.asarray(rms.mean).reshape(shape), inv_std, float(normalizer.clip_obs)


class DeterministicActor(nn.Module):
    """obs -> clip(squash(action_net(policy_net(extractor(normalise(obs))))), -1, 1).

    :param policy: an SB3 ``ActorCriticPolicy`` (``model.policy``); its layers are copied.
    :param normalizer: VecNormalize statistics (``obs_rms``, ``epsilon``, ``clip_obs``) or None.
    """

    def __init__(self, policy, normalizer=None):
        super().__init__()
        self.extractor = plain_convs(copy.deepcopy(policy.pi_features_extractor))
        self.policy_net = copy.deepcopy(policy.mlp_extractor.policy_net)
        self.action_net = copy.deepcopy(policy.action_net)
        self.tanh = bool(policy.squash_output)  # sde: SB3's squashed Gaussian, whose mode is tanh(mean)
        mean, inv_std, clip = normalisation(normalizer, tuple(policy.observation_space.shape))
        self.register_buffer("obs_mean", th.as_tensor(mean, dtype=th.float32))
        self.register_buffer("obs_inv_std", th.as_tensor(inv_std, dtype=th.float32))
        self.obs_clip = clip
        self.eval()

    def forward(self, obs: th.Tensor) -> th.Tensor:
        x = th.clamp((obs - self.obs_mean) * self.obs_inv_std, -self.obs_clip, self.obs_clip)
        mean = self.action_net(self.policy_net(self.extractor(x)))
        if self.tanh:
            mean = th.tanh(mean)
        return th.clamp(mean, -1.0, 1.0)


def plain_convs(module: nn.Module) -> nn.Module:
    """``module`` with every TimeConv1d replaced by the ``nn.Conv1d`` it equals (same weights):
    ONNX has Conv, and no unfold over a batch of unknown size."""
    for name, child in module.named_children():
        if isinstance(child, TimeConv1d):
            conv = nn.Conv1d(child.in_channels, child.out_channels, child.kernel_size, bias=child.bias is not None)
            conv.load_state_dict(child.state_dict())
            setattr(module, name, conv)
        else:
            plain_convs(child)
    return module
