"""A trained stable-baselines3 PPO or SAC model flown as a controller, in memory or from a zip.

A model trained by ``fwexp train`` carries the task settings it was trained with
(:func:`task_signature`: aircraft, history, features, flatten, error_avg_s) as the attribute
``fwexp_task``, saved inside its zip; ``policy.yaml`` repeats them under ``trained_with``.
Flying it in an env with other settings is a one-line ``ValueError`` naming the setting,
never a silent reshape. The signature also carries the policy's filters (a low-pass ``lowpass_s``, a rate
command ``rate_per_s``, a slew limit ``slew_per_s``: :mod:`fwexp.envs.lowpass`) when it was trained through one, and the base controller
that it corrects (``residual``: :mod:`fwexp.controllers.residual`); the controller applies them. It also
carries the architecture (``learner``, ``policy``: :func:`fwexp.controllers.trained.architecture`), from
which the network of a zip is rebuilt without unpickling anything.
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fwexp.envs.lowpass import KEY as LOWPASS_KEY, RATE_KEY, SLEW_KEY, ActionLowpass
from fwexp.controllers.residual import KEY as RESIDUAL_KEY, ResidualAction
from fwexp.errors import one_line
from fwexp.controllers.trained import TASK_ATTR, check_task, load_policy, read_normalizer

ONNX_SUFFIX = ".onnx"  # a checkpoint of this suffix is an exported actor (fwexp export), flown by ONNX Runtime
ACTORS = ("numpy", "sb3")  # what computes the deterministic action (PolicyController's actor)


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
    """Deterministic actions of a PPO or SAC policy, checked against the env it will fly.

    :param checkpoint: path of a model zip written by ``fwexp train`` (``PPO.save``, ``SAC.save``),
        of an exported ``policy.onnx`` (``fwexp export``), a model in memory, or a
        :class:`PolicySnapshot`. A zip is read as data (:mod:`fwexp.controllers.trained`): its
        network is rebuilt from the trained signature, and nothing in it is unpickled.
    :param env: the env (its observation and action spaces and task settings must match the model's).
    :param deterministic: the policy's mean action (True) or a sample.
    :param normalizer: observation normalisation of training: a path of ``vecnormalize.json``, an
        object with ``normalize_obs(obs)``, or None.
    :param trained_with: task settings to check besides the model's own (``policy.yaml``'s); its
        architecture builds the network of a zip whose own signature lacks one.
    :param actor: ``numpy``: the deterministic actor as a numpy forward pass
        (:class:`fwexp.nets.numpy_actor.NumpyActor`: SB3's actions to float tolerance, no torch call
        per step); ``sb3``: the policy's own ``predict``, the reference (and the one that samples
        when not deterministic). A SAC policy's numpy actor is :class:`SquashedMeanActor`.
    :param trust_pickle: let SB3's loader unpickle a zip (or a ``vecnormalize.pkl``) that does not
        describe its network as data: a run trained before fwexp wrote it. A crafted file runs code.
    """

    def __init__(self, checkpoint: Any, env, deterministic: bool = True, normalizer: Any = None,
                 trained_with: Mapping | None = None, actor: str = "numpy", trust_pickle: bool = False):
        from stable_baselines3.common.base_class import BaseAlgorithm  # torch is slow to import; only policies need it

        if actor not in ACTORS:
            raise ValueError(f"controller.actor: unknown '{actor}' (allowed: {', '.join(ACTORS)})")
        self.deterministic = bool(deterministic)
        self.model = None  # the algorithm, when it came in memory (its predict is the reference)
        self.actor = None  # None: SB3's predict
        if isinstance(checkpoint, BaseAlgorithm):
            self.checkpoint, self.model = "the model in memory", checkpoint
            self.policy, task = checkpoint.policy, getattr(checkpoint, TASK_ATTR, None)
        elif isinstance(checkpoint, PolicySnapshot):
            self.checkpoint, self.policy, task = "the policy in memory", checkpoint.policy, checkpoint.task
        elif str(checkpoint).endswith(ONNX_SUFFIX):
            self.checkpoint, self.policy, task = Path(checkpoint).expanduser(), None, None
            self.actor = self._onnx_actor(normalizer)
        else:
            self.checkpoint = _checkpoint_file(checkpoint)
            self.policy, task = load_policy(self.checkpoint, env, trained_with, trust_pickle)
        self.action_space = env.action_space
        taus, rates, slews = ((task or {}).get(k) or (trained_with or {}).get(k) for k in (LOWPASS_KEY, RATE_KEY, SLEW_KEY))
        check_task(task or {}, env, str(self.checkpoint))
        check_task(trained_with or {}, env, str(self.checkpoint))
        spaces = self.actor.spaces if self.policy is None else (self.policy.observation_space.shape,
                                                                 self.policy.action_space.shape)
        self._check("observation", spaces[0], env.observation_space.shape)
        self._check("action", spaces[1], env.action_space.shape)
        self.lowpass = ActionLowpass(taus, env, rates, slews) if taus or rates or slews else None  # after the checks: the layout is the model's
        residual = (task or {}).get(RESIDUAL_KEY) or (trained_with or {}).get(RESIDUAL_KEY)
        self.residual = ResidualAction(residual, env) if residual else None
        if self.policy is None:
            return
        self.normalizer = _normalizer(normalizer, trust_pickle)
        if actor == "numpy" and self.deterministic:
            from fwexp.nets.numpy_actor import NumpyActor

            actor_class = SquashedMeanActor if is_sac(self.policy) else NumpyActor
            self.actor = actor_class(self.policy, self.normalizer, self.action_space.low, self.action_space.high)

    def _onnx_actor(self, normalizer) -> "OnnxActor":
        if not self.deterministic:
            raise ValueError(f"controller.deterministic: {self.checkpoint} is an exported deterministic actor; "
                             f"it cannot sample (set controller.deterministic=true)")
        if normalizer is not None:
            raise ValueError(f"controller.vecnormalize: {self.checkpoint} has the normalisation folded in; "
                             f"give none")
        self.normalizer = None
        return OnnxActor(self.checkpoint)

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], env) -> "PolicyController":
        """From ``conf/controller/ppo.yaml`` or a ``policy.yaml`` written by ``fwexp train`` or ``export``."""
        # other keys are ignored: `evaluate controller.file=policy.yaml` merges the file over the
        # default controller (pid), whose keys come along
        if not cfg.get("checkpoint"):
            raise ValueError("controller.checkpoint: missing (path of a PPO or SAC model zip, or a policy.onnx)")
        return cls(cfg["checkpoint"], env, deterministic=cfg.get("deterministic", True),
                   normalizer=cfg.get("vecnormalize"), trained_with=cfg.get("trained_with"),
                   actor=cfg.get("actor", "numpy"), trust_pickle=bool(cfg.get("trust_pickle", False)))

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
        predictor = self.policy if self.model is None else self.model
        action, _ = predictor.predict(observation, deterministic=self.deterministic)
        return np.clip(np.asarray(action, dtype=np.float32), self.action_space.low, self.action_space.high)


class OnnxActor:
    """An exported ``policy.onnx`` (``fwexp export``) run by ONNX Runtime on one thread, as a flight
    computer would: observation batch -> action batch in [-1, 1], normalisation folded in."""

    def __init__(self, path: Path):
        try:
            import onnxruntime as ort  # late: optional (pip install onnxruntime)
        except ImportError:
            raise ValueError(f"controller.checkpoint: {path} is ONNX, which needs onnxruntime "
                             f"(pip install onnxruntime)") from None
        if not path.is_file():
            raise FileNotFoundError(f"controller.checkpoint: no such ONNX file {path}")
        options = ort.SessionOptions()
        options.intra_op_num_threads, options.inter_op_num_threads = 1, 1
        try:
            self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime's own error types
            raise ValueError(f"controller.checkpoint: {path} is not an ONNX model ({one_line(exc)})") from None
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if [i.name for i in inputs] != ["obs"] or [o.name for o in outputs] != ["action"]:
            raise ValueError(f"controller.checkpoint: {path} is not an fwexp export (input obs, output action)")
        self.spaces = (tuple(inputs[0].shape[1:]), tuple(outputs[0].shape[1:]))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run(None, {"obs": np.asarray(obs, dtype=np.float32)})[0]


def is_sac(policy) -> bool:
    """Whether an SB3 policy (or its class) is SAC's."""
    from stable_baselines3.sac.policies import SACPolicy

    return issubclass(policy if isinstance(policy, type) else type(policy), SACPolicy)


class SquashedMeanActor:
    """SAC's deterministic action in numpy: tanh of its Gaussian's mean, what SB3's
    ``predict(obs, deterministic=True)`` gives (to float tolerance), clipped to [low, high].

    :param policy: an SB3 ``SACPolicy``; its actor's layers are copied
        (:func:`fwexp.nets.numpy_actor.layers_of`).
    :param normalizer: an object with ``normalize_obs(obs)`` (VecNormalize's), or None.
    :param low, high: the final clip, as :class:`fwexp.nets.numpy_actor.NumpyActor`'s.
    """

    def __init__(self, policy, normalizer=None, low=-1.0, high=1.0):
        from fwexp.nets.numpy_actor import layers_of  # torch: as PolicyController's actors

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


def _normalizer(normalizer: Any, trust_pickle: bool):
    """VecNormalize statistics from a path (``vecnormalize.json``; a pickle only when trusted), or
    the object as is."""
    if normalizer is None or hasattr(normalizer, "normalize_obs"):
        return normalizer
    return read_normalizer(normalizer, trust_pickle)
