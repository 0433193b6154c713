"""The loaders that unpickle: reached only when the user trusts a policy's files
(``controller.trust_pickle=true``, ``export.trust_pickle=true``), for runs trained before
fwexp wrote a policy's architecture and its normaliser as plain data.

SB3's ``load_from_zip_file`` decodes the cloudpickled entries of a zip's ``data`` (the policy's
class among them) and ``VecNormalize.save`` writes a pickle: loading either runs whatever code
its author put in it. Nothing else in fwexp's flying or exporting path imports this module.
"""
from __future__ import annotations

import pickle
from pathlib import Path

from fwexp.nets.policies import NoOptimizer


def load_policy(path: Path):
    """The SB3 policy of a PPO or SAC zip, its class and kwargs unpickled from the zip; ValueError
    naming the file when it does not load."""
    from stable_baselines3.common.save_util import load_from_zip_file

    try:
        data, params, _ = load_from_zip_file(path, device="cpu")
        kwargs = {**data.get("policy_kwargs", {}), "use_sde": bool(data.get("use_sde", False)),
                  "optimizer_class": NoOptimizer}  # PPO passes use_sde to its policy as well
        policy = data["policy_class"](data["observation_space"], data["action_space"], lambda _: 0.0, **kwargs)
        policy.load_state_dict(params["policy"])
    except Exception as exc:  # a zip of another SB3 algorithm or version: the user's to fix
        text = str(exc).splitlines()[0] if str(exc) else ""
        raise ValueError(f"controller.checkpoint: {path} does not load as a PPO or SAC model "
                         f"({type(exc).__name__}: {text})") from None
    policy.set_training_mode(False)
    return policy


def load_normalizer(path: Path):
    """``VecNormalize.save``'s pickle; ValueError naming the file when it is not one."""
    try:
        with open(path, "rb") as f:
            stats = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as exc:
        raise ValueError(f"controller.vecnormalize: cannot read {path} ({exc})") from None
    if not hasattr(stats, "normalize_obs"):
        raise ValueError(f"controller.vecnormalize: {path} does not hold VecNormalize statistics")
    return stats
