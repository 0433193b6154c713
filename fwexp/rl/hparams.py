"""The run's hyperparameters in TensorBoard's HParams tab, beside its final metrics."""
from __future__ import annotations

from typing import Mapping, Sequence

from omegaconf import OmegaConf
from stable_baselines3.common.logger import HParam

from fwexp.envs.channels import CHANNELS
from fwexp.eval import outputs
from fwexp.sim.perturb import Perturbation


def log_hparams(model, cfg, choices: Mapping, final: Mapping[str, Sequence[dict]]) -> None:
    """Write :func:`hparams` and the final metrics through ``model``'s logger, then close it.

    :param choices: the run's config group choices.
    :param final: metrics rows by prefix (``final``, ``final/<set>``).
    """
    metrics = {}
    for prefix, set_rows in final.items():
        for row in set_rows:
            for c in (*CHANNELS, "all"):
                metrics[f"{prefix}/{row['controller']}/success_{c}"] = row["success"][c]
    logger = model.logger
    for key, value in metrics.items():
        logger.record(key, value)
    logger.record("hparams", HParam(hparams(cfg, choices), metrics), exclude=("stdout", "log", "json", "csv"))
    logger.dump(model.num_timesteps)
    logger.close()


# The options named in HParams, by the key they get there. TensorBoard ticks the first five keys by
# name (case-sensitive) for display: these capitalised ones come before every other, lowercase, key.
HPARAM_GROUPS = {"aircraft": "Aircraft", "wind": "Wind", "reward": "Reward", "policy": "Policy", "task": "task",
                 "algo": "algo"}


def hparams(cfg, choices: Mapping | None = None) -> dict:
    """Flat scalar hyperparameters, enough to tell a grid's cells apart: the option of each of
    :data:`HPARAM_GROUPS` (from ``choices``, the run's group choices) and the aircraft's
    perturbation (``Perturb``), shown by default; every ``policy.*``, ``reward.*`` and ``wind.*``
    value, the learner's block (``ppo/*`` or ``sac/*``), budget, seed."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    choices = dict(choices or {})
    known = {"aircraft": plain["aircraft"]["name"], "policy": plain["policy"]["name"],  # when run outside Hydra
             "wind": outputs.wind_label(plain["wind"], {})}
    out = {key: choices.get(group, known.get(group, "unknown")) for group, key in HPARAM_GROUPS.items()}
    out["Perturb"] = Perturbation.from_dict(plain["aircraft"].get("perturb")).label()  # the aircraft's, one column
    for section in ("policy", "reward", "wind"):
        out.update(_flat(plain[section], f"{section}/"))
    name = plain["algo"]["name"]
    out.update({f"{name}/{k}": v for k, v in plain["algo"][name].items() if not k.startswith("_")})
    out.update({"algo/n_envs": plain["algo"]["n_envs"], "algo/vec_env": plain["algo"]["vec_env"],
                "train/timesteps": plain["train"]["timesteps"], "seed": plain["seed"]})
    for c in CHANNELS:  # the μ a run ends with, whatever its schedule
        end = ((plain["reward"].get("schedule") or {}).get("end_mu") or {}).get(c)
        out[f"reward/end_mu_{c}"] = plain["reward"]["mu"][c] if end is None else end
    return {k: "none" if v is None else v if isinstance(v, (bool, int, float, str)) else str(v) for k, v in out.items()}


def _flat(node: Mapping | None, prefix: str) -> dict:
    """``{prefix + dotted key: leaf}`` of a plain tree; lists are leaves, Hydra's ``_target_`` is left out."""
    out = {}
    for key, value in (node or {}).items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        elif not str(key).startswith("_"):
            out[f"{prefix}{key}"] = value
    return out
