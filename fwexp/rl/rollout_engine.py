"""The one rollout engine of PPO's training: act through numpy copies of the policy, step, record.

:func:`fly` is the loop. :class:`fwexp.rl.lean_ppo.LeanPPO` runs it in this process (one step a
chunk, so its callbacks see each step before the next) or, through
:class:`fwexp.rl.sharded.ShardedVecEnv`, in each worker process over that worker's share of the
envs; either way the learner replays the rows it yields to its callbacks and its buffer.

The noise is drawn by the learner from torch's generator (:func:`draw_noise`), step by step as
SB3 draws it, so a seed fixes the run. Nothing here touches SB3's internals.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np
import torch as th

from fwexp.nets.numpy_actor import clip, layers_of

HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
ROWS = ("obs", "actions", "rewards", "dones", "values", "log_probs")  # a Rollout's arrays, (steps, envs, ...)


class RolloutNets:
    """The policy's mean action and value as numpy forward passes (float32).

    :param policy: an SB3 ``ActorCriticPolicy`` with a plain (not squashed) Gaussian; the
        weights are copied now, so build one after each update.
    """

    def __init__(self, policy):
        shared = policy.share_features_extractor
        self.pi_extractor = layers_of(policy.pi_features_extractor)
        self.vf_extractor = None if shared else layers_of(policy.vf_features_extractor)
        self.pi = layers_of(policy.mlp_extractor.policy_net) + layers_of(policy.action_net)
        self.vf = layers_of(policy.mlp_extractor.value_net) + layers_of(policy.value_net)
        self.log_std = policy.log_std.detach().numpy().astype(np.float32)
        self.std = np.exp(self.log_std)

    def __call__(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean actions (batch, n_act), values (batch,)) of float32 observations."""
        pi = _forward(self.pi_extractor, obs)
        vf = pi if self.vf_extractor is None else _forward(self.vf_extractor, obs)
        return _forward(self.pi, pi), _forward(self.vf, vf).reshape(-1)

    def values(self, obs: np.ndarray) -> np.ndarray:
        extractor = self.pi_extractor if self.vf_extractor is None else self.vf_extractor
        return _forward(self.vf, _forward(extractor, obs)).reshape(-1)

    def sample(self, mean: np.ndarray, noise: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(actions, their log-probabilities) around ``mean``: ``noise``, standard normal draws,
        or new ones from torch's generator."""
        noise = th.randn(mean.shape).numpy() if noise is None else noise
        log_prob = -(0.5 * noise * noise + self.log_std + HALF_LOG_2PI).sum(axis=1, dtype=np.float32)
        return mean + self.std * noise, log_prob


def _forward(layers, x: np.ndarray) -> np.ndarray:
    for layer in layers:
        x = layer(x)
    return x


def draw_noise(n_steps: int, n_envs: int, n_act: int) -> np.ndarray:
    """(steps, envs, actions) standard normal draws from torch's generator, one (envs, actions)
    draw a step: the numbers SB3's Gaussian draws step by step."""
    return np.stack([th.randn((n_envs, n_act)).numpy() for _ in range(n_steps)])


@dataclass
class Rollout:
    """Rows of a rollout, (steps, envs, ...) each: the observation each step acted on, the
    sampled action, the reward (a time-limit cut's bootstrap included), the step's done, the
    value and log-probability at the observation, the infos, and the observation after the last step."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    values: np.ndarray
    log_probs: np.ndarray
    infos: list
    last_obs: np.ndarray

    @staticmethod
    def joined(parts: list[Rollout]) -> Rollout:
        """The shares' rollouts side by side, in env order."""
        arrays = {k: np.concatenate([getattr(p, k) for p in parts], axis=1) for k in ROWS}
        infos = [[i for p in parts for i in p.infos[t]] for t in range(len(parts[0].infos))]
        return Rollout(**arrays, infos=infos, last_obs=np.concatenate([p.last_obs for p in parts]))

    def new_obs(self, t: int) -> np.ndarray:
        """The observation after step ``t`` (a reset's first, where the step ended a flight)."""
        return self.obs[t + 1] if t + 1 < len(self.obs) else self.last_obs


def bootstrap_timeouts(values: Callable[[np.ndarray], np.ndarray], gamma: float, rewards: np.ndarray,
                       dones: np.ndarray, infos: list) -> None:
    """A flight cut by the time limit goes on: its last reward gains the discounted value of
    where it was cut (SB3's rule, GitHub issue #633)."""
    for idx, done in enumerate(dones):
        info = infos[idx]
        if done and info.get("terminal_observation") is not None and info.get("TimeLimit.truncated", False):
            terminal = np.asarray(info["terminal_observation"], dtype=np.float32)[None]
            rewards[idx] += gamma * float(values(terminal)[0])


def fly(venv, nets, obs: np.ndarray, noise: np.ndarray, gamma: float, low, high,
        chunk_steps: int) -> Iterator[Rollout]:
    """``len(noise)`` steps of ``venv`` from ``obs``, acting through ``nets`` (a
    :class:`RolloutNets`) with ``noise[t]`` as step t's standard normal draws, the sampled
    actions clipped to ``[low, high]`` before the env; the rows in chunks of ``chunk_steps``."""
    for start in range(0, len(noise), chunk_steps):
        rows = {k: [] for k in ROWS}
        infos_all = []
        for step_noise in noise[start:start + chunk_steps]:
            mean, values = nets(np.asarray(obs, dtype=np.float32))
            actions, log_probs = nets.sample(mean, step_noise)
            new_obs, rewards, dones, infos = venv.step(clip(actions, low, high))
            bootstrap_timeouts(nets.values, gamma, rewards, dones, infos)
            for k, v in zip(ROWS, (obs, actions, rewards, dones, values, log_probs)):
                rows[k].append(v)
            infos_all.append(infos)
            obs = new_obs
        yield Rollout(**{k: np.stack(v) for k, v in rows.items()}, infos=infos_all, last_obs=obs)
