"""The periodic evaluation of ``fwexp train``: the current policy flown through a small scenario set.

Its order among the other callbacks is :func:`fwexp.rl.callbacks.train_callbacks`'.
"""
from __future__ import annotations

import functools
import math
import time
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import DISABLED, Image, KVWriter

from fwexp.controllers import build_controller
from fwexp.controllers.policy import PolicySnapshot
from fwexp.envs.channels import CHANNELS
from fwexp.eval import harness, plots, rollout
from fwexp.rl.sharded import ShardedVecEnv


def none_nan(x) -> float:
    """A metric that may be None (nothing to measure) as a float: NaN."""
    return math.nan if x is None else float(x)


class EvalCallback(BaseCallback):
    """Flies the current policy through a small fixed scenario set every ``every_steps``
    (in this process, through :func:`fwexp.eval.rollout.fly_many`) and logs ``eval/*``:
    success per channel and all, RMSE, control variation, early ends, a tracking figure.

    :param env_cfg: the env part of the training config (aircraft, task, wind, reward).
    :param flights: the scenarios (the first of their set: scenario i flies wind seed (seed, i)).
    :param every_steps: evaluation period in timesteps (0: never).
    :param seed: eval seed (wind seed of scenario i from (seed, i)).
    :param listeners: called with each metrics row (the curriculum's ``observe``).
    :param normalizer: the training VecNormalize, or None.
    :param labels: aircraft, wind, scenarios, perturb (:func:`fwexp.eval.outputs.row_labels`), for
        the tracking figure's title.
    """

    def __init__(self, env_cfg: Mapping, flights: Sequence, every_steps: int, seed: int = 0,
                 listeners: Sequence[Callable[[dict], None]] = (), normalizer: Any = None,
                 labels: Mapping | None = None):
        super().__init__()
        self.env_cfg, self.flights = env_cfg, list(flights)
        self.every_steps, self.seed = int(every_steps), int(seed)
        self.listeners, self.normalizer, self.labels = list(listeners), normalizer, dict(labels or {})
        self.next_eval = 0
        self.last: dict | None = None  # {"timesteps", "row"} of the latest evaluation

    def _on_training_start(self) -> None:
        # the first multiple of the period after the start: a resumed run already evaluated at its
        # checkpoint's timesteps (the gated curriculum must not see that evaluation twice)
        period = self.every_steps
        self.next_eval = (self.num_timesteps // period + 1) * period if period else math.inf

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self.next_eval and self.flights:
            self.evaluate()
            while self.next_eval <= self.num_timesteps:
                self.next_eval += self.every_steps

    def _on_step(self) -> bool:
        return True

    def evaluate(self) -> dict:
        controller = {"type": "ppo", "checkpoint": self.model, "vecnormalize": self.normalizer}
        fly_many = rollout.fly_many  # in this process: the model is in memory
        env = self.training_env
        if self.normalizer is None and isinstance(env, ShardedVecEnv) and not env.closed:  # in its idle workers
            controller, fly_many = {"type": "ppo", "checkpoint": PolicySnapshot.of(self.model)}, env.fly_many
        started_s = time.perf_counter()
        results, row = harness.score(self.env_cfg, functools.partial(build_controller, controller), self.flights,
                                     label="ppo", seed=self.seed, feasibility=False, fly_many=fly_many)
        self._log(row, results, time.perf_counter() - started_s)
        self.last = {"timesteps": self.num_timesteps, "row": row}
        for listener in self.listeners:
            listener(row)
        return row

    def _log(self, row: dict, results, seconds: float) -> None:
        """``eval/*`` at the step the evaluation was taken (the checkpoint's), written at once:
        ``logger.record`` would wait for SB3's dump at the end of the next rollout."""
        values = {f"eval/success_{c}": row["success"][c] for c in (*CHANNELS, "all")}
        values.update({f"eval/rmse_{key}": none_nan(value) for key, value in row["rmse"].items()})
        values["eval/control_variation"] = float(np.nanmean([r.summary["control_variation"] for r in results]))  # NaN: flights under 1 s
        values["eval/early_ends"] = sum(row["terminations"].values())
        values["time/eval_s"] = seconds  # what this evaluation cost (the training speed: time/fps)
        values["eval/tracking"] = Image(tracking_image(results[0], self.num_timesteps, self.labels), "HWC")
        write_now(self.logger, values, self.num_timesteps)


def write_now(logger, values: Mapping, step: int) -> None:
    """Write ``values`` to every output of an SB3 logger at ``step``, apart from what it holds for
    its next dump; images go to TensorBoard only."""
    if logger.level == DISABLED:
        return
    excluded = {k: ("stdout", "log", "json", "csv") if isinstance(v, Image) else None for k, v in values.items()}
    for output in logger.output_formats:
        if isinstance(output, KVWriter):
            output.write(dict(values), excluded, step)


IMAGE_DPI = 80  # 800 x 800 px, text ~13 px high (TensorBoard: "Show actual image size")


def tracking_image(result, timesteps: int, labels: Mapping | None = None) -> np.ndarray:
    """An RGB array (H, W, 3) of the evaluate harness's tracking figure of one flight, titled
    with the policy's timesteps and where it flew."""
    series = [("ppo", result)]
    fig = plots.tracking_figure(series, plots.flight_title(series, labels, timesteps=timesteps), fixed=True)
    fig.set_dpi(IMAGE_DPI)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
