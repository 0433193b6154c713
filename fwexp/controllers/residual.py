"""A policy that corrects a controller: residual RL (``policy.residual``).

The aircraft flies ``a_t = clip(b_t + s * clip(u_t), -1, 1)``: ``b_t`` is a base controller's
action (a ``conf/controller`` option, the tuned PID by default), ``u_t`` the policy's and ``s``
its authority per channel (``scale``; 0 leaves a channel to the base). The policy starts near
zero, so training starts from the base's flight rather than from a random one, and its noise
explores around it. The base keeps state (the PID's integrators): training steps the env
through :class:`ResidualWrapper`, and :class:`fwexp.controllers.policy.PolicyController` holds
its own :class:`ResidualAction`, reset with each flight, so the two fly the same. The base's
config (gains included) is part of the trained signature: a policy is flown on the base it was
trained on, whatever a later tune writes.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np

from fwexp.controllers.pid import PIDController, clamp
from fwexp.envs.commands import by_channel_name

KEY = "residual"  # policy.<KEY> in the config; the key of the trained signature that carries it
SPEC_KEYS = ("on", "scale")  # of policy.residual
BASE_TYPES = ("pid",)  # controller types a policy can correct (they need no policy of their own)


def plain_base(base: Mapping) -> dict:
    """A base controller's config as ``PIDController.from_config`` takes it: without the
    ``file`` key that a composed option carries (null, or merged in already)."""
    return {k: v for k, v in dict(base).items() if k != "file"}


def channel_scales(value: Any, names: Sequence[str]) -> dict:
    """``policy.residual.scale`` as ``{channel: authority}``: one number for all, or a mapping by
    channel name with ``default`` for the channels it does not name."""
    where = f"policy.{KEY}.scale"
    values = by_channel_name(value, names, where) if isinstance(value, Mapping) else [value] * len(names)
    out = dict(zip(names, values))
    for name, scale in out.items():
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (math.isfinite(scale) and 0 <= scale <= 2):
            raise ValueError(f"{where}.{name} must be a number in [0, 2], action units at |u| = 1 (got {scale!r})")
    return {c: float(s) for c, s in out.items()}


def residual_spec(value: Mapping | None, names: Sequence[str], compose_base) -> dict | None:
    """The trained signature's ``residual`` entry: ``{"base": <controller config>, "scale":
    {channel: s}}``, checked; None without a residual.

    :param value: ``policy.residual`` as plain data (``{on: pid_tuned, scale: 0.3}``) or None.
    :param compose_base: ``name -> controller config`` (``fwexp.config.compose_option``'s).
    """
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise ValueError(f"policy.{KEY} must be a mapping {{on: <conf/controller option>, scale: ...}} (got {value!r})")
    unknown = sorted(set(value) - set(SPEC_KEYS))
    if unknown:
        raise ValueError(f"policy.{KEY}.{unknown[0]}: unknown key (allowed: {', '.join(SPEC_KEYS)})")
    if not value.get("on"):
        raise ValueError(f"policy.{KEY}.on: missing (a conf/controller option to correct, e.g. pid_tuned)")
    try:
        base = compose_base(str(value["on"]))
    except ValueError as exc:
        raise ValueError(f"policy.{KEY}.on: {exc}") from None
    if base.get("type") not in BASE_TYPES:
        raise ValueError(f"policy.{KEY}.on: '{value['on']}' is a {base.get('type')} controller; a policy corrects "
                         f"one of type {', '.join(BASE_TYPES)}")
    return {"on": str(value["on"]), "base": base, "scale": channel_scales(value.get("scale", 1.0), names)}


class ResidualAction:
    """The base controller and the policy's authority over ``env``'s channels (module doc)."""

    def __init__(self, spec: Mapping, env):
        base = env.unwrapped
        names = list(base.commands.names)
        scale = channel_scales(dict(spec["scale"]), names)
        self.scale = [scale[n] for n in names]
        self.base = PIDController.from_config(plain_base(spec["base"]), base)

    def reset(self) -> None:
        self.base.reset()

    def __call__(self, observation: np.ndarray, info: Mapping, action: np.ndarray) -> np.ndarray:
        """The action to apply when the policy gives ``action`` on ``observation`` (``info``: the
        env's, which the base reads): in float64 from the base's float32 action, as numpy would,
        but on Python floats (a handful of channels, every step)."""
        base = np.array(self.base.act_values(info), dtype=np.float32).tolist()
        action = np.asarray(action, dtype=np.float64).tolist()
        return np.array([clamp(b + s * clamp(u, -1.0, 1.0), -1.0, 1.0)
                         for b, s, u in zip(base, self.scale, action)], dtype=np.float32)


class ResidualWrapper(gym.Wrapper):
    """Steps the env with :class:`ResidualAction` of each action."""

    def __init__(self, env: gym.Env, spec: Mapping):
        super().__init__(env)
        self.residual = ResidualAction(spec, env)
        self._obs = self._info = None

    def reset(self, **kwargs):
        self._obs, self._info = self.env.reset(**kwargs)
        self.residual.reset()
        return self._obs, self._info

    def step(self, action):
        self._obs, reward, terminated, truncated, self._info = self.env.step(
            self.residual(self._obs, self._info, action))
        return self._obs, reward, terminated, truncated, self._info
