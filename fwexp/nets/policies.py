"""The paper's CnnMlpPolicy as SB3 parts, and how its actions are squashed to [-1, 1].

:class:`CnnMlpExtractor` reads the (m, N) history (m time rows, N features): two 1-D
convolutions slide along the time axis with the features as input channels, then two fully
connected layers. SB3's actor and value heads (``net_arch``) sit on top.

Squashing (``policy.squash``), and why the default is ``tanh_mean``:

- ``tanh_mean``: the Gaussian's *mean* goes through tanh (:class:`TanhMeanPolicy`); samples
  around it are clipped to [-1, 1] by SB3 before they reach the env. PPO's probability ratio
  stays that of a plain Gaussian (exact, cheap), and the deterministic action a trained
  controller flies is tanh-bounded, as the paper says. Exploration noise at the bounds is
  clipped, so the log-probability of a clipped sample is that of the unclipped one (SB3's
  usual Box handling).
- ``clip``: SB3's default: an unbounded mean, samples clipped. The mean can drift far outside
  [-1, 1] and then saturate (bang-bang actions).
- ``sde``: SB3's ``squash_output=True``: a true tanh-squashed distribution, which SB3 only
  offers with generalised state-dependent exploration (gSDE); slower and a different noise.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from fwexp.envs.commands import by_channel_name

SQUASH_MODES = ("tanh_mean", "clip", "sde")
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}


def conv_layout(in_channels: int, out_channels: int, k: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    """The dense (C_in L, C_out L_out) matrix of a stride-1, unpadded Conv1d over ``length``
    steps, as (where each entry comes from in the flat (C_out, C_in, k) weight, which entries
    are not 0); rows and columns in (channel, time) order, as ``reshape`` flattens."""
    out_length = length - k + 1
    flat = np.arange(out_channels * in_channels * k).reshape(out_channels, in_channels, k).transpose(1, 2, 0)
    index = np.zeros((in_channels, length, out_channels, out_length), np.int64)
    mask = np.zeros(index.shape, bool)
    for t in range(out_length):  # output step t reads input steps t .. t + k - 1
        index[:, t:t + k, :, t] = flat
        mask[:, t:t + k, :, t] = True
    return index.reshape(in_channels * length, -1), mask.reshape(in_channels * length, -1)


class TimeConv1d(nn.Conv1d):
    """An ``nn.Conv1d`` (stride 1, no padding; same parameters) computed as one dense matrix
    product: over a fixed length a convolution is a linear map, whose (C_in L, C_out L_out)
    matrix is gathered from the weights at each call (so gradients flow to them). On CPU at
    these sizes it is several times faster than the oneDNN convolution, and forward plus
    backward take about 0.8 of the unfolded-windows product (batch 256, measured)."""

    def forward(self, x: th.Tensor) -> th.Tensor:
        batch, _, length = x.shape
        index, mask = self._gather(length)
        matrix = self.weight.reshape(-1)[index] * mask
        out_length = length - self.kernel_size[0] + 1
        out = x.reshape(batch, -1) @ matrix
        if self.bias is not None:
            out = out + self.bias.repeat_interleave(out_length)
        return out.reshape(batch, self.out_channels, out_length)  # as Conv1d

    def _gather(self, length: int) -> tuple[th.Tensor, th.Tensor]:
        """:func:`conv_layout` as tensors, built once per input length (not parameters: nothing
        is saved with the model)."""
        cache = self.__dict__.setdefault("_dense_index", {})
        if length not in cache:
            index, mask = conv_layout(self.in_channels, self.out_channels, self.kernel_size[0], length)
            cache[length] = (th.from_numpy(index), th.from_numpy(mask).to(self.weight.dtype))
        return cache[length]


class CnnMlpExtractor(BaseFeaturesExtractor):
    """Two Conv1d over the time axis of an (m, N) observation, then two Linear layers.

    :param observation_space: a Box of shape (history m, features N).
    :param conv_channels: output channels of the two convolutions.
    :param kernel_sizes: their kernel lengths in time steps (each <= the rows it sees; no padding).
    :param linear: widths of the two fully connected layers; the last is ``features_dim``.
    :param activation: ``tanh``, ``relu`` or ``elu`` after every layer.
    """

    def __init__(self, observation_space: gym.spaces.Box, conv_channels: Sequence[int] = (32, 32),
                 kernel_sizes: Sequence[int] = (3, 3), linear: Sequence[int] = (128, 64), activation: str = "relu"):
        shape = tuple(observation_space.shape)
        if len(shape) != 2:
            raise ValueError(f"policy.extractor: CnnMlp needs a (history, features) observation, got shape {shape} "
                             f"(set task.flatten=false)")
        for key, values in (("conv_channels", conv_channels), ("kernel_sizes", kernel_sizes), ("linear", linear)):
            if len(values) != 2 or min(values) < 1:
                raise ValueError(f"policy.extractor.{key}: two positive sizes (got {list(values)})")
        if activation not in ACTIVATIONS:
            raise ValueError(f"policy.extractor.activation: unknown '{activation}' (allowed: {', '.join(ACTIVATIONS)})")
        rows, features = shape
        out_rows = rows - (kernel_sizes[0] - 1) - (kernel_sizes[1] - 1)
        if out_rows < 1:
            raise ValueError(f"policy.extractor.kernel_sizes: {list(kernel_sizes)} are too long for a history "
                             f"of {rows} rows (their lengths - 1 must sum to < {rows})")
        super().__init__(observation_space, features_dim=int(linear[1]))
        act = ACTIVATIONS[activation]
        self.conv = nn.Sequential(
            TimeConv1d(features, conv_channels[0], kernel_sizes[0]), act(),
            TimeConv1d(conv_channels[0], conv_channels[1], kernel_sizes[1]), act(),
            nn.Flatten())
        self.linear = nn.Sequential(nn.Linear(conv_channels[1] * out_rows, linear[0]), act(),
                                    nn.Linear(linear[0], linear[1]), act())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        # (batch, m, N) -> (batch, N, m): features are the channels, time the length
        return self.linear(self.conv(observations.transpose(1, 2)))


class TanhMeanPolicy(ActorCriticPolicy):
    """SB3's actor-critic with tanh on the Gaussian's mean (``policy.squash=tanh_mean``)."""

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        # same Linear parameters (already in the optimizer), bounded output
        self.action_net = nn.Sequential(self.action_net, nn.Tanh())


def channel_log_std(value, channel_names: Sequence[str]) -> list[float] | None:
    """``policy.log_std_init`` as one number per action channel, in ``channel_names`` order, or
    None when it is one number for all (SB3's own ``log_std_init``).

    :param value: a number; a list, one per channel; or a mapping by channel name
        (``{default: -1.0, throttle: -0.5}``, which holds for any aircraft), ``default`` for
        the channels it does not name.
    """
    where = "policy.log_std_init"
    if isinstance(value, Mapping):
        value = by_channel_name(value, channel_names, where)
    if isinstance(value, (list, tuple)):
        if not value or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise ValueError(f"{where}: a number, one per channel or by channel name (got {value})")
        if len(value) != len(channel_names):
            raise ValueError(f"{where}: {len(value)} values for {len(channel_names)} action channels "
                             f"({', '.join(channel_names)})")
        return [float(v) for v in value]
    return None


def per_channel(value) -> bool:
    """Whether ``policy.log_std_init`` sets each channel apart (a list or a mapping)."""
    return isinstance(value, (list, tuple, Mapping))


def set_channel_log_std(model, policy_cfg: dict, channel_names: Sequence[str]) -> None:
    """Start the Gaussian's log std per action channel (``policy.log_std_init: {throttle: -0.5}``):
    a throttle can explore wider than the surfaces (docs/PAPER.md, what limits the policy)."""
    values = channel_log_std(policy_cfg["log_std_init"], channel_names)
    if values is None:
        return
    log_std = model.policy.log_std
    if log_std.shape != (len(values),):
        raise ValueError(f"policy.log_std_init: {len(values)} values for {log_std.shape[0]} action channels")
    with th.no_grad():
        log_std.copy_(th.tensor(values, dtype=log_std.dtype))


# SB3's Adam for PPO (eps 1e-5, which SB3 sets only when no optimizer_kwargs are given), stepping
# all tensors in one foreach call: the same arithmetic, bit for bit, in about 3/4 of the update.
ADAM = {"eps": 1e-5, "foreach": True}


class NoOptimizer:
    """Stands in for the optimizer SB3's policy builds: a policy that is flown never steps one."""

    def __init__(self, params, **kwargs):
        pass


def policy_spec(policy_cfg: dict) -> tuple[type, dict, dict]:
    """(policy class, policy_kwargs, extra PPO kwargs) from a ``conf/policy`` mapping.

    :param policy_cfg: plain data: squash, activation, net_arch, log_std_init, ortho_init,
        share_features_extractor, extractor (CnnMlpExtractor kwargs or null for SB3's flatten).
    """
    squash = policy_cfg["squash"]
    if squash not in SQUASH_MODES:
        raise ValueError(f"policy.squash: unknown '{squash}' (allowed: {', '.join(SQUASH_MODES)})")
    activation = policy_cfg["activation"]
    if activation not in ACTIVATIONS:
        raise ValueError(f"policy.activation: unknown '{activation}' (allowed: {', '.join(ACTIVATIONS)})")
    split = per_channel(policy_cfg["log_std_init"])
    if split and squash == "sde":
        raise ValueError("policy.log_std_init: one number per channel needs squash clip or tanh_mean "
                         "(sde's std is a matrix); with sde give one number, e.g. policy.log_std_init=-1.0")
    kwargs = {"net_arch": policy_cfg["net_arch"], "activation_fn": ACTIVATIONS[activation],
              "log_std_init": 0.0 if split else float(policy_cfg["log_std_init"]),
              "ortho_init": bool(policy_cfg["ortho_init"]),
              "share_features_extractor": bool(policy_cfg["share_features_extractor"]),
              "optimizer_kwargs": dict(ADAM)}
    if policy_cfg.get("extractor") is not None:
        kwargs.update(features_extractor_class=CnnMlpExtractor, features_extractor_kwargs=dict(policy_cfg["extractor"]))
    extra = {}
    if squash == "sde":
        kwargs["squash_output"] = True
        extra["use_sde"] = True
    return (TanhMeanPolicy if squash == "tanh_mean" else ActorCriticPolicy), kwargs, extra


def sac_policy_spec(policy_cfg: dict) -> tuple[str, dict, dict]:
    """(policy, policy_kwargs, extra SAC kwargs) from a ``conf/policy`` mapping: SAC's own
    tanh-squashed Gaussian, the actor on ``net_arch.pi``, each critic on ``net_arch.vf`` (a
    list: both); ``ortho_init`` is PPO's and not used."""
    if policy_cfg["squash"] == "sde":
        raise ValueError("policy.squash: sde is PPO's squashed Gaussian; SAC squashes its own with tanh "
                         "(give policy.squash=clip)")
    _, ppo_kwargs, _ = policy_spec(policy_cfg)  # its checks of squash, activation and log_std_init
    net = policy_cfg["net_arch"]
    kwargs = {"net_arch": net if isinstance(net, list) else {"pi": net["pi"], "qf": net["vf"]},
              "activation_fn": ppo_kwargs["activation_fn"],
              "share_features_extractor": ppo_kwargs["share_features_extractor"],
              "optimizer_kwargs": {"foreach": ADAM["foreach"]}}  # SAC's Adam (eps 1e-8), in one foreach call
    return "MlpPolicy", kwargs, {}
