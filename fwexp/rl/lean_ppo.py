"""The one module that owns SB3's PPO: a lean acting path and a lean update (SB3 pinned in pyproject.toml).

At 4 envs and 64-64 networks, SB3's ``collect_rollouts`` spends more time in torch's per-call
overhead (a forward pass of actor and critic for a batch of 4, the distribution objects) than
in the arithmetic (docs/BENCHMARKS.md). :class:`LeanPPO` keeps the rest of SB3's PPO (the
buffer, the callbacks, the logger, saving and loading as ``PPO``) and replaces the acting step
of a rollout and the update. Acting is the one rollout engine's (:mod:`fwexp.rl.rollout_engine`),
in this process or in the workers of a :class:`fwexp.rl.sharded.ShardedVecEnv`; its rows are
replayed here to the callbacks (the locals SB3's own rollout hands them) and to the buffer.
The learning is PPO's; the numbers differ from SB3's path in float32 rounding (numpy and torch
sum a matrix product in different orders), so one seed is not bit-identical to ``PPO``'s run.

The update (:meth:`LeanPPO.train`) is SB3's, op for op and bit for bit (tested), without its
per-minibatch copies (the rollout is turned into tensors once), distribution objects and
per-minibatch ``.item()`` calls. When actor and critic share no weight (the MLP's flatten
extractor, or one extractor each), the critic's forward and backward pass of each minibatch
runs on a second thread beside the actor's: each half reaches only its own parameters, so the
gradients are the joint loss's, and the update takes about 3/4 of SB3's time on 2 cores. It adds
a :class:`fwexp.rl.caps.Caps` loss term when given one.

This is the only module that reaches into SB3's private API (``_last_obs``,
``_update_info_buffer``, ``_n_updates``, ...); docs/TESTING.md says how to move to SB3's next
release. gSDE (``use_sde``, ``policy.squash=sde``) and non-Box spaces take SB3's own paths.
"""
from __future__ import annotations

import functools
import math
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import closing

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.utils import explained_variance
from stable_baselines3.common.vec_env import VecEnv

from fwexp.rl.caps import Caps
from fwexp.nets.numpy_actor import clip
from fwexp.rl.rollout_engine import Rollout, RolloutNets, draw_noise, fly
from fwexp.rl.sharded import ShardedVecEnv

LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # as torch's Normal spells it: the same float
ENTROPY_CONST = 0.5 + 0.5 * math.log(2 * math.pi)
BUFFER_FIELDS = ("observations", "actions", "values", "log_probs", "advantages", "returns")
OLD_CAPS_KEYS = ("caps_temporal", "caps_spatial", "caps_sigma", "caps_channels", "caps_weights")  # before Caps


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
                setattr(buffer, name, buffer.swap_and_flatten(getattr(buffer, name)))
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
    """``stable_baselines3.PPO`` whose rollouts act through the rollout engine and whose update
    can add a CAPS term (module doc).

    :param caps: the CAPS loss term (:class:`fwexp.rl.caps.Caps`); None: none.
    :param update_threads: 2: the critic's half of each minibatch on a second thread when actor and
        critic share no weight; 1: both in one thread (the same parameters either way).
    :param hand_samples: step the env with the sampled actions unclipped (the env clips what it
        applies): ``reward.smoothness.charge=sample`` charges their change.
    """

    def __init__(self, *args, caps: Caps | None = None, update_threads: int = 2, hand_samples: bool = False,
                 **kwargs):
        if update_threads not in (1, 2):
            raise ValueError(f"algo.ppo.update_threads: 1 or 2 (got {update_threads!r})")
        self.update_threads = update_threads
        self.hand_samples = bool(hand_samples)
        self.caps = caps if caps is not None and caps.active else None
        super().__init__(*args, **kwargs)
        if self.hand_samples and (self.use_sde or self.policy.squash_output):
            raise ValueError("reward.smoothness.charge=sample: the env is handed LeanPPO's Gaussian samples; "
                             "it needs policy.squash clip or tanh_mean")
        if self.caps is not None and not self._lean():
            raise ValueError("algo.caps: CAPS needs a Gaussian policy without gSDE (policy.squash clip or tanh_mean)")

    @classmethod
    def load(cls, path, *args, **kwargs):
        """SB3's; a checkpoint of a version before :class:`Caps` carried CAPS as five attributes,
        which become the term it trained with."""
        model = super().load(path, *args, **kwargs)
        old = {k: vars(model).pop(k) for k in OLD_CAPS_KEYS if k in vars(model)}
        if old:
            term = Caps(*(old.get(k) for k in OLD_CAPS_KEYS[:3]), old.get("caps_channels"), old.get("caps_weights"))
            model.caps = term if term.active else None
        return model

    def _lean(self) -> bool:
        """A plain diagonal Gaussian on a Box: what the numpy rollout and the lean update compute."""
        return (not self.use_sde and isinstance(self.action_space, spaces.Box) and not self.policy.squash_output
                and hasattr(self.policy, "log_std"))

    def train(self) -> None:
        """SB3's ``PPO.train``, op for op (the same parameters after it, bit for bit), plus CAPS."""
        if not self._lean():
            return super().train()
        policy = self.policy
        policy.set_training_mode(True)
        self._update_learning_rate(policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)
        data = FlatRollout(self.rollout_buffer)
        params = list(policy.parameters())
        logs = {"pg": [], "value": [], "entropy": [], "clip": [], "caps": [], "kl": []}
        started_s = time.perf_counter()
        split = self.update_threads == 2 and _disjoint(policy)  # no shared weight: the halves of a step on two threads
        for epoch in range(self.n_epochs):
            logs["kl"] = []
            indices = th.from_numpy(np.random.permutation(data.size))  # RolloutBuffer.get's draw
            stopped = False
            for start in range(0, data.size, self.batch_size):
                loss, stopped = self._minibatch(data, indices[start:start + self.batch_size], clip_range,
                                                clip_range_vf, split, logs)
                if stopped:
                    break
                th.nn.utils.clip_grad_norm_(params, self.max_grad_norm)
                policy.optimizer.step()
            self._n_updates += 1
            if stopped:
                break
        self._log_update(logs, loss, clip_range, clip_range_vf)
        self.logger.record("time/update_s", time.perf_counter() - started_s)

    def _minibatch(self, data: FlatRollout, idx: th.Tensor, clip_range: float, clip_range_vf, split: bool,
                   logs: dict) -> tuple[th.Tensor, bool]:
        """One minibatch's gradients (none when the KL is past the target: the update stops);
        returns (its loss, whether the update stops)."""
        self.policy.optimizer.zero_grad()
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
        logs["kl"].append(kl)
        logs["value"].append(value_loss.detach())
        return actor_loss.detach() + self.vf_coef * value_loss.detach(), stop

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
        if self.caps is not None:
            smooth = self.caps.loss(functools.partial(actor_mean, self.policy), data, idx, obs, mean,
                                    self.action_space.low, self.action_space.high)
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

    def _log_update(self, logs: dict, loss: th.Tensor, clip_range: float, clip_range_vf) -> None:
        """SB3's train/* records (the means over Python floats, as SB3 takes them; the KL of the
        last epoch, as SB3's)."""
        buffer = self.rollout_buffer
        record = self.logger.record
        for key, name in (("entropy", "entropy_loss"), ("pg", "policy_gradient_loss"), ("value", "value_loss"),
                          ("kl", "approx_kl"), ("clip", "clip_fraction"), ("caps", "caps_loss")):
            if key != "caps" or logs["caps"]:
                record(f"train/{name}", np.mean(th.stack(logs[key]).tolist()))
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
        """SB3's rollout, flown by the rollout engine: here one step a chunk, or by every share of
        a :class:`ShardedVecEnv` at once, then replayed (:meth:`_replay`). A stop asked for during
        a sharded rollout takes effect at its replay, as it would have at that step."""
        if not (self._lean() and isinstance(self._last_obs, np.ndarray)):
            return super().collect_rollouts(env, callback, rollout_buffer, n_rollout_steps)
        self.policy.set_training_mode(False)
        nets = RolloutNets(self.policy)
        rollout_buffer.reset()
        callback.on_rollout_start()
        noise = draw_noise(n_rollout_steps, env.num_envs, self.action_space.shape[0])
        low, high = self._bounds()
        if isinstance(env, ShardedVecEnv):
            chunks = env.rollout(nets, self._last_obs, noise, self.gamma, low, high)
        else:  # one step a chunk: the callbacks see each step before the env takes the next
            chunks = fly(env, nets, self._last_obs, noise, self.gamma, low, high, chunk_steps=1)
        step_locals = {"self": self, "env": env, "callback": callback, "rollout_buffer": rollout_buffer,
                       "n_rollout_steps": n_rollout_steps, "n_steps": 0}
        with closing(chunks):  # a stop: the sharded rollout's other chunks are drained
            for rows in chunks:
                if not self._replay(rows, callback, rollout_buffer, step_locals, low, high):
                    return False
        self._last_obs = rows.last_obs
        values = th.from_numpy(nets.values(np.asarray(rows.last_obs, dtype=np.float32)))
        rollout_buffer.compute_returns_and_advantage(last_values=values, dones=self._last_episode_starts)
        callback.update_locals({"values": values})
        callback.on_rollout_end()
        return True

    def _replay(self, rows: Rollout, callback: BaseCallback, rollout_buffer: RolloutBuffer, step_locals: dict,
                low, high) -> bool:
        """Hand each step of ``rows`` to the callbacks (SB3's names for its locals) and to the
        buffer, as SB3's rollout does; False when a callback stops the learning."""
        for t in range(len(rows.obs)):
            rewards, dones, infos = rows.rewards[t], rows.dones[t], rows.infos[t]
            self.num_timesteps += rollout_buffer.n_envs
            step_locals.update(actions=rows.actions[t], clipped_actions=clip(rows.actions[t], low, high),
                               values=rows.values[t], log_probs=rows.log_probs[t], new_obs=rows.new_obs(t),
                               rewards=rewards, dones=dones, infos=infos)
            callback.update_locals(step_locals)
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            step_locals["n_steps"] += 1
            _add(rollout_buffer, rows.obs[t], rows.actions[t], rewards, self._last_episode_starts, rows.values[t],
                 rows.log_probs[t])
            self._last_episode_starts = dones
        return True
