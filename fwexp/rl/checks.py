"""The train config's checks: every ``train.*`` / ``algo.*`` / ``policy.*`` value must make sense.

:func:`check` runs before anything is built or written (the CLI's precheck, each tuning trial);
each rule lives with what it is about (the learners', CAPS', the filters'), called from here.
"""
from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.resources import group_file
from fwexp.rl import budget
from fwexp.rl.learners import carried, channel_names, check_learner
from fwexp.nets.policies import channel_log_std, policy_spec
from fwexp.rl.training_env import policy_filters


def check(cfg: DictConfig) -> None:
    """Every train.* / algo.* / policy.* value must make sense; ValueError naming the key."""
    _check_counts(cfg)
    config.check_vec_env(cfg.algo.vec_env)
    check_learner(cfg)
    if not 0.0 <= float(cfg.algo.lr_end_frac) <= 1.0:
        raise ValueError(f"algo.lr_end_frac must be in [0, 1] (got {cfg.algo.lr_end_frac})")
    terms = carried(cfg)
    policy_filters(cfg)
    if cfg.policy.extractor is not None and cfg.task.flatten:
        raise ValueError(f"task.flatten: policy '{cfg.policy.name}' convolves the (history, features) "
                         f"observation; it needs task.flatten=false")
    _check_sets(cfg)
    try:
        policy_cfg = OmegaConf.to_container(cfg.policy, resolve=True)
        channel_log_std(policy_cfg["log_std_init"], channel_names(cfg))
        policy_spec(policy_cfg)
        budget.curriculum(cfg)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"policy/reward: {exc}") from None
    if "caps" in terms and cfg.policy.squash == "sde":
        raise ValueError("algo.caps: CAPS acts on a Gaussian's mean, which policy.squash=sde does not have; "
                         "with sde give algo.caps.temporal=0 algo.caps.spatial=0")


def _check_counts(cfg) -> None:
    t, a = cfg.train, cfg.algo
    config.require_counts(t, "train", {"timesteps": False})
    config.require_counts(a, "algo", {"n_envs": False, "n_procs": False, "torch_threads": False})
    config.require_counts(t.checkpoint, "train.checkpoint", {"keep_last": False})
    for section, key in ((t.eval, "train.eval"), (t.final_eval, "train.final_eval")):
        config.require_counts(section, key, {"episodes": True})  # null: every flight of the set
    for key, value in (("train.eval.every_steps", t.eval.every_steps),
                       ("train.checkpoint.every_steps", t.checkpoint.every_steps),
                       ("train.final_eval.plots", t.final_eval.plots), ("train.final_eval.replays", t.final_eval.replays)):
        if value is None or int(value) < 0:
            raise ValueError(f"{key} must be >= 0 (got {value})")


def _check_sets(cfg) -> None:
    """The scenario sets and controllers the evaluations name exist."""
    t = cfg.train
    for key, group, names in (("train.eval.scenarios", "scenarios", [t.eval.scenarios]),
                              ("train.final_eval.scenarios", "scenarios", [t.final_eval.scenarios]),
                              ("train.final_eval.also", "scenarios", t.final_eval.also),
                              ("train.final_eval.compare", "controller", t.final_eval.compare)):
        for name in names:
            try:
                group_file(group, name)
            except ValueError as exc:
                raise ValueError(f"{key}: {exc}") from None
