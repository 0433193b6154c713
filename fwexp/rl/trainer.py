"""The trainer: training envs, the learner (PPO or SAC), the budget, the callbacks and the run loop.

:class:`Trainer` is what ``train`` runs, what each ``tune target=ppo`` trial runs and what
``bench train`` builds its model with (:func:`make_venv`, :func:`build_model`). It knows the
run dir only through :class:`fwexp.rundir.RunDir`. The learner is ``algo.name``; its keyword
arguments are the block of that name (``algo.ppo``, ``algo.sac``), read through :func:`learner`.
"""
from __future__ import annotations

import functools
import importlib
import json
import signal
import sys
import time
from pathlib import Path
from typing import Callable, Mapping, Sequence

import torch
from torch import nn
from hydra.utils import instantiate
import yaml
from omegaconf import DictConfig, OmegaConf
from stable_baselines3.common.logger import HParam, configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

from fwexp import config
from fwexp.controllers.trained import TASK_ATTR, architecture, task_signature
from fwexp.envs import make_env
from fwexp.envs.channels import CHANNELS
from fwexp.envs.lowpass import KEY as LOWPASS_KEY, RATE_KEY, LowpassWrapper, filters
from fwexp.controllers.residual import KEY as RESIDUAL_KEY, ResidualWrapper, residual_spec
from fwexp.envs.observation import ACTION_PREFIX
from fwexp.eval import outputs
from fwexp.eval.scenarios import named_set
from fwexp.resources import group_file
from fwexp.rl import callbacks as cb
from fwexp.rl.curriculum import build_curriculum
from fwexp.rl.lean_ppo import LeanPPO
from fwexp.rl.policies import channel_log_std, policy_spec, sac_policy_spec, set_channel_log_std
from fwexp.rl.sharded import ShardedVecEnv
from fwexp.rl.vecenv import InfoSharingDummyVecEnv
from fwexp.rundir import RunDir, policy_content, save_normalizer
from fwexp.sim.perturb import Perturbation

# --------------------------------------------------------------------------- checks


def check(cfg: DictConfig) -> None:
    """Every train.* / algo.* / policy.* value must make sense; ValueError naming the key."""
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
    config.check_vec_env(a.vec_env)
    _check_learner(cfg)
    if not 0.0 <= float(a.lr_end_frac) <= 1.0:
        raise ValueError(f"algo.lr_end_frac must be in [0, 1] (got {a.lr_end_frac})")
    caps = _caps(a, channel_names(cfg))
    _hand_samples(cfg)
    policy_filters(cfg)
    if cfg.policy.extractor is not None and cfg.task.flatten:
        raise ValueError(f"task.flatten: policy '{cfg.policy.name}' convolves the (history, features) "
                         f"observation; it needs task.flatten=false")
    for key, group, names in (("train.eval.scenarios", "scenarios", [t.eval.scenarios]),
                              ("train.final_eval.scenarios", "scenarios", [t.final_eval.scenarios]),
                              ("train.final_eval.also", "scenarios", t.final_eval.also),
                              ("train.final_eval.compare", "controller", t.final_eval.compare)):
        for name in names:
            try:
                group_file(group, name)
            except ValueError as exc:
                raise ValueError(f"{key}: {exc}") from None
    try:
        policy_cfg = OmegaConf.to_container(cfg.policy, resolve=True)
        channel_log_std(policy_cfg["log_std_init"], channel_names(cfg))
        policy_spec(policy_cfg)
        _curriculum(cfg)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"policy/reward: {exc}") from None
    if caps and cfg.policy.squash == "sde":
        raise ValueError("algo.caps: CAPS acts on a Gaussian's mean, which policy.squash=sde does not have; "
                         "with sde give algo.caps.temporal=0 algo.caps.spatial=0")


def _check_learner(cfg) -> None:
    """``algo.name`` is a learner whose block is there; SAC's own rules (:func:`sac_policy_spec`)."""
    name = cfg.algo.name
    if name not in LEARNERS:
        raise ValueError(f"algo.name: unknown '{name}' (allowed: {', '.join(LEARNERS)})")
    if cfg.algo.get(name) is None:
        raise ValueError(f"algo.{name}: missing (the keyword arguments of the learner, with _target_)")
    learner_class(cfg.algo)
    if name != "sac":
        return
    freq = cfg.algo.sac.get("train_freq")
    if isinstance(freq, bool) or not isinstance(freq, int) or freq < 1:
        raise ValueError(f"algo.sac.train_freq must be an integer >= 1, env steps between updates (got {freq})")
    if cfg.policy.extractor is not None:
        raise ValueError(f"policy.extractor: algo=sac trains MLP policies only (policy=mlp); "
                         f"policy '{cfg.policy.name}' has a CNN extractor")
    sac_policy_spec(OmegaConf.to_container(cfg.policy, resolve=True))


# --------------------------------------------------------------------------- building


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
        env = LowpassWrapper(env, action_filters.get(LOWPASS_KEY), action_filters.get(RATE_KEY))
    return Monitor(env)


def policy_filters(cfg) -> dict:
    """What stands between the policy and the aircraft, as the trained signature carries it:
    ``policy.lowpass_s`` and ``policy.rate_per_s`` as ``{key: {channel: value}}``
    (:func:`fwexp.envs.lowpass.filters`), or ``policy.residual`` as ``{residual: {...}}``
    (:func:`fwexp.controllers.residual.residual_spec`); checked, the empty ones left out."""
    given = [cfg.policy.get(k) for k in (LOWPASS_KEY, RATE_KEY)]
    spec = filters(*[None if v is None else OmegaConf.to_container(v) for v in given], channel_names(cfg))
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
    ``algo.n_procs`` processes, seeded from ``seed``,
    wrapped in VecNormalize when ``algo.normalize`` asks for it; returns (venv, normalizer)."""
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


def build_model(cfg, venv):
    """A fresh learner from its ``algo`` block (instantiated by Hydra: its ``_target_`` may name a
    subclass) and ``policy``."""
    policy_cfg = OmegaConf.to_container(cfg.policy, resolve=True)
    spec, set_log_std = LEARNERS[cfg.algo.name]
    policy_cls, policy_kwargs, extra = spec(policy_cfg)
    make = instantiate(learner(cfg.algo), _partial_=True)
    model = make(policy=policy_cls, env=venv, policy_kwargs=policy_kwargs, seed=int(cfg.seed), device="cpu",
                 verbose=0, **extra, **_lr_schedule(cfg.algo), **_caps(cfg.algo, channel_names(cfg)),
                 **_hand_samples(cfg))
    set_log_std(model, policy_cfg, channel_names(cfg))
    return model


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


# algo.name -> (policy spec from a conf/policy mapping, the per-channel log-std start)
LEARNERS = {"ppo": (policy_spec, set_channel_log_std), "sac": (sac_policy_spec, set_sac_log_std)}


def _lr_schedule(algo) -> dict:
    """``learning_rate`` falling linearly over the budget to ``lr_end_frac`` of its value (SB3's
    progress runs over the whole budget, resumes included); nothing to add when it is constant."""
    frac = float(algo.lr_end_frac)
    if frac == 1.0:
        return {}
    lr = float(learner(algo).learning_rate)
    return {"learning_rate": LinearSchedule(lr, lr * frac, 1.0)}


def _caps(algo, names: Sequence[str]) -> dict:
    """LeanPPO's CAPS keywords from ``algo.caps``; nothing when both weights are 0, so any learner
    class builds as before."""
    caps = algo.get("caps")
    if caps is None:
        return {}
    for key in ("temporal", "spatial", "sigma"):
        value = caps[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ValueError(f"algo.caps.{key} must be a number >= 0 (got {value})")
    if not (caps.temporal > 0 or caps.spatial > 0):
        return {}
    if algo.name != "ppo" or not issubclass(learner_class(algo), LeanPPO):
        raise ValueError(f"algo.caps: the smoothness terms are LeanPPO's (algo=ppo, algo.ppo._target_="
                         f"fwexp.rl.lean_ppo.LeanPPO; got algo={algo.name}, _target_={learner(algo)._target_})")
    kwargs = {"caps_temporal": float(caps.temporal), "caps_spatial": float(caps.spatial),
              "caps_sigma": float(caps.sigma)}
    if caps.get("channels") is not None:
        kwargs["caps_channels"] = _channel_indices(caps.channels, names)
    if caps.get("weights") is not None:
        kwargs["caps_weights"] = _channel_weights(caps.weights, caps.get("channels") or names)
    return kwargs


def _hand_samples(cfg) -> dict:
    """LeanPPO's ``hand_samples`` when the action-change penalty charges the sample's change."""
    if cfg.reward.smoothness.get("charge", "flown") != "sample":
        return {}
    if cfg.algo.name != "ppo" or not issubclass(learner_class(cfg.algo), LeanPPO):
        raise ValueError(f"reward.smoothness.charge=sample: only LeanPPO hands the env its unclipped samples (algo=ppo, "
                         f"algo.ppo._target_=fwexp.rl.lean_ppo.LeanPPO; got algo={cfg.algo.name}, "
                         f"_target_={learner(cfg.algo)._target_})")
    return {"hand_samples": True}


def _channel_weights(weights, channels: Sequence[str]) -> list[float]:
    """``algo.caps.weights`` ({channel: factor}) as one factor per CAPS channel, 1 if not named."""
    if not isinstance(weights, Mapping):
        raise ValueError(f"algo.caps.weights must be a mapping {{channel: factor}} (got {weights})")
    unknown = [c for c in weights if c not in channels]
    if unknown:
        raise ValueError(f"algo.caps.weights: '{unknown[0]}' is not a CAPS channel "
                         f"(algo.caps.channels: {', '.join(channels)})")
    for c, w in weights.items():
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not w >= 0:
            raise ValueError(f"algo.caps.weights.{c} must be a number >= 0 (got {w})")
    return [float(weights.get(c, 1.0)) for c in channels]


def _channel_indices(wanted, names: Sequence[str]) -> list[int]:
    """``algo.caps.channels`` as indices into the action."""
    wanted = list(wanted)
    unknown = [c for c in wanted if c not in names]
    if unknown or not wanted:
        what = f"'{unknown[0]}' is not a channel of this aircraft" if unknown else "an empty list"
        raise ValueError(f"algo.caps.channels: {what} (channels: {', '.join(names)}; null: all)")
    return [list(names).index(c) for c in wanted]


def channel_names(cfg) -> list[str]:
    """The aircraft's action channels, in the action's order."""
    return [c.name for c in cfg.aircraft.channels]


def rollout_size(cfg) -> int:
    """Samples from one rollout boundary (where callbacks act) to the next: PPO's rollout
    (:func:`fwexp.config.rollout_size`), SAC's ``train_freq`` env steps of every env."""
    if cfg.algo.name == "sac":
        return int(cfg.algo.sac.train_freq) * int(cfg.algo.n_envs)
    return config.rollout_size(cfg)


def whole_rollouts(cfg, timesteps: int) -> int:
    """``timesteps`` rounded up to whole rollouts (:func:`rollout_size`)."""
    size = rollout_size(cfg)
    return -(-int(timesteps) // size) * size


def _curriculum(cfg):
    return build_curriculum(OmegaConf.to_container(cfg.reward, resolve=True), whole_rollouts(cfg, cfg.train.timesteps),
                            OmegaConf.to_container(cfg.train.task_curriculum, resolve=True))


# --------------------------------------------------------------------------- the run


class Trainer:
    """One training in a run dir: envs, model, callbacks; ``learn`` runs the budget.

    :param cfg: the checked train config (for a resume: the run's own).
    :param run_dir: where everything is written.
    :param resume: continue from the run dir's newest checkpoint.
    :param listeners: also called with each periodic evaluation's metrics row (the tuner's pruning).
    :param choices: the run's config group choices (its wind's name, the HParams' options).
    """

    def __init__(self, cfg: DictConfig, run_dir: RunDir, resume: bool = False,
                 listeners: Sequence[Callable[[dict], None]] = (), choices: Mapping | None = None):
        self.cfg, self.run_dir, self.resume = cfg, run_dir, resume
        self.listeners = list(listeners)
        self.choices = dict(choices or {})
        self.total = whole_rollouts(cfg, cfg.train.timesteps)
        self.checkpoints = run_dir.checkpoints(cfg.train.checkpoint.keep_last)
        self.curriculum = _curriculum(cfg)
        self.stop = cb.StopRequest()
        self.normalizer = None
        self.model = None
        self.evaluator: cb.EvalCallback | None = None
        self.checkpointer: cb.CheckpointCallback | None = None
        self.elapsed_s = 0.0
        self.samples_per_s = 0.0

    def learn(self) -> dict:
        """Train to the budget (or to a stop request); returns {interrupted, checkpoint, timesteps}."""
        cfg = self.cfg
        torch.set_num_threads(int(cfg.algo.torch_threads))
        start = self.checkpoints.newest() if self.resume else None
        seed = int(cfg.seed) + (self.checkpoints.step(start) if start else 0)
        venv, self.normalizer = make_venv(cfg, seed)
        try:
            self.model = self._load(start, venv) if start else build_model(cfg, venv)
            setattr(self.model, TASK_ATTR, self._signature(venv))
            self.model.set_logger(configure(str(self.run_dir.tb_dir), ["tensorboard"]))
            callbacks = self._callbacks()
            started_s, start_steps = time.perf_counter(), self.model.num_timesteps
            with self.stop:
                try:
                    self.model.learn(self.total - self.model.num_timesteps, callback=callbacks,
                                     reset_num_timesteps=False, progress_bar=False)
                except cb.TrainingDiverged as exc:  # nothing was saved with the bad weights
                    raise cb.TrainingDiverged(f"{exc}; the last good checkpoint is {self.checkpoints.newest()}") from None
            self.elapsed_s = time.perf_counter() - started_s
            self.samples_per_s = (self.model.num_timesteps - start_steps) / max(self.elapsed_s, 1e-9)
            return self._finish()
        finally:
            venv.close()

    def evaluate(self) -> dict:
        """The periodic evaluation, flown now (the tuner's final value)."""
        return self.evaluator.evaluate()

    def _signature(self, venv) -> dict:
        """The task settings of the training envs (a local env when they live in workers), and
        the policy's filters or its base controller, which the controller flying it applies."""
        extra = {**policy_filters(self.cfg),
                 **architecture(OmegaConf.to_container(self.cfg.policy, resolve=True), self.cfg.algo.name)}
        base = venv.unwrapped
        if hasattr(base, "envs"):
            return {**task_signature(base.envs[0]), **extra}
        env = make_env(OmegaConf.create(config.env_kwargs(self.cfg)))
        try:
            return {**task_signature(env), **extra}
        finally:
            env.close()

    def _load(self, checkpoint: Path, venv):
        if self.normalizer is not None:
            stats = VecNormalize.load(str(checkpoint / "vecnormalize.pkl"), self.normalizer.venv)
            self.normalizer.obs_rms, self.normalizer.ret_rms = stats.obs_rms, stats.ret_rms
        algo_class = learner_class(self.cfg.algo)  # the class trained: LeanPPO resumes as LeanPPO
        model = algo_class.load(str(checkpoint / "model.zip"), env=venv, device="cpu")
        if hasattr(model, "replay_buffer"):  # SAC: the transitions it learns from are part of its state
            self._load_replay(model, checkpoint / cb.REPLAY_FILE)
        model.set_random_seed(int(self.cfg.seed) + model.num_timesteps)  # a resume replays the same way
        self.curriculum.load_state_dict(json.loads((checkpoint / "curriculum.json").read_text()))
        print(f"resuming {self.run_dir.path} from {checkpoint.name} ({model.num_timesteps} of {self.total} timesteps)",
              file=sys.stderr)
        return model

    @staticmethod
    def _load_replay(model, path: Path) -> None:
        if path.is_file():
            model.load_replay_buffer(str(path))
        else:  # only a crash between writing the checkpoint and moving its buffer in leaves none
            print(f"resume: {path.parent.name} holds no {path.name}; SAC starts from an empty replay buffer "
                  f"(the resume is not exact)", file=sys.stderr)

    def _callbacks(self):
        cfg = self.cfg
        name, flights = named_set(cfg.train.eval.scenarios, cfg.aircraft.airspeed_mps, cfg.train.eval.episodes)
        curriculum_cb = cb.CurriculumCallback(self.curriculum)
        self.evaluator = cb.EvalCallback(config.env_kwargs(cfg), flights, cfg.train.eval.every_steps,
                                         seed=cfg.train.eval.seed, listeners=[curriculum_cb.observe, *self.listeners],
                                         normalizer=self.normalizer, labels=self.labels(name))
        self.checkpointer = cb.CheckpointCallback(
            self.checkpoints, self.curriculum, cfg.train.checkpoint.every_steps, self.evaluator, self.normalizer,
            policy_file=functools.partial(policy_content, getattr(self.model, TASK_ATTR)))
        return cb.train_callbacks(stop=self.stop, evaluator=self.evaluator, curriculum=curriculum_cb,
                                  checkpointer=self.checkpointer,
                                  progress_total=self.total if cfg.train.progress else None,
                                  stats_samples=cb.OFF_POLICY_STATS_SAMPLES if cfg.algo.name == "sac" else 1)

    def labels(self, scenarios: str) -> dict:
        """What a metrics row and a tracking figure name: aircraft, wind, scenario set, perturbation."""
        wind = outputs.wind_label(self.cfg.wind, self.choices)
        return outputs.row_labels(self.cfg.aircraft.name, wind, scenarios, config.env_kwargs(self.cfg))

    def _finish(self) -> dict:
        """After ``learn`` returned: an interrupt checkpoint, or the final model and policy.yaml."""
        if self.stop.signum is not None:
            path = self.checkpointer.save(self.checkpointer.boundary)  # the samples after it were never trained on
            return {"interrupted": signal.Signals(self.stop.signum).name, "checkpoint": str(path),
                    "timesteps": self.checkpointer.boundary}
        model, rd = self.model, self.run_dir
        path = self.checkpointer.save(model.num_timesteps, self.checkpointer.evaluation_now())
        tmp = rd.path / "model.tmp.zip"
        model.save(tmp)
        tmp.replace(rd.model_file)  # atomic
        normalizer_path = None
        if self.normalizer is not None:
            normalizer_path = save_normalizer(self.normalizer, rd.path)
        content = policy_content(getattr(model, TASK_ATTR), rd.model_file, normalizer_path)
        rd.policy_file.write_text(
            f"# Written by python -m fwexp train; fly it with\n"
            f"#   python -m fwexp evaluate controller.file={rd.policy_file}\n"
            + yaml.safe_dump(content, sort_keys=False))
        return {"interrupted": None, "checkpoint": str(path), "timesteps": model.num_timesteps}

    def log_hparams(self, final: Mapping[str, Sequence[dict]]) -> None:
        """The run's hyperparameters in TensorBoard's HParams tab, with the final metrics.

        :param final: metrics rows by prefix (``final``, ``final/<set>``).
        """
        metrics = {}
        for prefix, set_rows in final.items():
            for row in set_rows:
                for c in (*CHANNELS, "all"):
                    metrics[f"{prefix}/{row['controller']}/success_{c}"] = row["success"][c]
        logger = self.model.logger
        for key, value in metrics.items():
            logger.record(key, value)
        logger.record("hparams", HParam(hparams(self.cfg, self.choices), metrics), exclude=("stdout", "log", "json", "csv"))
        logger.dump(self.model.num_timesteps)
        logger.close()


# --------------------------------------------------------------------------- hyperparameters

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
