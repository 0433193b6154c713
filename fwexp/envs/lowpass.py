"""Filters between a policy and the aircraft: a first-order low-pass (``policy.lowpass_s``) or a
rate command (``policy.rate_per_s``), and a slew limit (``policy.slew_per_s``), by channel name.

A low-pass channel flies ``a_t = a_(t-1) + alpha (clip(u_t) - a_(t-1))``, ``alpha = 1 - exp(-dt / tau)``;
a rate channel flies ``a_t = clip(a_(t-1) + R dt clip(u_t))``: the policy's action ``u_t`` commands
how fast the channel moves (``R``: per second, in action units, at ``|u| = 1``), so an action of 0
holds any setting, and an error the policy answers in proportion is integrated, as a PID's
integral term is. A slew-limited channel moves at most ``S dt`` per step towards what the
low-pass (or, with none, the clipped action) would fly, as a servo's rate limit: a large step still
reaches its bound, a quick reversal is cut short. ``a_(t-1)`` is the action the env applied last,
read from the observation's newest ``action_<channel>`` features: the policy must observe what it
filters (else its flight would not be a function of what it sees). The filters are the
controller's, not the aircraft's: training steps the env through :class:`LowpassWrapper`, and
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
RATE_KEY = "rate_per_s"  # the same for the rate command
SLEW_KEY = "slew_per_s"  # and for the slew limit


def channel_values(values: Mapping | None, names: Sequence[str], key: str = KEY) -> dict:
    """``{channel: value}`` of ``policy.<key>`` checked against the aircraft's channels; 0 and
    channels not named: no filter."""
    if values is None:
        return {}
    unit = "seconds" if key == KEY else "action units per second"  # rate and slew alike
    if not isinstance(values, Mapping):
        raise ValueError(f"policy.{key} must be a mapping {{channel: {unit}}} (got {values!r})")
    out = {}
    for name, value in values.items():
        if name not in names:
            raise ValueError(f"policy.{key}.{name}: not a channel of this aircraft (channels: {', '.join(names)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value >= 0):
            raise ValueError(f"policy.{key}.{name} must be a finite number of {unit} >= 0 (got {value!r})")
        if value > 0:
            out[str(name)] = float(value)
    return out


def filters(taus: Mapping | None, rates: Mapping | None, names: Sequence[str], slews: Mapping | None = None) -> dict:
    """``{lowpass_s: {...}, rate_per_s: {...}, slew_per_s: {...}}`` with the empty ones left out,
    checked: a channel has a low-pass or a rate command, not both; a rate channel no slew limit
    (its rate is bounded already)."""
    out = {KEY: channel_values(taus, names, KEY), RATE_KEY: channel_values(rates, names, RATE_KEY),
           SLEW_KEY: channel_values(slews, names, SLEW_KEY)}
    for other, what, why in ((KEY, "a low-pass", "give it one filter"),
                             (SLEW_KEY, "a slew limit", "a rate command's rate is bounded by itself")):
        both = sorted(set(out[other]) & set(out[RATE_KEY]))
        if both:
            raise ValueError(f"policy.{RATE_KEY}.{both[0]}: the channel has {what} (policy.{other}) already; {why}")
    return {k: v for k, v in out.items() if v}


class ActionLowpass:
    """The filters of the module doc over ``env``'s action channels, at its control step."""

    def __init__(self, taus: Mapping[str, float] | None, env, rates: Mapping[str, float] | None = None,
                 slews: Mapping[str, float] | None = None):
        base = env.unwrapped
        names = base.commands.names
        spec = filters(taus, rates, names, slews)
        taus, rates, slews = spec.get(KEY, {}), spec.get(RATE_KEY, {}), spec.get(SLEW_KEY, {})
        self.alpha = np.array([1.0 - math.exp(-base.dt_s / taus[n]) if n in taus else 1.0 for n in names])
        self.step = np.array([rates.get(n, 0.0) * base.dt_s for n in names])  # the most a step moves, at |u| = 1
        self.is_rate = np.array([n in rates for n in names])
        self.slew = np.array([slews[n] * base.dt_s if n in slews else np.inf for n in names])  # the most a step moves
        self.slewed = bool(slews)
        features = list(base.feature_names)
        missing = [n for n in names if ACTION_PREFIX + n not in features]
        if missing:
            key = KEY if taus else RATE_KEY if rates else SLEW_KEY
            raise ValueError(f"policy.{key}: the policy must observe the action it filters; task.features "
                             f"lacks {ACTION_PREFIX}{missing[0]} (add 'action')")
        newest = base.observation_space.shape[0] - 1 if len(base.observation_space.shape) == 2 else \
            base.observation_space.shape[0] // len(features) - 1
        self.columns = np.array([newest * len(features) + features.index(ACTION_PREFIX + n) for n in names])

    def __call__(self, observation: np.ndarray, action: np.ndarray) -> np.ndarray:
        """The action to apply when the policy gives ``action`` on ``observation``."""
        last = np.asarray(observation, dtype=np.float64).reshape(-1)[self.columns]
        clipped = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        out = last + self.alpha * (clipped - last)
        if self.slewed:
            out = last + np.clip(out - last, -self.slew, self.slew)
        out = np.where(self.is_rate, np.clip(last + self.step * clipped, -1.0, 1.0), out)
        return out.astype(np.float32)


class LowpassWrapper(gym.Wrapper):
    """Steps the env with :class:`ActionLowpass` of each action on the observation it answers."""

    def __init__(self, env: gym.Env, taus: Mapping[str, float] | None, rates: Mapping[str, float] | None = None,
                 slews: Mapping[str, float] | None = None):
        super().__init__(env)
        self.lowpass = ActionLowpass(taus, env, rates, slews)
        self._obs = None

    def reset(self, **kwargs):
        self._obs, info = self.env.reset(**kwargs)
        return self._obs, info

    def step(self, action):
        self._obs, *rest = self.env.step(self.lowpass(self._obs, action))
        return (self._obs, *rest)
