"""A trained policy's files read as data, so that flying or exporting one runs none of its code.

An SB3 ``model.zip`` stores parts of its ``data`` entry as cloudpickle, and SB3's loader
unpickles them: a crafted zip runs code when it is loaded. ``VecNormalize.save`` is a pickle.
Here nothing is unpickled:

- the zip's ``data`` entry is read as JSON and its pickled values are never decoded; the
  policy's architecture comes from the trained signature (``policy`` and ``learner``, plain data
  that ``fwexp train`` writes into the zip and into ``policy.yaml``), and the network is built
  by fwexp's own classes (:mod:`fwexp.nets.policies`, SB3's ``SACPolicy``);
- the weights are ``policy.pth`` read with ``torch.load(..., weights_only=True)``, which loads
  tensors and refuses any other object;
- the VecNormalize statistics are ``vecnormalize.json`` (:func:`fwexp.rundir.write_normalizer`), written by
  ``fwexp train`` beside the pickle, which only ``resume`` reads.

A run trained before the signature carried its architecture is refused in one line, unless
the user trusts its files (``controller.trust_pickle=true``): then SB3's own loader reads it
(:mod:`fwexp.controllers.pickled`, the one module that unpickles).
"""
from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from fwexp.errors import one_line
from fwexp.rundir import NORMALIZER_FORMAT

TASK_ATTR = "fwexp_task"  # the model attribute (saved in its zip's data, as JSON) holding the trained signature
LEARNER_KEY, POLICY_KEY = "learner", "policy"  # the trained signature's architecture entries
LEARNERS = ("ppo", "sac")  # the learners whose policies are rebuilt (PPO's from fwexp.nets.policies.policy_spec)
ARCH_KEYS = ("squash", "activation", "net_arch", "log_std_init", "ortho_init", "share_features_extractor",
             "extractor")  # the conf/policy keys the network is built from (fwexp.nets.policies.policy_spec)
SB3_MLP_POLICY = {"squash": "clip", "activation": "tanh", "net_arch": {"pi": [64, 64], "vf": [64, 64]},
                  "log_std_init": 0.0, "ortho_init": True, "share_features_extractor": True,
                  "extractor": None}  # the conf/policy mapping of SB3's PPO "MlpPolicy" with its defaults
TRUST_HINT = ("only for files you made or trust, ++controller.trust_pickle=true (export: export.trust_pickle=true) lets "
              "SB3's loader unpickle them, and a crafted file runs code")


def architecture(policy_cfg: Mapping, learner: str) -> dict:
    """The trained signature's architecture: the learner's name and the ``conf/policy`` keys
    the network is built from (plain data; the filters and the residual are stored apart)."""
    return {LEARNER_KEY: str(learner), POLICY_KEY: {k: policy_cfg[k] for k in ARCH_KEYS}}


# --------------------------------------------------------------------------- the task


TRAINED_TASK_KEYS = ("history", "flatten", "features", "error_avg_s")  # the task settings an observation depends on


def task_signature(env) -> dict:
    """The task settings a policy depends on, read from the env it is trained or flown in.

    :param env: an ``AttitudeEnv`` (possibly wrapped).
    :return: ``{"aircraft", "history", "features", "flatten"}`` with ``features`` expanded
        (``action`` becomes one ``action_<channel>`` per channel), and ``error_avg_s`` when a
        feature is an error's mean.
    """
    base = env.unwrapped
    shape = base.observation_space.shape
    features = list(base.feature_names)
    flatten = len(shape) == 1
    signature = {"aircraft": base.aircraft.name, "history": int(shape[0] // len(features) if flatten else shape[0]),
                 "features": features, "flatten": flatten}
    if base.observation.error_avg_s is not None:
        signature["error_avg_s"] = base.observation.error_avg_s
    return signature


def check_task(trained: Mapping, env, source: str) -> None:
    """ValueError naming the first task setting of ``trained`` that ``env`` does not have.

    :param trained: a :func:`task_signature` (keys it lacks are not checked).
    :param source: the file named in the message.
    """
    here = task_signature(env)
    for key in ("aircraft", *TRAINED_TASK_KEYS):
        if key in trained and trained[key] != here.get(key):
            name = "aircraft.name" if key == "aircraft" else f"task.{key}"
            raise ValueError(f"{source}: trained with {name}={_show(trained[key])}, this env has "
                             f"{name}={_show(here.get(key))}; fly it with the training settings")


def _show(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


# --------------------------------------------------------------------------- the zip


def read_zip(path: Path) -> tuple[dict, dict]:
    """(the zip's ``data`` as JSON, the policy's tensors); ValueError naming the file when an entry
    is missing, is not JSON, or holds anything but tensors."""
    import torch  # late: torch is slow to import, and only policies need it

    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
            weights = z.read("policy.pth")
    except (zipfile.BadZipFile, KeyError, OSError, ValueError) as exc:
        raise ValueError(f"controller.checkpoint: {path} is not a readable SB3 model zip ({exc})") from None
    try:
        state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch's UnpicklingError names the object it refused
        raise ValueError(f"controller.checkpoint: {path}: policy.pth holds more than tensors; refused "
                         f"({type(exc).__name__}: {one_line(exc)})") from None
    if not isinstance(data, dict) or not isinstance(state, Mapping):
        raise ValueError(f"controller.checkpoint: {path} is not an SB3 model zip (data or policy.pth of another shape)")
    return data, dict(state)


def zip_signature(data: Mapping) -> dict | None:
    """The trained signature stored in a zip's data (``fwexp_task``), if it is plain data."""
    signature = data.get(TASK_ATTR)
    return signature if isinstance(signature, dict) and not _pickled(signature) else None


def _pickled(value) -> bool:
    """Whether a JSON value of SB3's data holds a cloudpickle entry (never decoded here)."""
    if isinstance(value, dict):
        return ":serialized:" in value or any(_pickled(v) for v in value.values())
    if isinstance(value, list):
        return any(_pickled(v) for v in value)
    return False


# --------------------------------------------------------------------------- the policy


def load_policy(path: Path, env, trained_with: Mapping | None = None, trust_pickle: bool = False) -> tuple:
    """(SB3 policy, the zip's trained signature or None) of a model zip, for ``env``'s spaces.

    The network is built from the architecture in the zip's signature, else in ``trained_with``
    (``policy.yaml``'s); with neither, the zip is refused unless ``trust_pickle``.
    """
    data, state = read_zip(path)
    signature = zip_signature(data)
    check_task(signature or {}, env, str(path))  # before the shapes: it names the setting that differs
    check_task(trained_with or {}, env, str(path))
    for space in ("observation", "action"):  # as SB3 writes them, readable without decoding the space
        found, expected = (data.get(f"{space}_space") or {}).get("_shape"), tuple(getattr(env, f"{space}_space").shape)
        if isinstance(found, list) and tuple(found) != expected:
            raise ValueError(f"{path}: the model's {space} space has shape {tuple(found)}, the env's is {expected} "
                             f"(trained with other task/aircraft settings?)")
    described = next((s for s in (signature, trained_with) if s and LEARNER_KEY in s), None)
    if described is None and trust_pickle:
        from fwexp.controllers import pickled  # the trusted loader: it unpickles

        return pickled.load_policy(path), signature
    return build_policy(described or {}, state, env, str(path)), signature



def build_policy(signature: Mapping, state: Mapping, env, source: str):
    """The SB3 policy the signature describes, for ``env``'s spaces, with ``state``'s weights.

    :param signature: a trained signature with ``learner`` and ``policy`` (:func:`architecture`).
    :param source: the file named in errors.
    """
    learner, policy_cfg = signature.get(LEARNER_KEY), signature.get(POLICY_KEY)
    if learner not in LEARNERS or not isinstance(policy_cfg, Mapping):
        raise ValueError(f"controller.checkpoint: {source} does not say how its network is built (trained before "
                         f"fwexp wrote its architecture, or not by fwexp train); {TRUST_HINT}")
    from fwexp.nets.policies import NoOptimizer  # late: torch

    policy_class, kwargs, use_sde = _spec(learner, dict(policy_cfg), source)
    try:
        policy = policy_class(env.observation_space, env.action_space, lambda _: 0.0, use_sde=use_sde,
                              optimizer_class=NoOptimizer, **kwargs)
        policy.load_state_dict(state, strict=True)
    except (RuntimeError, TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"controller.checkpoint: {source}: its weights do not fit the network its signature "
                         f"describes in this env ({one_line(exc)})") from None
    policy.set_training_mode(False)
    return policy


def _spec(learner: str, policy_cfg: dict, source: str) -> tuple[type, dict, bool]:
    """(policy class, kwargs, use_sde) from the architecture, built by the spec train used."""
    from fwexp.nets.policies import policy_spec, sac_policy_spec  # late: torch

    missing = [k for k in ARCH_KEYS if k not in policy_cfg]
    if missing:
        raise ValueError(f"controller.checkpoint: {source}: its signature's policy lacks {', '.join(missing)}")
    try:
        if learner == "sac":
            _, kwargs, _ = sac_policy_spec(policy_cfg)
            from stable_baselines3.sac.policies import SACPolicy

            return SACPolicy, kwargs, False
        policy_class, kwargs, extra = policy_spec(policy_cfg)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"controller.checkpoint: {source}: {one_line(exc)}") from None
    return policy_class, kwargs, bool(extra.get("use_sde", False))


# --------------------------------------------------------------------------- VecNormalize


@dataclass(frozen=True)
class RunningStats:
    """VecNormalize's ``obs_rms``: the running mean and variance of each observation entry."""

    mean: np.ndarray
    var: np.ndarray
    count: float


@dataclass(frozen=True)
class ObsNormalizer:
    """VecNormalize's observation normalisation, from its statistics alone: what
    ``VecNormalize.normalize_obs`` computes, with the attributes the actors read."""

    obs_rms: RunningStats
    epsilon: float
    clip_obs: float
    norm_obs: bool = True

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.norm_obs:
            return obs
        std = np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip((obs - self.obs_rms.mean) / std, -self.clip_obs, self.clip_obs).astype(np.float32)


def read_normalizer(path: Path, trust_pickle: bool = False):
    """The statistics of a ``vecnormalize.json``; a pickled ``vecnormalize.pkl`` only when trusted.
    ValueError naming the file otherwise."""
    path = Path(path).expanduser()
    if path.suffix != ".json":
        if not trust_pickle:
            raise ValueError(f"controller.vecnormalize: {path} is a pickle (fwexp reads vecnormalize.json, which "
                             f"train writes beside it); {TRUST_HINT}")
        from fwexp.controllers import pickled  # the trusted loader: it unpickles

        return pickled.load_normalizer(path)
    try:
        content = json.loads(path.read_text())
        if content.get("format") != NORMALIZER_FORMAT:
            raise ValueError(f"format is not {NORMALIZER_FORMAT}")
        stats = RunningStats(np.asarray(content["mean"], np.float64), np.asarray(content["var"], np.float64),
                             float(content["count"]))
        return ObsNormalizer(stats, float(content["epsilon"]), float(content["clip_obs"]), bool(content["norm_obs"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"controller.vecnormalize: cannot read {path} ({one_line(exc)})") from None


__all__ = ["TASK_ATTR", "SB3_MLP_POLICY", "task_signature", "check_task", "architecture", "read_zip", "zip_signature", "load_policy", "build_policy", "ObsNormalizer",
           "RunningStats", "read_normalizer", "TRUST_HINT"]
