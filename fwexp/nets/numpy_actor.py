"""The deterministic actor of a trained SB3 policy as a numpy forward pass, for flying it fast.

:class:`NumpyActor` computes what :class:`fwexp.nets.actor.DeterministicActor` computes (and so
``PolicyController.act`` through SB3's ``predict(obs, deterministic=True)``) with the same
float32 weights, in numpy: no torch call per step. At batch 1 most of SB3's ``predict`` is
Python around the network (docs/EXPORT.md); this is the network alone.

The layers are read from a :class:`DeterministicActor`, so what is computed is defined once;
a layer this module does not know is a ``ValueError`` naming it, never a silent skip.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from torch import nn

from fwexp.nets.actor import DeterministicActor
from fwexp.nets.policies import CnnMlpExtractor, conv_layout

Layer = Callable[[np.ndarray], np.ndarray]  # (batch, ...) float32 -> (batch, ...) float32


class NumpyActor:
    """obs -> clip(squash(action_net(policy_net(extractor(normalise(obs))))), -1, 1), in numpy.

    :param policy: an SB3 ``ActorCriticPolicy`` (``model.policy``); its weights are copied.
    :param normalizer: VecNormalize statistics (``obs_rms``, ``epsilon``, ``clip_obs``), another
        object with ``normalize_obs(obs)``, or None.
    :param low, high: the final clip, per channel or for all: ``PolicyController`` passes its
        action space's bounds within [-1, 1], one clip for the two.
    """

    def __init__(self, policy, normalizer=None, low=-1.0, high=1.0):
        torch_actor = DeterministicActor(policy)  # without its normalisation: VecNormalize's is below
        self.normalise = _normalisation(normalizer)
        self.layers: list[Layer] = [*layers_of(torch_actor.extractor), *layers_of(torch_actor.policy_net),
                                    *layers_of(torch_actor.action_net)]
        if torch_actor.tanh:
            self.layers.append(np.tanh)
        self.low = np.maximum(np.asarray(low, np.float32), np.float32(-1.0))
        self.high = np.minimum(np.asarray(high, np.float32), np.float32(1.0))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(batch, n_channels)`` in [low, high] of observations ``(batch, *obs_shape)``."""
        x = np.asarray(self.normalise(obs), dtype=np.float32)  # SB3 casts to float32 the same way
        for layer in self.layers:
            x = layer(x)
        return clip(x, self.low, self.high)


def clip(x: np.ndarray, low, high) -> np.ndarray:
    """``np.clip(x, low, high)`` (NaN passes), at about half its per-call cost on a few numbers."""
    return np.minimum(np.maximum(x, low), high)


def _normalisation(normalizer) -> Layer:
    """VecNormalize's ``normalize_obs``, in float64 as it computes it (a bare function of its
    statistics, copied now: VecNormalize's own copies the observation each call)."""
    if normalizer is None:
        return lambda obs: obs
    if not hasattr(normalizer, "obs_rms"):
        return normalizer.normalize_obs
    if not normalizer.norm_obs:
        return lambda obs: obs
    mean = np.array(normalizer.obs_rms.mean, dtype=np.float64)
    std = np.sqrt(np.array(normalizer.obs_rms.var, dtype=np.float64) + normalizer.epsilon)
    clip = float(normalizer.clip_obs)
    return lambda obs: np.clip((obs - mean) / std, -clip, clip)


def layers_of(module: nn.Module) -> list[Layer]:
    """The numpy layers that compute ``module``'s forward pass (also :mod:`fwexp.rl.lean_ppo`'s)."""
    if isinstance(module, nn.Sequential):
        return [layer for child in module for layer in layers_of(child)]
    if isinstance(module, CnnMlpExtractor):  # its forward: features become the channels
        return [lambda x: x.transpose(0, 2, 1), *layers_of(module.conv), *layers_of(module.linear)]
    if type(module).__name__ == "FlattenExtractor":  # SB3's, for policy=mlp
        return layers_of(module.flatten)
    if isinstance(module, nn.Flatten) and module.start_dim == 1 and module.end_dim == -1:
        return [lambda x: x.reshape(len(x), -1)]
    if isinstance(module, nn.Linear):
        return [_linear(module)]
    if isinstance(module, nn.Conv1d):
        return [_conv1d(module)]
    if isinstance(module, nn.Tanh):
        return [np.tanh]
    if isinstance(module, nn.ReLU):
        return [lambda x: np.maximum(x, np.float32(0.0))]
    if isinstance(module, nn.ELU):
        alpha = np.float32(module.alpha)
        return [lambda x: np.where(x > 0, x, alpha * np.expm1(np.minimum(x, np.float32(0.0))))]
    raise ValueError(f"the numpy actor has no {type(module).__name__} layer; fly this policy with controller.actor=sb3")


def _weights(module: nn.Module) -> tuple[np.ndarray, np.ndarray | None]:
    weight = module.weight.detach().numpy().astype(np.float32)
    bias = None if module.bias is None else module.bias.detach().numpy().astype(np.float32)
    return weight, bias


def _linear(module: nn.Linear) -> Layer:
    weight, bias = _weights(module)
    weight_t = np.ascontiguousarray(weight.T)
    bias = np.zeros(weight.shape[0], np.float32) if bias is None else bias

    def linear(x: np.ndarray) -> np.ndarray:
        out = np.dot(x, weight_t)  # matmul's sgemm, bit for bit, with less of its per-call cost
        out += bias
        return out

    return linear


def _conv1d(module: nn.Conv1d) -> Layer:
    """A stride-1, unpadded, undilated Conv1d, (batch, C_in, L) -> (batch, C_out, L - k + 1).

    A convolution over a fixed length is a linear map: it is computed as one dense matrix
    product (:func:`fwexp.nets.policies.conv_layout`, as TimeConv1d computes it), the matrix
    built from the weights the first time a length is seen: at batches of 1 to 16 one product
    costs less than the windowed product's several numpy calls."""
    if module.stride != (1,) or module.padding != (0,) or module.dilation != (1,) or module.groups != 1:
        raise ValueError(f"the numpy actor has no strided, padded, dilated or grouped Conv1d ({module}); "
                         f"fly this policy with controller.actor=sb3")
    weight, bias = _weights(module)
    out_channels, in_channels, k = weight.shape
    bias = np.zeros(out_channels, np.float32) if bias is None else bias
    dense: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # input length -> (matrix, bias per output)

    def conv(x: np.ndarray) -> np.ndarray:
        batch, _, length = x.shape
        if length not in dense:
            dense[length] = _dense_conv(weight, bias, length)
        matrix, flat_bias = dense[length]
        return (x.reshape(batch, -1) @ matrix + flat_bias).reshape(batch, out_channels, length - k + 1)

    return conv


def _dense_conv(weight: np.ndarray, bias: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """The dense matrix of the convolution ``weight`` over ``length`` steps and its bias per column."""
    out_channels, in_channels, k = weight.shape
    index, mask = conv_layout(in_channels, out_channels, k, length)
    matrix = np.where(mask, weight.reshape(-1)[index], np.float32(0.0)).astype(np.float32)
    return matrix, np.repeat(bias, length - k + 1)
