"""The learners ``algo.name`` chooses (PPO, SAC): their registry, their own rules, and building one.

A learner's keyword arguments are the block of its name (``algo.ppo``, ``algo.sac``), with a
``_target_`` that may name a subclass (:func:`learner_class`). What a learner carries beyond
SB3's own keywords, a CAPS loss term (``caps``) and ``hand_samples``, it declares by taking
that keyword (:class:`fwexp.rl.lean_ppo.LeanPPO` takes both): :func:`carried` asks the class.
"""
from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Callable, Sequence

import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from stable_baselines3.common.utils import LinearSchedule
from torch import nn

from fwexp.rl.caps import Caps
from fwexp.nets.policies import channel_log_std, policy_spec, sac_policy_spec, set_channel_log_std


def channel_names(cfg) -> list[str]:
    """The aircraft's action channels, in the action's order (what per-channel settings name)."""
    return [c.name for c in cfg.aircraft.channels]


def learner(algo):
    """The learner's keyword-argument block: ``algo.ppo`` or ``algo.sac``, by ``algo.name``."""
    return algo[algo.name]


def learner_class(algo) -> type:
    """The class the learner's ``_target_`` names; a bad one fails in one line naming the key."""
    target = str(learner(algo).get("_target_", ""))
    module, _, name = target.rpartition(".")
    try:  # importlib, not Hydra's get_class, which logs its own lines first
        target_class = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f"algo.{algo.name}._target_: cannot import '{target}' ({exc})") from None
    if not isinstance(target_class, type):
        raise ValueError(f"algo.{algo.name}._target_: '{target}' is not a class")
    return target_class


def check_learner(cfg) -> None:
    """``algo.name`` is a learner whose block is there and names a class; the learner's own rules."""
    name = cfg.algo.name
    if name not in LEARNERS:
        raise ValueError(f"algo.name: unknown '{name}' (allowed: {', '.join(LEARNERS)})")
    if cfg.algo.get(name) is None:
        raise ValueError(f"algo.{name}: missing (the keyword arguments of the learner, with _target_)")
    learner_class(cfg.algo)
    LEARNERS[name].check(cfg)


def carried(cfg) -> dict:
    """What the learner carries beyond SB3's keywords: the CAPS term of ``algo.caps`` (none when
    its weights are 0) and ``hand_samples`` when ``reward.smoothness.charge=sample``; refused in
    one line when the learner's class does not take it."""
    out = {}
    target = learner(cfg.algo).get("_target_")
    caps = Caps.from_config(cfg.algo.get("caps"), channel_names(cfg))
    if caps is not None:
        if not _takes(learner_class(cfg.algo), "caps"):
            raise ValueError(f"algo.caps: {target} carries no CAPS term (it takes no caps=; "
                             f"fwexp.rl.lean_ppo.LeanPPO does); with it give algo.caps.temporal=0 algo.caps.spatial=0")
        out["caps"] = caps
    if cfg.reward.smoothness.get("charge", "flown") == "sample":
        if not _takes(learner_class(cfg.algo), "hand_samples"):
            raise ValueError(f"reward.smoothness.charge=sample: only LeanPPO hands the env its unclipped samples "
                             f"(algo.{cfg.algo.name}._target_={target} takes no hand_samples=)")
        out["hand_samples"] = True
    return out


def _takes(cls: type, keyword: str) -> bool:
    return keyword in inspect.signature(cls).parameters


def build_model(cfg, venv):
    """A fresh learner from its ``algo`` block (instantiated by Hydra: its ``_target_`` may name a
    subclass) and ``policy``."""
    policy_cfg = OmegaConf.to_container(cfg.policy, resolve=True)
    entry = LEARNERS[cfg.algo.name]
    policy_cls, policy_kwargs, extra = entry.policy_spec(policy_cfg)
    make = instantiate(learner(cfg.algo), _partial_=True)
    model = make(policy=policy_cls, env=venv, policy_kwargs=policy_kwargs, seed=int(cfg.seed), device="cpu",
                 verbose=0, **extra, **_lr_schedule(cfg.algo), **carried(cfg))
    entry.set_log_std(model, policy_cfg, channel_names(cfg))
    return model


def _lr_schedule(algo) -> dict:
    """``learning_rate`` falling linearly over the budget to ``lr_end_frac`` of its value (SB3's
    progress runs over the whole budget, resumes included); nothing to add when it is constant."""
    frac = float(algo.lr_end_frac)
    if frac == 1.0:
        return {}
    lr = float(learner(algo).learning_rate)
    return {"learning_rate": LinearSchedule(lr, lr * frac, 1.0)}


# --------------------------------------------------------------------------- SAC's specifics


def check_sac(cfg) -> None:
    """SAC's rules: an integer ``train_freq``, an MLP policy, its squashing (:func:`sac_policy_spec`)."""
    freq = cfg.algo.sac.get("train_freq")
    if isinstance(freq, bool) or not isinstance(freq, int) or freq < 1:
        raise ValueError(f"algo.sac.train_freq must be an integer >= 1, env steps between updates (got {freq})")
    if cfg.policy.extractor is not None:
        raise ValueError(f"policy.extractor: algo=sac trains MLP policies only (policy=mlp); "
                         f"policy '{cfg.policy.name}' has a CNN extractor")
    sac_policy_spec(OmegaConf.to_container(cfg.policy, resolve=True))


def set_sac_log_std(model, policy_cfg: dict, channel_names: Sequence[str]) -> None:
    """Start SAC's log std at ``policy.log_std_init`` per channel: its log std is a linear layer of
    the actor's features, whose bias this sets (so a throttle can start wider, as with PPO)."""
    values = channel_log_std(policy_cfg["log_std_init"], channel_names)
    if values is None:
        values = [float(policy_cfg["log_std_init"])] * len(channel_names)
    layer = model.actor.log_std
    target = layer.bias if isinstance(layer, nn.Linear) else layer  # gSDE (use_sde): a (features, channels) parameter
    with torch.no_grad():
        target.copy_(torch.tensor(values, dtype=target.dtype).expand_as(target))


# --------------------------------------------------------------------------- the registry


@dataclass(frozen=True)
class Learner:
    """What differs between learners, for building one from the config.

    :param policy_spec: a ``conf/policy`` mapping -> (policy, policy_kwargs, extra learner kwargs).
    :param set_log_std: starts the policy's log std per channel (model, policy mapping, channel names).
    :param check: the learner's own config rules (ValueError naming the key).
    """

    policy_spec: Callable[[dict], tuple]
    set_log_std: Callable
    check: Callable = lambda cfg: None


LEARNERS = {"ppo": Learner(policy_spec, set_channel_log_std),
            "sac": Learner(sac_policy_spec, set_sac_log_std, check_sac)}
