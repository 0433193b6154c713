"""SB3's PPO with a lean acting path: rollouts act through numpy copies of the networks.

At 4 envs and 64-64 networks, SB3's ``collect_rollouts`` spends more time in torch's per-call
overhead (a forward pass of actor and critic for a batch of 4, the distribution objects) than
in the arithmetic (docs/BENCHMARKS.md). :class:`LeanPPO` keeps everything else of SB3's PPO
(the update, the buffer, the callbacks, the logger, saving and loading as ``PPO``) and replaces
only the acting step of a rollout:

- the Gaussian's mean and the value come from :class:`RolloutNets`, numpy copies of the
  policy's layers taken at each rollout start (the update has just changed them);
- the noise is drawn from torch's generator, as SB3 draws it, so a seed still fixes the run;
- the log-probability is the diagonal Gaussian's, from that noise.

The learning is PPO's; the numbers differ from SB3's path in float32 rounding (numpy and torch
sum a matrix product in different orders), so one seed is not bit-identical to ``PPO``'s run.
gSDE (``use_sde``, ``policy.squash=sde``) and non-Box spaces take SB3's own path.
"""
from __future__ import annotations

import math

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.vec_env import VecEnv

from fwexp.rl.numpy_actor import layers_of
from fwexp.rl.sharded import ShardedVecEnv, bootstrap_timeouts

HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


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


def _add(buffer: RolloutBuffer, obs, actions, rewards, episode_starts, values, log_probs) -> None:
    """``RolloutBuffer.add`` for numpy values and log-probabilities: the same rows, without its
    tensor clones and defensive copies (each array here is new at every step)."""
    pos = buffer.pos
    buffer.observations[pos] = obs
    buffer.actions[pos] = actions.reshape(buffer.n_envs, buffer.action_dim)
    buffer.rewards[pos] = rewards
    buffer.episode_starts[pos] = episode_starts
    buffer.values[pos] = values
    buffer.log_probs[pos] = log_probs
    buffer.pos = pos + 1
    buffer.full = buffer.pos == buffer.buffer_size


class LeanPPO(PPO):
    """``stable_baselines3.PPO`` whose rollouts act through :class:`RolloutNets` (module doc)."""

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        if self.use_sde or not isinstance(self.action_space, spaces.Box) or self.policy.squash_output \
                or not isinstance(self._last_obs, np.ndarray):
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        if isinstance(env, ShardedVecEnv):
            return self._collect_sharded(env, callback, rollout_buffer, n_rollout_steps)
        self.policy.set_training_mode(False)
        nets = RolloutNets(self.policy)
        low, high = self.action_space.low, self.action_space.high
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        while n_steps < n_rollout_steps:
            # the names below are SB3's: callbacks read them through update_locals
            obs = np.asarray(self._last_obs, dtype=np.float32)
            mean, values = nets(obs)
            actions, log_probs = nets.sample(mean)
            clipped_actions = np.clip(actions, low, high)
            new_obs, rewards, dones, infos = env.step(clipped_actions)
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1
            bootstrap_timeouts(nets.values, self.gamma, rewards, dones, infos)
            _add(rollout_buffer, self._last_obs, actions, rewards, self._last_episode_starts, values, log_probs)
            self._last_obs = new_obs
            self._last_episode_starts = dones
        values = th.from_numpy(nets.values(np.asarray(new_obs, dtype=np.float32)))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _collect_sharded(self, env: ShardedVecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        """The rollout flown by every share at once (:mod:`fwexp.rl.sharded`), then handed to
        the callbacks and the buffer step by step, as the stepwise rollout hands it. Callbacks
        act at rollout boundaries (evaluation, checkpoints, curriculum); a stop asked for
        during the rollout takes effect at its replay, as it would have at that step."""
        self.policy.set_training_mode(False)
        nets = RolloutNets(self.policy)
        rollout_buffer.reset()
        callback.on_rollout_start()
        n_act = self.action_space.shape[0]
        noise = np.stack([th.randn((env.num_envs, n_act)).numpy() for _ in range(n_rollout_steps)])  # as stepwise
        for rows in env.rollout(nets, self._last_obs, noise, self.gamma, self.action_space.low, self.action_space.high):
            for t in range(len(rows.obs)):
                # the names below are SB3's: callbacks read them through update_locals
                rewards, dones, infos = rows.rewards[t], rows.dones[t], rows.infos[t]
                self.num_timesteps += env.num_envs
                callback.update_locals(locals())
                if not callback.on_step():
                    return False  # the rollout's other chunks are drained (ShardedVecEnv.rollout)
                self._update_info_buffer(infos, dones)
                _add(rollout_buffer, rows.obs[t], rows.actions[t], rewards, self._last_episode_starts, rows.values[t],
                     rows.log_probs[t])
                self._last_episode_starts = dones
        self._last_obs = rows.last_obs
        values = th.from_numpy(nets.values(np.asarray(rows.last_obs, dtype=np.float32)))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True
