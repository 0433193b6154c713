"""The training envs: one env with the policy's filters or its base controller, and the VecEnv of them.

:func:`make_venv` is the one place ``algo.vec_env``, ``algo.n_envs``, ``algo.n_procs`` and
``algo.normalize`` become a VecEnv; :func:`policy_filters` is the one reading of what stands
between the policy and the aircraft (``policy.lowpass_s``, ``policy.rate_per_s``, ``policy.residual``).
"""
from __future__ import annotations

import functools
import signal
from typing import Mapping

from omegaconf import OmegaConf
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

from fwexp import config
from fwexp.controllers.residual import KEY as RESIDUAL_KEY, ResidualWrapper, residual_spec
from fwexp.envs import make_env
from fwexp.envs.lowpass import KEY as LOWPASS_KEY, RATE_KEY, SLEW_KEY, LowpassWrapper, filters
from fwexp.envs.observation import ACTION_PREFIX
from fwexp.rl.learners import channel_names, learner
from fwexp.rl.sharded import ShardedVecEnv
from fwexp.rl.vecenv import InfoSharingDummyVecEnv


def make_training_env(env_cfg: Mapping, in_worker: bool, action_filters: Mapping | None = None):
    """One training env, stepped through the policy's filters or its base controller
    (:func:`policy_filters`) when it has any; in a worker process Ctrl-C is the parent's to handle."""
    if in_worker:  # the terminal sends SIGINT to the whole process group
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    env = make_env(env_cfg)
    action_filters = action_filters or {}
    if RESIDUAL_KEY in action_filters:
        env = ResidualWrapper(env, action_filters[RESIDUAL_KEY])
    elif action_filters:
        env = LowpassWrapper(env, *(action_filters.get(k) for k in (LOWPASS_KEY, RATE_KEY, SLEW_KEY)))
    return Monitor(env)


def policy_filters(cfg) -> dict:
    """What stands between the policy and the aircraft, as the trained signature carries it:
    ``policy.lowpass_s``, ``policy.rate_per_s`` and ``policy.slew_per_s`` as ``{key: {channel: value}}``
    (:func:`fwexp.envs.lowpass.filters`), or ``policy.residual`` as ``{residual: {...}}``
    (:func:`fwexp.controllers.residual.residual_spec`); checked, the empty ones left out."""
    taus, rates, slews = (None if v is None else OmegaConf.to_container(v)
                          for v in (cfg.policy.get(k) for k in (LOWPASS_KEY, RATE_KEY, SLEW_KEY)))
    spec = filters(taus, rates, channel_names(cfg), slews)
    features = list(cfg.task.features)
    unseen = [c for c in channel_names(cfg) if "action" not in features and ACTION_PREFIX + c not in features]
    if spec and unseen:
        raise ValueError(f"policy.{next(iter(spec))}: the policy must observe the action it filters; task.features "
                         f"lacks {ACTION_PREFIX}{unseen[0]} (add 'action')")
    residual = cfg.policy.get(RESIDUAL_KEY)
    residual = residual_spec(None if residual is None else OmegaConf.to_container(residual, resolve=True),
                             channel_names(cfg), functools.partial(config.compose_option, "controller"))
    if residual is not None and spec:
        raise ValueError(f"policy.{RESIDUAL_KEY}: give a residual policy no filter (policy.{next(iter(spec))}); "
                         f"policy.{RESIDUAL_KEY}=null lets the policy fly alone")
    return spec if residual is None else {RESIDUAL_KEY: residual}


def make_venv(cfg, seed: int):
    """``algo.n_envs`` training envs in a DummyVecEnv, a SubprocVecEnv or a ShardedVecEnv over
    ``algo.n_procs`` processes, seeded from ``seed``, wrapped in VecNormalize when
    ``algo.normalize`` asks for it (its return discounted by the learner's gamma); returns
    (venv, normalizer)."""
    kind = cfg.algo.vec_env
    thunks = [functools.partial(make_training_env, config.env_kwargs(cfg), kind == "subproc", policy_filters(cfg))
              ] * int(cfg.algo.n_envs)
    if kind == "sharded":
        venv = ShardedVecEnv(thunks, int(cfg.algo.n_procs))
    else:
        venv = (SubprocVecEnv if kind == "subproc" else InfoSharingDummyVecEnv)(thunks)
    venv.seed(int(seed))
    norm = cfg.algo.normalize
    if not (norm.obs or norm.reward):
        return venv, None
    normalizer = VecNormalize(venv, norm_obs=bool(norm.obs), norm_reward=bool(norm.reward),
                              gamma=float(learner(cfg.algo).get("gamma", 0.99)))
    return normalizer, normalizer
