"""A training's budget arithmetic: rollout boundaries, the budget in whole rollouts, the curriculum over it.

Light on purpose (no torch, no SB3): the tuner sizes its trials with it before any training.
"""
from __future__ import annotations

from omegaconf import OmegaConf

from fwexp.rl.curriculum import Curriculum, build_curriculum

# algo.name -> the key of its block counting each env's steps from one rollout boundary (where
# the callbacks act) to the next: PPO's rollout, SAC's env steps between updates
STEPS_PER_ROLLOUT = {"ppo": "n_steps", "sac": "train_freq"}


def rollout_size(cfg) -> int:
    """Samples from one rollout boundary to the next, that many env steps of every env
    (``algo.ppo.n_steps * algo.n_envs``; SAC: ``algo.sac.train_freq * algo.n_envs``): PPO
    stops only between rollouts."""
    name = cfg.algo.name
    return int(cfg.algo[name][STEPS_PER_ROLLOUT[name]]) * int(cfg.algo.n_envs)


def whole_rollouts(cfg, timesteps: int) -> int:
    """``timesteps`` rounded up to whole rollouts (:func:`rollout_size`)."""
    size = rollout_size(cfg)
    return -(-int(timesteps) // size) * size


def total_timesteps(cfg) -> int:
    """The run's budget, ``train.timesteps`` in whole rollouts."""
    return whole_rollouts(cfg, cfg.train.timesteps)


def curriculum(cfg) -> Curriculum:
    """The reward's μ/λ schedule and the task curriculum over the run's budget."""
    return build_curriculum(OmegaConf.to_container(cfg.reward, resolve=True), total_timesteps(cfg),
                            OmegaConf.to_container(cfg.train.task_curriculum, resolve=True))
