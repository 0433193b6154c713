"""SB3 callbacks of ``fwexp train``: curriculum, TensorBoard extras, evaluation, checkpoints.

Everything that changes or records the learner happens at rollout boundaries
(``_on_rollout_start``: after an update, before collecting): the weights then match the
timestep count, so a checkpoint, an evaluation and the μ/λ in force all describe the same
policy, and an interrupted rollout (whose samples were never trained on) is simply redone.
They depend on their order within a boundary, which :func:`train_callbacks` fixes: the guard
first (nothing runs on diverged weights), then the evaluation (its row reaches the curriculum
through the evaluator's listeners, and the checkpoint reads it as ``evaluator.last``), the
curriculum (the μ/λ of the next rollout), the checkpoint, the statistics and the progress bar.
"""
from __future__ import annotations

import math
import os
import signal
import sys
from pathlib import Path
from typing import Mapping, Sequence

import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from tqdm import tqdm

from fwexp.envs.channels import CHANNELS, KEYS
from fwexp.envs.rewards import COMPONENTS
from fwexp.errors import RunFailed
from fwexp.rl.eval_callback import EvalCallback, none_nan
from fwexp.rundir import Checkpoints


REPLAY_FILE = "replay_buffer.pkl"  # an off-policy learner's replay buffer, in each checkpoint beside model.zip
OFF_POLICY_STATS_SAMPLES = 8192  # an off-policy rollout is a few samples: statistics over this many (PPO's rollout)
LOSS_KEYS = ("train/loss", "train/critic_loss", "train/actor_loss")  # PPO's loss; SAC's two


class TrainingDiverged(RunFailed):
    """The policy's parameters or loss became non-finite."""


# --------------------------------------------------------------------------- stop and divergence


class StopRequest:
    """SIGINT/SIGTERM set a flag the guard callback reads; a second signal stops at once.

    :param signals: the signals to catch.
    """

    def __init__(self, signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)):
        self.signum: int | None = None
        self._signals, self._previous = tuple(signals), {}

    def __enter__(self) -> "StopRequest":
        for s in self._signals:
            self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    def _handle(self, signum, frame) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt  # second Ctrl-C: the user will not wait for the checkpoint
        self.signum = signum
        print(f"\n{signal.Signals(signum).name}: stopping at the next step and saving a checkpoint "
              f"(again to stop at once)", file=sys.stderr)


class GuardCallback(BaseCallback):
    """Stops learning on a :class:`StopRequest`; raises :class:`TrainingDiverged` when an update
    left non-finite parameters or loss (before anything is evaluated or saved with them)."""

    def __init__(self, stop: StopRequest):
        super().__init__()
        self.stop = stop

    def _on_step(self) -> bool:
        return self.stop.signum is None

    def _on_rollout_start(self) -> None:
        losses = {key: self.model.logger.name_to_value.get(key, 0.0) for key in LOSS_KEYS}
        bad = [f"{key[6:].replace('_', ' ')} ({v})" for key, v in losses.items() if not math.isfinite(v)]
        finite = all(bool(torch.isfinite(p).all()) for p in self.model.policy.parameters())
        if not (finite and not bad):
            what = "policy parameters" if not finite else bad[0]
            raise TrainingDiverged(f"training diverged at {self.num_timesteps} timesteps: non-finite {what}")


# --------------------------------------------------------------------------- curriculum


class CurriculumCallback(BaseCallback):
    """Pushes the curriculum's μ/λ into every sub-env (``env_method("set_reward_params")``,
    DummyVecEnv and SubprocVecEnv alike) at each rollout start and logs ``curriculum/*``.

    :param curriculum: a :class:`fwexp.rl.curriculum.Curriculum`.
    """

    def __init__(self, curriculum):
        super().__init__()
        self.curriculum = curriculum
        self.pushed: dict | None = None

    def _on_training_start(self) -> None:
        self.pushed = None  # a (resumed) learn call starts with fresh envs: push again

    def _on_rollout_start(self) -> None:
        params = self.curriculum.params(self.num_timesteps)
        if params != self.pushed:
            self.training_env.env_method("set_reward_params", mu=params["mu"], lam=params["lam"])
            if (self.pushed or {}).get("task_level") != params["task_level"]:
                self.training_env.env_method("set_task_level", params["task_level"])
            self.pushed = params
        self.logger.record("curriculum/task_level", params["task_level"])
        for kind in ("mu", "lam"):
            for c in CHANNELS:
                self.logger.record(f"curriculum/{kind}_{c}", params[kind][c])

    def _on_step(self) -> bool:
        return True

    def observe(self, row: Mapping) -> None:
        """Feed an evaluation's metrics row (gated μ, λ rule)."""
        self.curriculum.observe({c: none_nan(row["rmse"][KEYS[c]]) for c in CHANNELS},
                                none_nan(row["success"]["all"]))


# --------------------------------------------------------------------------- rollout statistics


class RolloutStatsCallback(BaseCallback):
    """Logs, per rollout, the mean of each reward component (``reward/*``: the env's
    ``reward_components`` and ``reward/alive``), the mean absolute tracking error per channel
    (``tracking/abs_err_*``) and how episodes ended (``termination/<reason>`` counts,
    ``termination/episodes``), from the envs' ``infos``.

    :param min_samples: log over whole rollouts of at least this many samples (1: each rollout,
        PPO's; SAC's rollout is ``train_freq`` env steps, too few to mean anything alone).
    """

    def __init__(self, min_samples: int = 1):
        super().__init__()
        self.min_samples = int(min_samples)
        self.reasons: set[str] = {"time_limit"}  # every reason seen so far is logged each rollout
        self.alive: list[float] = []  # each sub-env's reward.alive
        self._steps, self._ends, self._reward, self._error = 0, {}, {}, {}  # this rollout's sums: _on_rollout_start

    def _on_training_start(self) -> None:
        # the bonus is the env's (set_reward_params with no argument reads its reward back); it is
        # not among the env's reward_components, which are each <= 0
        self.alive = [float(p.get("alive", 0.0)) for p in self.training_env.env_method("set_reward_params")]

    def _on_rollout_start(self) -> None:
        if self._reward and self._steps < self.min_samples:
            return  # the window goes on
        self._steps, self._ends = 0, {}
        self._reward = dict.fromkeys((*COMPONENTS, "alive"), 0.0)
        self._error = dict.fromkeys(KEYS.values(), 0.0)

    def _on_step(self) -> bool:
        for info, done, alive in zip(self.locals["infos"], self.locals["dones"], self.alive):
            for k, v in info["reward_components"].items():
                self._reward[k] += v
            if info.get("termination") is None:  # the step that ends the flight earns no bonus (the env's rule)
                self._reward["alive"] += alive
            for k, v in info["errors"].items():
                self._error[k] += abs(v)
            if done:
                reason = info.get("termination") or ("time_limit" if info.get("TimeLimit.truncated") else "other")
                self._ends[reason] = self._ends.get(reason, 0) + 1
        self._steps += len(self.locals["infos"])
        return True

    def _on_rollout_end(self) -> None:
        if self._steps < self.min_samples:
            return
        n = max(self._steps, 1)
        for k, v in self._reward.items():
            self.logger.record(f"reward/{k}", v / n)
        for k, v in self._error.items():
            self.logger.record(f"tracking/abs_err_{k}", v / n)
        self.reasons |= set(self._ends)
        for reason in sorted(self.reasons):
            self.logger.record(f"termination/{reason}", self._ends.get(reason, 0))
        self.logger.record("termination/episodes", sum(self._ends.values()))


# --------------------------------------------------------------------------- checkpoints


def rank(evaluation: Mapping | None) -> tuple[float, float]:
    """How good a periodic evaluation is, for picking the best checkpoint: all-channel success
    first, then the lower attitude RMSE (roll plus pitch, deg), which tells apart a residual
    policy's evaluations: they are at 100 % from the first."""
    if not evaluation:
        return -math.inf, -math.inf
    attitude = [evaluation.get(f"rmse_{k}") for k in ("roll_deg", "pitch_deg")]
    error = sum(attitude) if all(v is not None and math.isfinite(v) for v in attitude) else math.inf
    return float(evaluation["success_all"]), -error


class CheckpointCallback(BaseCallback):
    """Saves a checkpoint every ``every_steps`` timesteps, and whenever an evaluation beats the
    best so far (:func:`rank`); remembers the last rollout boundary for the interrupt checkpoint.

    :param checkpoints: the run's :class:`Checkpoints`.
    :param curriculum: saved with each checkpoint.
    :param every_steps: period in timesteps (0: only best and final).
    :param evaluator: the :class:`EvalCallback` whose results pick the best, or None.
    :param normalizer: VecNormalize to save, or None.
    :param policy_file: see :meth:`Checkpoints.save`.
    """

    def __init__(self, checkpoints: Checkpoints, curriculum, every_steps: int, evaluator: EvalCallback | None = None,
                 normalizer=None, policy_file=None):
        super().__init__()
        self.checkpoints, self.curriculum, self.every_steps = checkpoints, curriculum, int(every_steps)
        self.evaluator, self.normalizer, self.policy_file = evaluator, normalizer, policy_file
        self.boundary = 0
        self.next_save = math.inf

    def _on_training_start(self) -> None:
        # at the first boundary at or after each multiple of the period, as the evaluation, so
        # that equal periods put the evaluation into the checkpoint
        self.boundary = self.num_timesteps
        period = self.every_steps
        self.next_save = (self.num_timesteps // period + 1) * period if period else math.inf

    def _on_rollout_start(self) -> None:
        self.boundary = self.num_timesteps
        evaluation = self.evaluation_now()
        improved = evaluation is not None and rank(evaluation) > rank(self.checkpoints.best_evaluation())
        due = self.num_timesteps >= self.next_save
        while self.next_save <= self.num_timesteps:
            self.next_save += self.every_steps
        if improved or due:
            path = self.save(self.num_timesteps, evaluation)
            if improved:
                self.checkpoints.mark_best(path)

    def _on_step(self) -> bool:
        return True

    def evaluation_now(self) -> dict | None:
        last = self.evaluator.last if self.evaluator is not None else None
        if last is None or last["timesteps"] != self.num_timesteps:
            return None
        row = last["row"]
        return {"success_all": row["success"]["all"], **{f"success_{c}": row["success"][c] for c in CHANNELS},
                **{f"rmse_{k}": v for k, v in row["rmse"].items()}}

    def save(self, timesteps: int, evaluation: Mapping | None = None) -> Path:
        """A checkpoint; an off-policy learner's replay buffer goes in beside its model (written
        first, moved in once the checkpoint is complete: a resume continues from the same data)."""
        replay = None
        if getattr(self.model, "replay_buffer", None) is not None:
            self.checkpoints.root.mkdir(parents=True, exist_ok=True)
            replay = self.checkpoints.root / f".replay.tmp{os.getpid()}.pkl"
            self.model.save_replay_buffer(replay)
        path = self.checkpoints.save(self.model, self.curriculum, timesteps, self.normalizer, evaluation,
                                     self.policy_file)
        if replay is not None:
            os.replace(replay, path / REPLAY_FILE)
        return path


# --------------------------------------------------------------------------- progress


class ProgressCallback(BaseCallback):
    """A tqdm bar over the whole budget (a resumed run starts where it stopped).

    SB3's own ``progress_bar=True`` needs ``rich`` and counts only the current ``learn`` call.

    :param total_timesteps: the run's budget.
    """

    def __init__(self, total_timesteps: int):
        super().__init__()
        self.total = int(total_timesteps)
        self.bar = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, initial=self.num_timesteps, unit="step", unit_scale=True,
                        desc="train", file=sys.stderr, dynamic_ncols=True)

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def train_callbacks(*, stop: StopRequest, evaluator: EvalCallback, curriculum: CurriculumCallback,
                    checkpointer: CheckpointCallback, progress_total: int | None = None,
                    stats_samples: int = 1) -> CallbackList:
    """The callbacks of a training in the one order they work in (the module docstring says why).

    :param progress_total: the budget, for a progress bar; None: no bar.
    :param stats_samples: the rollout statistics' least window (:class:`RolloutStatsCallback`).
    """
    items = [GuardCallback(stop), evaluator, curriculum, checkpointer, RolloutStatsCallback(stats_samples)]
    if progress_total is not None:
        items.append(ProgressCallback(progress_total))
    return CallbackList(items)
