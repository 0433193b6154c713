"""A first-order low-pass between a policy and the aircraft (``policy.lowpass_s``).

Each named channel flies ``a_t = a_(t-1) + alpha (clip(u_t) - a_(t-1))``, ``alpha = 1 - exp(-dt / tau)``,
where ``u_t`` is the policy's action and ``a_(t-1)`` the action the env applied last, read from
the observation's newest ``action_<channel>`` features: the policy must observe what it filters
(else its flight would not be a function of what it sees). It is the controller's, not the
aircraft's: training steps the env through :class:`LowpassWrapper`, and
:class:`fwexp.controllers.policy.PolicyController` applies the same filter to the same
observation, so a PID compared on the same flights flies without it. The filter keeps no state.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import gymnasium as gym
import numpy as np

from fwexp.envs.observation import ACTION_PREFIX

KEY = "lowpass_s"  # policy.<KEY> in the config; the key of the trained signature that carries it


def channel_taus(taus: Mapping | None, names: Sequence[str]) -> dict:
    """``{channel: tau_s}`` checked against the aircraft's channels; channels not named are not filtered."""
    if taus is None:
        return {}
    if not isinstance(taus, Mapping):
        raise ValueError(f"policy.{KEY} must be a mapping {{channel: time constant in s}} (got {taus!r})")
    out = {}
    for name, tau in taus.items():
        if name not in names:
            raise ValueError(f"policy.{KEY}.{name}: not a channel of this aircraft (channels: {', '.join(names)})")
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"policy.{KEY}.{name} must be a finite number of seconds >= 0 (got {tau!r})")
        if tau > 0:
            out[str(name)] = float(tau)
    return out


class ActionLowpass:
    """The filter of the module doc over ``env``'s action channels, at its control step."""

    def __init__(self, taus: Mapping[str, float], env):
        base = env.unwrapped
        names = base.commands.names
        taus = channel_taus(taus, names)
        self.alpha = np.array([1.0 - math.exp(-base.dt_s / taus[n]) if n in taus else 1.0 for n in names])
        features = list(base.feature_names)
        missing = [n for n in names if ACTION_PREFIX + n not in features]
        if missing:
            raise ValueError(f"policy.{KEY}: the policy must observe the action it filters; task.features "
                             f"lacks {ACTION_PREFIX}{missing[0]} (add 'action')")
        newest = base.observation_space.shape[0] - 1 if len(base.observation_space.shape) == 2 else \
            base.observation_space.shape[0] // len(features) - 1
        self.columns = np.array([newest * len(features) + features.index(ACTION_PREFIX + n) for n in names])

    def __call__(self, observation: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The action to apply when the policy gives ``action`` on ``observation``."""
        last = np.asarray(observation, dtype=np.float64).reshape(-1)[self.columns]
        clipped = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return (last + self.alpha * (clipped - last)).astype(np.float32)


class LowpassWrapper(gym.Wrapper):
    """Steps the env with :class:`ActionLowpass` of each action on the observation it answers."""

    def __init__(self, env: gym.Env, taus: Mapping[str, float]):
        super().__init__(env)
        self.lowpass = ActionLowpass(taus, env)
        self._obs = None

    def reset(self, **kwargs):
        self._obs, info = self.env.reset(**kwargs)
        return self._obs, info

    def step(self, action):
        self._obs, *rest = self.env.step(self.lowpass(self._obs, action))
        return (self._obs, *rest)
