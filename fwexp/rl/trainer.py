"""The trainer: the run loop of one training, from its envs and learner to a :class:`TrainResult`.

:class:`Trainer` is what ``train`` runs and what each ``tune target=ppo`` trial runs. Its parts
live by job: the config's checks (:mod:`fwexp.rl.checks`), the learners (:mod:`fwexp.rl.learners`),
the training envs (:mod:`fwexp.rl.training_env`), the budget (:mod:`fwexp.rl.budget`), the
callbacks in their one order (:mod:`fwexp.rl.callbacks`) and HParams (:mod:`fwexp.rl.hparams`).
It writes the run dir only through :class:`fwexp.rundir.RunDir`.
"""
from __future__ import annotations

import functools
import json
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import torch
from omegaconf import DictConfig, OmegaConf
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from fwexp import config
from fwexp.controllers.trained import TASK_ATTR, architecture, task_signature
from fwexp.envs import make_env
from fwexp.eval import outputs
from fwexp.eval.scenarios import named_set
from fwexp.rl import budget
from fwexp.rl import callbacks as cb
from fwexp.rl.learners import build_model, learner_class
from fwexp.rl.training_env import make_venv, policy_filters
from fwexp.rundir import RunDir, policy_content


@dataclass(frozen=True)
class TrainResult:
    """What a training leaves.

    :param model: the learner as trained (its logger open: :func:`fwexp.rl.hparams.log_hparams` closes it).
    :param interrupted: the name of the signal that stopped it, or None: it ran its budget.
    :param checkpoint: the last checkpoint written (an interrupt's, or the final one).
    :param timesteps: the timesteps it was trained to (an interrupt's: the last rollout boundary).
    :param budget_timesteps: ``train.timesteps`` in whole rollouts.
    :param elapsed_s: this launch's learning time; ``samples_per_s`` its speed.
    :param curriculum: the μ/λ and task level in force at ``timesteps``.
    :param evaluation: the last periodic evaluation, ``{"timesteps", "row"}``, or None.
    :param best_checkpoint: the best checkpoint by evaluation, or None.
    :param policy_file: the final ``policy.yaml``; None when interrupted.
    :param evaluate: flies the periodic evaluation now and returns its metrics row (the tuner's value).
    """

    model: Any
    interrupted: str | None
    checkpoint: Path
    timesteps: int
    budget_timesteps: int
    elapsed_s: float
    samples_per_s: float
    curriculum: dict
    evaluation: dict | None
    best_checkpoint: Path | None
    policy_file: Path | None
    evaluate: Callable[[], dict]


def run_labels(cfg, choices: Mapping, scenarios: str) -> dict:
    """What a metrics row and a tracking figure name: aircraft, wind, scenario set, perturbation."""
    wind = outputs.wind_label(cfg.wind, choices)
    return outputs.row_labels(cfg.aircraft.name, wind, scenarios, config.env_kwargs(cfg))


@dataclass(frozen=True)
class _Callbacks:
    """The callbacks of one learn call, and the two the trainer reads after it."""

    all: Any
    evaluator: cb.EvalCallback
    checkpointer: cb.CheckpointCallback


class Trainer:
    """One training in a run dir: envs, model, callbacks; :meth:`learn` runs the budget.

    :param cfg: the checked train config (for a resume: the run's own).
    :param run_dir: where everything is written.
    :param resume: continue from the run dir's newest checkpoint.
    :param listeners: also called with (timesteps, metrics row) of each periodic evaluation (the tuner's pruning).
    :param choices: the run's config group choices (its wind's name, the HParams' options).
    """

    def __init__(self, cfg: DictConfig, run_dir: RunDir, resume: bool = False,
                 listeners: Sequence[Callable[[int, dict], None]] = (), choices: Mapping | None = None):
        self.cfg, self.run_dir, self.resume = cfg, run_dir, resume
        self.listeners = list(listeners)
        self.choices = dict(choices or {})
        self.total = budget.total_timesteps(cfg)
        self.checkpoints = run_dir.checkpoints(cfg.train.checkpoint.keep_last)
        self.curriculum = budget.curriculum(cfg)
        self.stop = cb.StopRequest()

    def learn(self) -> TrainResult:
        """Train to the budget (or to a stop request)."""
        cfg = self.cfg
        torch.set_num_threads(int(cfg.algo.torch_threads))
        start = self.checkpoints.newest() if self.resume else None
        seed = int(cfg.seed) + (self.checkpoints.step(start) if start else 0)
        venv, normalizer = make_venv(cfg, seed)
        logger = None
        try:
            model = self._load(start, venv, normalizer) if start else build_model(cfg, venv)
            signature = self._signature(venv)
            setattr(model, TASK_ATTR, signature)
            logger = configure(str(self.run_dir.tb_dir), ["tensorboard"])
            model.set_logger(logger)
            callbacks = self._callbacks(model, normalizer, signature)
            started_s, start_steps = time.perf_counter(), model.num_timesteps
            with self.stop:
                try:
                    model.learn(self.total - model.num_timesteps, callback=callbacks.all, reset_num_timesteps=False,
                                progress_bar=False)
                except cb.TrainingDiverged as exc:  # nothing was saved with the bad weights
                    raise cb.TrainingDiverged(f"{exc}; the last good checkpoint is {self.checkpoints.newest()}") from None
            elapsed_s = time.perf_counter() - started_s
            return self._finish(model, normalizer, signature, callbacks,
                                (elapsed_s, (model.num_timesteps - start_steps) / max(elapsed_s, 1e-9)))
        except BaseException:
            if logger is not None:
                logger.close()  # no result to close it with
            raise
        finally:
            venv.close()

    def _signature(self, venv) -> dict:
        """The task settings of the training envs (a local env when they live in workers), and
        the policy's filters or its base controller, which the controller flying it applies, and the
        architecture its network is rebuilt from (:mod:`fwexp.controllers.trained`)."""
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

    def _load(self, checkpoint: Path, venv, normalizer):
        if normalizer is not None:
            stats = VecNormalize.load(str(checkpoint / "vecnormalize.pkl"), normalizer.venv)
            normalizer.obs_rms, normalizer.ret_rms = stats.obs_rms, stats.ret_rms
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

    def _callbacks(self, model, normalizer, signature: Mapping) -> _Callbacks:
        cfg = self.cfg
        name, flights = named_set(cfg.train.eval.scenarios, cfg.aircraft.airspeed_mps, cfg.train.eval.episodes)
        curriculum_cb = cb.CurriculumCallback(self.curriculum)

        def tell(row: dict) -> None:  # the evaluator has recorded its timesteps by now
            for listener in self.listeners:
                listener(evaluator.last["timesteps"], row)

        evaluator = cb.EvalCallback(config.env_kwargs(cfg), flights, cfg.train.eval.every_steps,
                                    seed=cfg.train.eval.seed, listeners=[curriculum_cb.observe, tell],
                                    normalizer=normalizer, labels=run_labels(cfg, self.choices, name))
        checkpointer = cb.CheckpointCallback(self.checkpoints, self.curriculum, cfg.train.checkpoint.every_steps,
                                             evaluator, normalizer,
                                             policy_file=functools.partial(policy_content, signature))
        everything = cb.train_callbacks(stop=self.stop, evaluator=evaluator, curriculum=curriculum_cb,
                                        checkpointer=checkpointer,
                                        progress_total=self.total if cfg.train.progress else None,
                                        stats_samples=cb.OFF_POLICY_STATS_SAMPLES if cfg.algo.name == "sac" else 1)
        return _Callbacks(everything, evaluator, checkpointer)

    def _finish(self, model, normalizer, signature: Mapping, callbacks: _Callbacks,
                timing: tuple[float, float]) -> TrainResult:
        """After ``learn`` returned: an interrupt checkpoint, or the final model and policy.yaml."""
        checkpointer = callbacks.checkpointer
        interrupted, policy_file = None, None
        if self.stop.signum is not None:
            interrupted = signal.Signals(self.stop.signum).name
            timesteps = checkpointer.boundary  # the samples after it were never trained on
            path = checkpointer.save(timesteps)
        else:
            timesteps = model.num_timesteps
            path = checkpointer.save(timesteps, checkpointer.evaluation_now())
            policy_file = self.run_dir.save_policy(model, normalizer, signature)
        return TrainResult(model=model, interrupted=interrupted, checkpoint=path, timesteps=timesteps,
                           budget_timesteps=self.total, elapsed_s=timing[0], samples_per_s=timing[1],
                           curriculum=self.curriculum.params(model.num_timesteps),
                           evaluation=callbacks.evaluator.last, best_checkpoint=self.checkpoints.best(),
                           policy_file=policy_file, evaluate=callbacks.evaluator.evaluate)
