"""A trained stable-baselines3 PPO or SAC model flown as a controller, in memory or from a zip.

A model trained by ``fwexp train`` carries the task settings it was trained with
(:func:`task_signature`: aircraft, history, features, flatten, error_avg_s) as the attribute
``fwexp_task``, saved inside its zip; ``policy.yaml`` repeats them under ``trained_with``.
Flying it in an env with other settings is a one-line ``ValueError`` naming the setting,
never a silent reshape. The signature also carries the policy's filters (a low-pass ``lowpass_s``, a rate
command ``rate_per_s``: :mod:`fwexp.envs.lowpass`) when it was trained through one, and the base controller
that it corrects (``residual``: :mod:`fwexp.controllers.residual`); the controller applies them. Which of the two learners trained it is read from its policy's class.
"""
from __future__ import annotations

from dataclasses import dataclass

import pickle
import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fwexp.envs.lowpass import KEY as LOWPASS_KEY, RATE_KEY, ActionLowpass
from fwexp.controllers.residual import KEY as RESIDUAL_KEY, ResidualAction

TASK_ATTR = "fwexp_task"  # the model attribute (saved in its zip) holding task_signature()
TRAINED_TASK_KEYS = ("history", "flatten", "features", "error_avg_s")  # the task settings an observation depends on
ACTORS = ("numpy", "sb3")  # what computes the deterministic action (PolicyController's actor)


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


def _checkpoint_file(checkpoint: str | Path) -> Path:
    """The zip SB3 would load (it appends ``.zip`` when missing); FileNotFoundError naming it otherwise;
    ValueError when it is not a zip or not an SB3 model."""
    path = Path(checkpoint).expanduser()
    for candidate in (path, path.with_name(path.name + ".zip")):
        if candidate.is_file():
            _check_sb3_zip(candidate)
            return candidate
    raise FileNotFoundError(f"PPO checkpoint not found: {path} (nor {path.name}.zip); "
                            f"set controller.checkpoint to a model zip written by stable-baselines3's PPO.save")


def _check_sb3_zip(path: Path) -> None:
    if not zipfile.is_zipfile(path):
        raise ValueError(f"controller.checkpoint: {path} is not a zip file (expected a stable-baselines3 PPO.save zip)")
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    missing = [n for n in ("data", "policy.pth") if n not in names]
    if missing:
        raise ValueError(f"controller.checkpoint: {path} is not a stable-baselines3 model (no {', '.join(missing)} "
                         f"in the zip)")


@dataclass
class PolicySnapshot:
    """A model's policy and task signature without the rest of the algorithm (its envs, its
    buffers): what a worker process needs to fly the policy as it is now. It pickles."""

    policy: Any
    task: Mapping | None

    @classmethod
    def of(cls, model) -> "PolicySnapshot":
        return cls(model.policy, getattr(model, TASK_ATTR, None))


class PolicyController:
    """Deterministic actions of a PPO or SAC model, checked against the env it will fly.

    :param checkpoint: path of the model zip (``PPO.save``, ``SAC.save``), a model in memory, or
        a :class:`PolicySnapshot`.
    :param env: the env (its observation and action spaces and task settings must match the model's).
    :param deterministic: the policy's mean action (True) or a sample.
    :param normalizer: observation normalisation of training: a path of VecNormalize stats
        (``vecnormalize.pkl``), an object with ``normalize_obs(obs)``, or None.
    :param trained_with: task settings to check besides the model's own (``policy.yaml``'s).
    :param actor: ``numpy``: the deterministic actor as a numpy forward pass
        (:class:`fwexp.rl.numpy_actor.NumpyActor`: SB3's actions to float tolerance, no torch call
        per step), its policy loaded from the zip without the rest of PPO; ``sb3``: ``PPO.load``
        and SB3's ``predict``, the reference (and the one that samples when not deterministic).
        A SAC policy's numpy actor is :class:`SquashedMeanActor`; its ``sb3`` is the policy's own
        ``predict`` (loading the whole SAC would allocate its replay buffer).
    """

    def __init__(self, checkpoint: Any, env, deterministic: bool = True, normalizer: Any = None,
                 trained_with: Mapping | None = None, actor: str = "numpy"):
        from stable_baselines3.common.base_class import BaseAlgorithm  # torch is slow to import; only policies need it

        if actor not in ACTORS:
            raise ValueError(f"controller.actor: unknown '{actor}' (allowed: {', '.join(ACTORS)})")
        self.deterministic = bool(deterministic)
        fast = actor == "numpy" and self.deterministic
        self.model = None  # the PPO model, for SB3's predict (or when it came in memory)
        if isinstance(checkpoint, BaseAlgorithm):
            self.checkpoint, self.model = "the model in memory", checkpoint
            self.policy, task = checkpoint.policy, getattr(checkpoint, TASK_ATTR, None)
        elif isinstance(checkpoint, PolicySnapshot):
            self.checkpoint, self.policy, task = "the policy in memory", checkpoint.policy, checkpoint.task
        else:
            self.checkpoint = _checkpoint_file(checkpoint)
            self.policy, task, self.model = _load(self.checkpoint, whole_model=not fast)
        self.action_space = env.action_space
        taus, rates = ((task or {}).get(k) or (trained_with or {}).get(k) for k in (LOWPASS_KEY, RATE_KEY))
        check_task(task or {}, env, str(self.checkpoint))
        check_task(trained_with or {}, env, str(self.checkpoint))
        self._check("observation", self.policy.observation_space.shape, env.observation_space.shape)
        self._check("action", self.policy.action_space.shape, env.action_space.shape)
        self.lowpass = ActionLowpass(taus, env, rates) if taus or rates else None  # after the checks: the layout is the model's
        residual = (task or {}).get(RESIDUAL_KEY) or (trained_with or {}).get(RESIDUAL_KEY)
        self.residual = ResidualAction(residual, env) if residual else None
        self.normalizer = _load_normalizer(normalizer)
        self.actor = None  # None: SB3's predict
        if fast:
            from fwexp.rl.numpy_actor import NumpyActor

            actor_class = SquashedMeanActor if is_sac(self.policy) else NumpyActor
            self.actor = actor_class(self.policy, self.normalizer, self.action_space.low, self.action_space.high)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], env) -> "PolicyController":
        """From ``conf/controller/ppo.yaml`` or a ``policy.yaml`` written by ``fwexp train``."""
        # other keys are ignored: `evaluate controller.file=policy.yaml` merges the file over the
        # default controller (pid), whose keys come along
        if not cfg.get("checkpoint"):
            raise ValueError("controller.checkpoint: missing (path of a PPO or SAC model zip)")
        return cls(cfg["checkpoint"], env, deterministic=cfg.get("deterministic", True),
                   normalizer=cfg.get("vecnormalize"), trained_with=cfg.get("trained_with"),
                   actor=cfg.get("actor", "numpy"))

    def _check(self, space: str, found: tuple, expected: tuple) -> None:
        if tuple(found) != tuple(expected):
            raise ValueError(f"{self.checkpoint}: the model's {space} space has shape {tuple(found)}, "
                             f"the env's is {tuple(expected)} (trained with other task/aircraft settings?)")

    def reset(self) -> None:
        """PPO or SAC with an MLP/CNN policy keeps no state between steps (the env's history
        carries it); a residual policy's base controller does."""
        if self.residual is not None:
            self.residual.reset()

    def act(self, observation: np.ndarray, info: Mapping[str, Any] | None = None) -> np.ndarray:
        action = self.policy_action(observation)
        if self.residual is not None:
            if info is None:
                raise ValueError(f"{self.checkpoint}: a residual policy needs the env's info (its base controller reads it)")
            return self.residual(observation, info, action)
        return action if self.lowpass is None else self.lowpass(observation, action)

    def policy_action(self, observation: np.ndarray) -> np.ndarray:
        """The policy's deterministic action, before its filters (what an exported actor gives)."""
        if self.actor is not None:
            return self.actor(observation[None])[0]  # clipped to the action space within [-1, 1]
        if self.normalizer is not None:
            observation = self.normalizer.normalize_obs(observation)
        predictor = self.policy if self.model is None else self.model  # a SAC zip: its policy alone
        action, _ = predictor.predict(observation, deterministic=self.deterministic)
        return np.clip(np.asarray(action, dtype=np.float32), self.action_space.low, self.action_space.high)


def is_sac(policy) -> bool:
    """Whether an SB3 policy (or its class) is SAC's."""
    from stable_baselines3.sac.policies import SACPolicy

    return issubclass(policy if isinstance(policy, type) else type(policy), SACPolicy)


def _load(path: Path, whole_model: bool) -> tuple:
    """(SB3 policy, task signature or None, PPO model or None) of a PPO or SAC zip; ValueError
    when it does not load. Without ``whole_model`` only the policy is built, without its optimizer:
    building one imports torch's compiler (``torch._dynamo``), which took as long as importing
    torch itself (about 4 s each, measured on the loaded 2-core dev machine) in every worker. A
    SAC zip always loads as its policy alone."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.save_util import load_from_zip_file

    try:
        if whole_model and not _zip_is_sac(path):
            model = PPO.load(str(path), device="cpu")
            return model.policy, getattr(model, TASK_ATTR, None), model
        data, params, _ = load_from_zip_file(path, device="cpu")
        kwargs = {**data.get("policy_kwargs", {}), "use_sde": bool(data.get("use_sde", False)),
                  "optimizer_class": _NoOptimizer}  # PPO passes use_sde to its policy as well
        policy = data["policy_class"](data["observation_space"], data["action_space"], lambda _: 0.0, **kwargs)
        policy.load_state_dict(params["policy"])
        policy.set_training_mode(False)
        return policy, data.get(TASK_ATTR), None
    except Exception as exc:  # a zip of another SB3 algorithm or version: the user's to fix
        raise ValueError(f"controller.checkpoint: {path} does not load as a PPO or SAC model "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None


def _zip_is_sac(path: Path) -> bool:
    """Whether a model zip's policy class is SAC's."""
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(path, device="cpu")
    return is_sac(data["policy_class"])


class SquashedMeanActor:
    """SAC's deterministic action in numpy: tanh of its Gaussian's mean, what SB3's
    ``predict(obs, deterministic=True)`` gives (to float tolerance), clipped to [low, high].

    :param policy: an SB3 ``SACPolicy``; its actor's layers are copied
        (:func:`fwexp.rl.numpy_actor.layers_of`).
    :param normalizer: an object with ``normalize_obs(obs)`` (VecNormalize's), or None.
    :param low, high: the final clip, as :class:`fwexp.rl.numpy_actor.NumpyActor`'s.
    """

    def __init__(self, policy, normalizer=None, low=-1.0, high=1.0):
        from fwexp.rl.numpy_actor import layers_of  # torch: as PolicyController's actors

        actor = policy.actor
        self.layers = [*layers_of(actor.features_extractor), *layers_of(actor.latent_pi), *layers_of(actor.mu), np.tanh]
        self.normalizer = normalizer
        self.low = np.maximum(np.asarray(low, np.float32), np.float32(-1.0))
        self.high = np.minimum(np.asarray(high, np.float32), np.float32(1.0))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = obs if self.normalizer is None else self.normalizer.normalize_obs(obs)
        x = np.asarray(x, dtype=np.float32)
        for layer in self.layers:
            x = layer(x)
        return np.clip(x, self.low, self.high)


class _NoOptimizer:
    """Stands in for the optimizer SB3's policy builds: a flown policy never steps one."""

    def __init__(self, params, **kwargs):
        pass


def _load_normalizer(normalizer: Any):
    """VecNormalize statistics from a path (pickled by ``VecNormalize.save``), or the object as is."""
    if normalizer is None or hasattr(normalizer, "normalize_obs"):
        return normalizer
    path = Path(normalizer).expanduser()
    try:
        with open(path, "rb") as f:
            stats = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError) as exc:
        raise ValueError(f"controller.vecnormalize: cannot read {path} ({exc})") from None
    if not hasattr(stats, "normalize_obs"):
        raise ValueError(f"controller.vecnormalize: {path} does not hold VecNormalize statistics")
    return stats
