"""Composing a command's config, the config -> env-kwargs edge, and the checks every command shares.

The schemas (types only) are in :mod:`fwexp.schemas`; the precheck (:mod:`fwexp.precheck`)
composes against them, then applies :func:`check_numbers` and builds the plain objects once, so
that value errors (mu <= 0, min > max, a JSBSim rate that is not a multiple of the control
rate) fail before any run directory is made.
"""
from __future__ import annotations

import math
from typing import Any

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from fwexp import schemas
from fwexp.envs.rewards import REWARD_KEYS
from fwexp.resources import CONF_DIR, group_options


class ConfigError(ValueError):
    """A bad configuration value; its message names the key."""


def compose(name: str, overrides=()) -> DictConfig:
    """The composed config of command ``name`` as the CLI builds it: inside a Hydra run or the
    precheck in their context, elsewhere (tests, notebooks) in one of its own."""
    schemas.register()
    if GlobalHydra.instance().is_initialized():
        return hydra_compose(config_name=name, overrides=list(overrides))
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name=name):
        return hydra_compose(config_name=name, overrides=list(overrides))


def compose_option(group: str, name: str) -> dict:
    """One option of a group with its own defaults list applied (``pid_tuned`` extends ``pid``)."""
    if name not in group_options(group):
        raise ConfigError(f"unknown {group} '{name}' (allowed: {', '.join(group_options(group))})")
    return OmegaConf.to_container(compose("evaluate", [f"{group}={name}"])[group], resolve=True)


def hydra_choices() -> dict:
    """The config group options of the Hydra run in progress (``{"wind": "moderate", ...}``), else {}."""
    return dict(HydraConfig.get().runtime.choices) if HydraConfig.initialized() else {}


def env_kwargs(cfg: DictConfig) -> dict:
    """Plain keyword arguments of :func:`fwexp.envs.make_env` from a composed config: the one place
    a config becomes the env's arguments (no DictConfig inside)."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    reward = {k: v for k, v in (plain["reward"] or {}).items() if k in REWARD_KEYS}  # not the trainer's schedule
    return {"aircraft": plain["aircraft"], "wind": plain["wind"], "reward": reward, **plain["task"]}


# algo.vec_env: the VecEnv of the training envs (fwexp.rl.training_env.make_venv). Here, not in rl/, because
# bench checks it too, below rl in the layers.
VEC_ENVS = ("dummy", "subproc", "sharded")


def check_vec_env(name: str) -> None:
    if name not in VEC_ENVS:
        raise ConfigError(f"algo.vec_env: unknown '{name}' (allowed: {', '.join(VEC_ENVS)})")


def check_numbers(cfg: DictConfig) -> None:
    """Rules every command shares, over the whole tree: no NaN or infinite number anywhere, and
    seeds (``seed`` or ``*_seed``) non-negative integers, as numpy's SeedSequence needs."""
    for key, value in _leaves(OmegaConf.to_container(cfg, resolve=False, throw_on_missing=False)):
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{key} must be finite (got {value})")
        name = key.rsplit(".", 1)[-1]
        if (name == "seed" or name.endswith("_seed")) and value is not None and (
                isinstance(value, bool) or not isinstance(value, int) or value < 0):
            raise ConfigError(f"{key} must be an integer >= 0 (got {value})")


def _leaves(node: Any, prefix: str = ""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, f"{prefix}{k}.")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, f"{prefix[:-1]}[{i}].")
    else:
        yield prefix[:-1], node


def require_counts(section: DictConfig, prefix: str, counts: dict[str, bool]) -> None:
    """Each ``counts`` key of ``section`` must be an integer >= 1 (or null where its flag allows)."""
    for key, allow_null in counts.items():
        value = section[key]
        if not (value is None and allow_null) and (value is None or int(value) < 1):
            raise ConfigError(f"{prefix}.{key} must be >= 1{' or null' if allow_null else ''} (got {value})")
