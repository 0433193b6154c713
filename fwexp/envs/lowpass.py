"""A first-order low-pass between a policy and the aircraft (``policy.lowpass_s``).

Each named channel flies ``a_t = a_(t-1) + alpha (clip(u_t) - a_(t-1))``, ``alpha = 1 - exp(-dt / tau)``,
where ``u_t`` is the policy's action and ``a_(t-1)`` the action the env applied last (its
``action``, which the observation's action features already show the policy). It is the
controller's, not the aircraft's: training steps the env through :class:`LowpassWrapper`, and
:class:`fwexp.controllers.policy.PolicyController` applies the same filter, so a PID compared
on the same flights flies without it. The filter keeps no state of its own.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import gymnasium as gym
import numpy as np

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
    """The filter of the module doc over the channels ``names``, at control step ``dt_s``."""

    def __init__(self, taus: Mapping[str, float], names: Sequence[str], dt_s: float):
        taus = channel_taus(taus, names)
        self.alpha = np.array([1.0 - math.exp(-dt_s / taus[n]) if n in taus else 1.0 for n in names])

    def __call__(self, last: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The action to apply after ``last`` (the applied one) when the policy gives ``action``."""
        clipped = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return (last + self.alpha * (clipped - last)).astype(np.float32)


class LowpassWrapper(gym.Wrapper):
    """Steps the env with :class:`ActionLowpass` of each action after the env's last applied one."""

    def __init__(self, env: gym.Env, taus: Mapping[str, float]):
        super().__init__(env)
        base = env.unwrapped
        self.lowpass = ActionLowpass(taus, base.commands.names, base.dt_s)

    def step(self, action):
        return self.env.step(self.lowpass(self.env.unwrapped.action, action))
