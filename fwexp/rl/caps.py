"""CAPS (Mysore et al. 2021, "Regularizing action policies for smooth control") as a loss term.

:class:`Caps` is a plain value a PPO update adds to its actor's loss: penalties on the change of
the policy's mean action from one step to the next (``temporal``) and under a small
perturbation of the observation (``spatial``, noise std ``sigma`` in observation units). The
distance is the mean absolute difference per channel, as Bøhn et al.'s control variation counts
it, of the mean clipped to the action bounds (what is flown): on the unclipped mean, a throttle
that sits beyond full power paid to come back, and the first trial held airspeed twice as badly.

A learner carries it by taking a ``caps`` keyword and calling :meth:`Caps.loss` on each
minibatch (:class:`fwexp.rl.lean_ppo.LeanPPO` does). Its rules are checked here only, in the
config's terms (``algo.caps.*``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import torch as th

KEY = "algo.caps"  # where the config gives it


def _number(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f"{KEY}.{key} must be a number >= 0 (got {value})")
    return float(value)


@dataclass(frozen=True)
class Caps:
    """CAPS' weights, its noise, and the channels it acts on.

    :param temporal: weight of the mean |Δ mean action| between consecutive steps.
    :param spatial: weight of the mean |Δ mean action| under observation noise.
    :param sigma: that noise's std, in (scaled) observation units.
    :param channels: indices of the action channels CAPS acts on; None: all.
    :param weights: a factor per channel CAPS acts on (``channels``' order), multiplying both
        weights; None: 1 for each (a channel that must move fast, lighter, another heavier).
    :param spatial_weights: the factors of the spatial term alone, in place of ``weights`` there
        (0 leaves a channel out of it); None: ``weights``.
    """

    temporal: float = 0.0
    spatial: float = 0.0
    sigma: float = 0.05
    channels: tuple[int, ...] | None = None
    weights: tuple[float, ...] | None = None
    spatial_weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for key in ("temporal", "spatial", "sigma"):
            object.__setattr__(self, key, _number(key, getattr(self, key)))  # frozen: set once, here
        if self.channels is not None:
            object.__setattr__(self, "channels", tuple(int(i) for i in self.channels))
        if self.weights is not None:
            object.__setattr__(self, "weights", tuple(_number(f"weights[{i}]", w) for i, w in enumerate(self.weights)))
        if self.spatial_weights is not None:
            object.__setattr__(self, "spatial_weights",
                               tuple(_number(f"spatial_weights[{i}]", w) for i, w in enumerate(self.spatial_weights)))

    @property
    def active(self) -> bool:
        return self.temporal > 0 or self.spatial > 0

    @classmethod
    def from_config(cls, caps: Mapping | None, names: Sequence[str]) -> Caps | None:
        """The term ``algo.caps`` gives (channels and factors by name), or None when it is off."""
        if caps is None:
            return None
        term = cls(caps["temporal"], caps["spatial"], caps["sigma"])
        if not term.active:
            return None
        channels = caps.get("channels")
        weights, spatial = caps.get("weights"), caps.get("spatial_weights")
        return cls(term.temporal, term.spatial, term.sigma,
                   None if channels is None else channel_indices(channels, names),
                   None if weights is None else channel_weights(weights, channels or names),
                   None if spatial is None else channel_weights(spatial, channels or names, "spatial_weights"))

    def loss(self, mean_of: Callable[[th.Tensor], th.Tensor], data, idx: th.Tensor, obs: th.Tensor,
             mean: th.Tensor, low, high) -> th.Tensor:
        """The temporal and spatial terms of one minibatch: the weighted mean |Δ action| per
        channel, of the deterministic action as flown (the mean clipped to ``[low, high]``: a
        mean beyond a bound flies the bound, and moving it there changes nothing the aircraft sees).

        :param mean_of: the policy's mean action of a batch of observations (with its gradient).
        :param data: the rollout, flat: ``obs`` and ``next_ok`` (a sample whose next one, at
            index + 1, is the same flight's next step).
        :param idx: the minibatch's indices into ``data``; ``obs`` and ``mean`` are theirs.
        """
        low, high = (th.as_tensor(b, dtype=mean.dtype) for b in (low, high))
        if self.channels is not None:  # e.g. the surfaces only: the throttle must move fast to hold airspeed
            cols = list(self.channels)
            mean, low, high = mean[:, cols], low[cols], high[cols]
        flown = th.clamp(mean, low, high)
        loss = mean.new_zeros(())
        if self.temporal > 0:
            ok = data.next_ok[idx]
            if ok.any():
                after = th.clamp(self._mean(mean_of, data.obs[idx[ok] + 1]), low, high)
                loss = loss + self.temporal * self._distance(after, flown[ok], self.weights)
        if self.spatial > 0:
            noisy = obs + self.sigma * th.randn_like(obs)
            loss = loss + self.spatial * self._distance(th.clamp(self._mean(mean_of, noisy), low, high), flown,
                                                        self.weights if self.spatial_weights is None else self.spatial_weights)
        return loss

    def _mean(self, mean_of, obs: th.Tensor) -> th.Tensor:
        mean = mean_of(obs)
        return mean if self.channels is None else mean[:, list(self.channels)]

    @staticmethod
    def _distance(a: th.Tensor, b: th.Tensor, weights: tuple[float, ...] | None) -> th.Tensor:
        """Mean |a - b| over rows and channels, each channel times its factor (none: the plain
        mean, so runs without factors keep their bits)."""
        if weights is None:
            return (a - b).abs().mean()
        return ((a - b).abs() * th.as_tensor(list(weights), dtype=a.dtype)).mean()


def channel_indices(wanted, names: Sequence[str]) -> list[int]:
    """``algo.caps.channels`` as indices into the action."""
    wanted = list(wanted)
    unknown = [c for c in wanted if c not in names]
    if unknown or not wanted:
        what = f"'{unknown[0]}' is not a channel of this aircraft" if unknown else "an empty list"
        raise ValueError(f"{KEY}.channels: {what} (channels: {', '.join(names)}; null: all)")
    return [list(names).index(c) for c in wanted]


def channel_weights(weights, channels: Sequence[str], key: str = "weights") -> list[float]:
    """``algo.caps.weights`` (or ``spatial_weights``: ``key``), {channel: factor}, as one factor
    per CAPS channel, 1 if not named."""
    if not isinstance(weights, Mapping):
        raise ValueError(f"{KEY}.{key} must be a mapping {{channel: factor}} (got {weights})")
    unknown = [c for c in weights if c not in channels]
    if unknown:
        raise ValueError(f"{KEY}.{key}: '{unknown[0]}' is not a CAPS channel "
                         f"({KEY}.channels: {', '.join(channels)})")
    for c, w in weights.items():
        _number(f"{key}.{c}", w)
    return [float(weights.get(c, 1.0)) for c in channels]
