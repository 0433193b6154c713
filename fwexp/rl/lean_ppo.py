"""SB3's PPO with a lean acting path and a lean update.

At 4 envs and 64-64 networks, SB3's ``collect_rollouts`` spends more time in torch's per-call
overhead (a forward pass of actor and critic for a batch of 4, the distribution objects) than
in the arithmetic (docs/BENCHMARKS.md). :class:`LeanPPO` keeps the rest of SB3's PPO (the
buffer, the callbacks, the logger, saving and loading as ``PPO``) and replaces the acting step
of a rollout and the update. Acting:

- the Gaussian's mean and the value come from :class:`RolloutNets`, numpy copies of the
  policy's layers taken at each rollout start (the update has just changed them);
- the noise is drawn from torch's generator, as SB3 draws it, so a seed still fixes the run;
- the log-probability is the diagonal Gaussian's, from that noise.

The learning is PPO's; the numbers differ from SB3's path in float32 rounding (numpy and torch
sum a matrix product in different orders), so one seed is not bit-identical to ``PPO``'s run.

The update (:meth:`LeanPPO.train`) is SB3's, op for op and bit for bit (tested), without its
per-minibatch copies (the rollout is turned into tensors once), distribution objects and
per-minibatch ``.item()`` calls. When actor and critic share no weight (the MLP's flatten
extractor, or one extractor each), the critic's forward and backward pass of each minibatch
runs on a second thread beside the actor's: each half reaches only its own parameters, so the
gradients are the joint loss's, and the update takes about 3/4 of SB3's time on 2 cores. It can add CAPS (Mysore et al. 2021, "Regularizing action
policies for smooth control"): penalties on the change of the policy's mean action from one
step to the next (``caps_temporal``) and under a small perturbation of the observation
(``caps_spatial``, noise std ``caps_sigma`` in observation units). The distance is the mean
absolute difference per channel, as Bøhn et al.'s control variation counts it, of the mean
clipped to the action bounds (what is flown): on the unclipped mean, a throttle that sits
beyond full power paid to come back, and the first trial held airspeed twice as badly.

gSDE (``use_sde``, ``policy.squash=sde``) and non-Box spaces take SB3's own paths.
"""
from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.utils import explained_variance
from stable_baselines3.common.vec_env import VecEnv

from fwexp.rl.numpy_actor import clip, layers_of
from fwexp.rl.sharded import ShardedVecEnv, bootstrap_timeouts

HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # as torch's Normal spells it: the same float
ENTROPY_CONST = 0.5 + 0.5 * math.log(2 * math.pi)
BUFFER_FIELDS = ("observations", "actions", "values", "log_probs", "advantages", "returns")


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


class FlatRollout:
    """The rollout buffer as flat tensors, in SB3's (env, step) order, made once per update.

    ``next_ok`` marks the samples whose next step in the same env, at index + 1, belongs to the
    same episode and the same rollout (CAPS' temporal term needs that pair)."""

    def __init__(self, buffer: RolloutBuffer):
        n_steps, n_envs = buffer.buffer_size, buffer.n_envs
        starts = buffer.episode_starts.swapaxes(0, 1).reshape(-1)  # before get's swap: a (steps, envs) array
        if not buffer.generator_ready:  # the swap RolloutBuffer.get does, so its logs read the same arrays
            for name in BUFFER_FIELDS:
                buffer.__dict__[name] = buffer.swap_and_flatten(buffer.__dict__[name])
            buffer.generator_ready = True
        self.size = n_steps * n_envs
        self.obs = th.as_tensor(buffer.observations)
        self.actions = th.as_tensor(buffer.actions)
        self.old_values = th.as_tensor(buffer.values.reshape(-1))
        self.old_log_prob = th.as_tensor(buffer.log_probs.reshape(-1))
        self.advantages = th.as_tensor(buffer.advantages.reshape(-1))
        self.returns = th.as_tensor(buffer.returns.reshape(-1))
        last_step = (np.arange(self.size) % n_steps) == n_steps - 1
        self.next_ok = th.as_tensor(~last_step & (np.roll(starts, -1) == 0))


def actor_mean(policy, obs: th.Tensor) -> th.Tensor:
    """The Gaussian's mean of a batch, in the ops of ``ActorCriticPolicy.evaluate_actions``."""
    extractor = policy.features_extractor if policy.share_features_extractor else policy.pi_features_extractor
    features = BaseModel.extract_features(policy, obs, extractor)  # preprocessed, as SB3's
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def critic_values(policy, obs: th.Tensor) -> th.Tensor:
    """The values of a batch (flat), in the ops of ``ActorCriticPolicy.evaluate_actions``."""
    extractor = policy.features_extractor if policy.share_features_extractor else policy.vf_features_extractor
    features = BaseModel.extract_features(policy, obs, extractor)
    return policy.value_net(policy.mlp_extractor.forward_critic(features)).flatten()


def _disjoint(policy) -> bool:
    """Whether actor and critic share no trainable weight (SB3's MLP: a flatten extractor; or
    an extractor each), so that each half of the loss reaches only its own parameters."""
    return not policy.share_features_extractor or not any(p.requires_grad for p in policy.features_extractor.parameters())


_CRITIC_THREAD: list = []


def _critic_thread() -> ThreadPoolExecutor:
    """One thread per process for the critic's half of each update step. Torch releases the GIL
    in its kernels and its backward pass, so the halves run on the two cores at once (the
    rollout's worker processes are idle during the update)."""
    if not _CRITIC_THREAD:
        _CRITIC_THREAD.append(ThreadPoolExecutor(1, thread_name_prefix="fwexp-critic"))
    return _CRITIC_THREAD[0]


def gaussian(mean: th.Tensor, log_std: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """(log-probabilities, entropies) of ``actions`` under the diagonal Gaussian, in the ops
    and order of SB3's ``DiagGaussianDistribution`` over torch's ``Normal``: the same floats."""
    std = th.ones_like(mean) * log_std.exp()
    log_prob = -((actions - mean) ** 2) / (2 * std ** 2) - std.log() - LOG_SQRT_2PI
    return log_prob.sum(dim=1), (ENTROPY_CONST + th.log(std)).sum(dim=1)


class LeanPPO(PPO):
    """``stable_baselines3.PPO`` whose rollouts act through :class:`RolloutNets` and whose
    update can add CAPS' smoothness terms (module doc).

    :param caps_temporal: weight of the mean |Δ mean action| between consecutive steps.
    :param caps_spatial: weight of the mean |Δ mean action| under observation noise.
    :param caps_sigma: that noise's std, in (scaled) observation units.
    :param caps_channels: indices of the action channels CAPS acts on; None: all.
    :param caps_weights: a factor per channel CAPS acts on (``caps_channels``' order), multiplying
        both weights; None: 1 for each (a channel that must move fast, lighter, another heavier).
    :param update_threads: 2: the critic's half of each minibatch on a second thread when actor and
        critic share no weight; 1: both in one thread (the same parameters either way).
    :param hand_samples: step the env with the sampled actions unclipped (the env clips what it
        applies): ``reward.smoothness.charge=sample`` charges their change.
    """

    def __init__(self, *args, caps_temporal: float = 0.0, caps_spatial: float = 0.0, caps_sigma: float = 0.05,
                 caps_channels: Sequence[int] | None = None, caps_weights: Sequence[float] | None = None,
                 update_threads: int = 2, hand_samples: bool = False, **kwargs):
        if update_threads not in (1, 2):
            raise ValueError(f"algo.ppo.update_threads: 1 or 2 (got {update_threads!r})")
        self.update_threads = update_threads
        self.hand_samples = bool(hand_samples)
        for key, value in (("caps_temporal", caps_temporal), ("caps_spatial", caps_spatial), ("caps_sigma", caps_sigma)):
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not value >= 0:
                raise ValueError(f"algo.ppo.{key}: a number >= 0 (got {value!r})")
        self.caps_temporal, self.caps_spatial, self.caps_sigma = float(caps_temporal), float(caps_spatial), float(caps_sigma)
        self.caps_channels = None if caps_channels is None else [int(i) for i in caps_channels]
        if caps_weights is not None and not all(isinstance(w, (int, float)) and not isinstance(w, bool) and w >= 0
                                                for w in caps_weights):
            raise ValueError(f"algo.ppo.caps_weights: numbers >= 0, one per CAPS channel (got {caps_weights!r})")
        self.caps_weights = None if caps_weights is None else [float(w) for w in caps_weights]
        super().__init__(*args, **kwargs)
        if self.hand_samples and (self.use_sde or self.policy.squash_output):
            raise ValueError("reward.smoothness.charge=sample: the env is handed LeanPPO's Gaussian samples; "
                             "it needs policy.squash clip or tanh_mean")
        if self.caps and not self._lean_update():
            raise ValueError("algo.ppo.caps_temporal/caps_spatial: CAPS needs a Gaussian policy without gSDE "
                             "(policy.squash clip or tanh_mean)")

    @property
    def caps(self) -> bool:
        return self.caps_temporal > 0 or self.caps_spatial > 0

    def _lean_update(self) -> bool:
        return (not self.use_sde and isinstance(self.action_space, spaces.Box) and not self.policy.squash_output
                and hasattr(self.policy, "log_std"))

    def train(self) -> None:
        """SB3's ``PPO.train``, op for op (the same parameters after it, bit for bit), plus CAPS."""
        if not self._lean_update():
            return super().train()
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)
        data = FlatRollout(self.rollout_buffer)
        params = list(policy.parameters())
        logs = {"pg": [], "value": [], "entropy": [], "clip": [], "caps": []}
        continue_training = True
        started_s = time.perf_counter()
        split = self.update_threads == 2 and _disjoint(policy)  # no shared weight: the halves of a step on two threads
        for epoch in range(self.n_epochs):
            kls = []
            indices = th.from_numpy(np.random.permutation(data.size))  # RolloutBuffer.get's draw
            for start in range(0, data.size, self.batch_size):
                idx = indices[start:start + self.batch_size]
                policy.optimizer.zero_grad()
                critic = _critic_thread().submit(self._critic_step, data, idx, clip_range_vf, True) if split else None
                actor_loss, kl = self._actor_loss(data, idx, clip_range, logs)
                stop = self.target_kl is not None and kl.item() > 1.5 * self.target_kl
                if critic is not None:  # the critic's half computes its own gradient
                    if not stop:
                        actor_loss.backward()
                    value_loss = critic.result()
                else:
                    value_loss = self._critic_step(data, idx, clip_range_vf, False)
                    if not stop:
                        (actor_loss + self.vf_coef * value_loss).backward()
                kls.append(kl)
                logs["value"].append(value_loss.detach())
                loss = actor_loss.detach() + self.vf_coef * value_loss.detach()
                if stop:
                    continue_training = False
                    break
                th.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
                policy.optimizer.step()
            self._n_updates += 1
            if not continue_training:
                break
        self._log_update(logs, kls, loss, clip_range, clip_range_vf)
        self.logger.record("time/update_s", time.perf_counter() - started_s)

    def _actor_loss(self, data: FlatRollout, idx: th.Tensor, clip_range: float, logs: dict):
        """(the clipped surrogate + entropy [+ CAPS] loss, approximate KL) of one minibatch; its log
        values appended to ``logs``."""
        obs = data.obs[idx]
        mean = actor_mean(self.policy, obs)
        log_prob, entropy = gaussian(mean, self.policy.log_std, data.actions[idx])
        advantages = data.advantages[idx]
        if self.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        old_log_prob = data.old_log_prob[idx]
        ratio = th.exp(log_prob - old_log_prob)
        policy_loss = -th.min(advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)).mean()
        entropy_loss = -th.mean(entropy)
        loss = policy_loss + self.ent_coef * entropy_loss
        with th.no_grad():
            log_ratio = log_prob - old_log_prob
            kl = th.mean((th.exp(log_ratio) - 1) - log_ratio)
            logs["clip"].append(th.mean((th.abs(ratio - 1) > clip_range).float()))
        logs["pg"].append(policy_loss.detach())
        logs["entropy"].append(entropy_loss.detach())
        if self.caps:
            smooth = self._caps_loss(data, idx, obs, mean)
            logs["caps"].append(smooth.detach())
            loss = loss + smooth
        return loss, kl

    def _critic_step(self, data: FlatRollout, idx: th.Tensor, clip_range_vf, backward: bool) -> th.Tensor:
        """The value loss of one minibatch; with ``backward``, its gradient (× vf_coef) computed too."""
        values = critic_values(self.policy, data.obs[idx])
        if clip_range_vf is not None:
            old_values = data.old_values[idx]
            values = old_values + th.clamp(values - old_values, -clip_range_vf, clip_range_vf)
        value_loss = F.mse_loss(data.returns[idx], values)
        if backward:
            (self.vf_coef * value_loss).backward()
        return value_loss

    def _caps_loss(self, data: FlatRollout, idx: th.Tensor, obs: th.Tensor, mean: th.Tensor) -> th.Tensor:
        """CAPS' temporal and spatial terms: the weighted mean |Δ action| per channel, of the
        deterministic action as flown (the mean clipped to the action bounds: a mean beyond a
        bound flies the bound, and moving it there changes nothing the aircraft sees)."""
        low, high = (th.as_tensor(b, dtype=mean.dtype) for b in (self.action_space.low, self.action_space.high))
        if self.caps_channels is not None:  # e.g. the surfaces only: the throttle must move fast to hold airspeed
            cols = self.caps_channels
            mean, low, high = mean[:, cols], low[cols], high[cols]
        flown = th.clamp(mean, low, high)
        loss = mean.new_zeros(())
        if self.caps_temporal > 0:
            ok = data.next_ok[idx]
            if ok.any():
                after = th.clamp(self._caps_mean(data.obs[idx[ok] + 1]), low, high)
                loss = loss + self.caps_temporal * self._distance(after, flown[ok])
        if self.caps_spatial > 0:
            noisy = obs + self.caps_sigma * th.randn_like(obs)
            loss = loss + self.caps_spatial * self._distance(th.clamp(self._caps_mean(noisy), low, high), flown)
        return loss

    def _distance(self, a: th.Tensor, b: th.Tensor) -> th.Tensor:
        """Mean |a - b| over rows and channels, each channel times its factor (none: the plain
        mean, so runs without factors keep their bits)."""
        if self.caps_weights is None:
            return (a - b).abs().mean()
        return ((a - b).abs() * th.as_tensor(self.caps_weights, dtype=a.dtype)).mean()

    def _caps_mean(self, obs: th.Tensor) -> th.Tensor:
        mean = actor_mean(self.policy, obs)
        return mean if self.caps_channels is None else mean[:, self.caps_channels]

    def _log_update(self, logs: dict, kls: list, loss: th.Tensor, clip_range: float, clip_range_vf) -> None:
        """SB3's train/* records (the means over Python floats, as SB3 takes them)."""
        buffer = self.rollout_buffer
        record = self.logger.record
        record("train/entropy_loss", np.mean(th.stack(logs["entropy"]).tolist()))
        record("train/policy_gradient_loss", np.mean(th.stack(logs["pg"]).tolist()))
        record("train/value_loss", np.mean(th.stack(logs["value"]).tolist()))
        record("train/approx_kl", np.mean(th.stack(kls).tolist()))
        record("train/clip_fraction", np.mean(th.stack(logs["clip"]).tolist()))
        if logs["caps"]:
            record("train/caps_loss", np.mean(th.stack(logs["caps"]).tolist()))
        record("train/loss", loss.item())
        record("train/explained_variance", explained_variance(buffer.values.flatten(), buffer.returns.flatten()))
        record("train/std", th.exp(self.policy.log_std).mean().item())
        record("train/n_updates", self._n_updates, exclude="tensorboard")
        record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            record("train/clip_range_vf", clip_range_vf)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """What a sample is clipped to before the env: the action space, or nothing with
        ``hand_samples`` (the env clips what it applies, and charges the sample's change)."""
        if self.hand_samples:
            return np.full_like(self.action_space.low, -np.inf), np.full_like(self.action_space.high, np.inf)
        return self.action_space.low, self.action_space.high

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        if self.use_sde or not isinstance(self.action_space, spaces.Box) or self.policy.squash_output \
                or not isinstance(self._last_obs, np.ndarray):
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        if isinstance(env, ShardedVecEnv):
            return self._collect_sharded(env, callback, rollout_buffer, n_rollout_steps)
        self.policy.set_training_mode(False)
        nets = RolloutNets(self.policy)
        low, high = self._bounds()
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        while n_steps < n_rollout_steps:
            # the names below are SB3's: callbacks read them through update_locals
            obs = np.asarray(self._last_obs, dtype=np.float32)
            mean, values = nets(obs)
            actions, log_probs = nets.sample(mean)
            clipped_actions = clip(actions, low, high)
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
        for rows in env.rollout(nets, self._last_obs, noise, self.gamma, *self._bounds()):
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
