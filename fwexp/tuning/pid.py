"""``tune target=pid``: each trial flies the tuning set with its gains and is scored by :func:`cost`.

The search space (``sweeps/pid.yaml``) names dotted keys of the controller config; the PID keys
are float ranges and choices, so the Optuna parameter is the key itself.
"""
from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml
from omegaconf import OmegaConf

from fwexp.controllers import build_controller
from fwexp.envs.channels import BAND, CHANNELS
from fwexp.eval import harness
from fwexp.eval.rows import ChannelRow
from fwexp.tuning import TuneError
from fwexp.tuning import space as sp
from fwexp.tuning.study import worker_label

suggest = sp.suggest


def load_space(path: str | Path) -> dict:
    """``{dotted key: distribution spec}`` from a sweeps file; one line naming the fault otherwise."""
    return sp.load_sweep(path)["params"]


def check_keys(space: Mapping, controller_cfg: Mapping) -> None:
    """Every searched key must already exist in the controller config (no silent typos)."""
    cfg = OmegaConf.create(dict(controller_cfg))
    for key in space:
        if not sp.has_key(cfg, key):
            raise TuneError(f"tune.space: '{key}' is not a key of the controller config")


def with_params(controller_cfg: Mapping, params: Mapping[str, Any]) -> dict:
    cfg = OmegaConf.create(dict(controller_cfg))
    for key, value in params.items():
        OmegaConf.update(cfg, key, value, merge=False)
    return OmegaConf.to_container(cfg, resolve=True)


def current_params(controller_cfg: Mapping, space: Mapping) -> dict:
    """The starting gains as a trial, so the study never does worse than the hand-set ones."""
    cfg = OmegaConf.create(dict(controller_cfg))
    return {key: OmegaConf.select(cfg, key) for key in space}


def cost(summaries: Sequence[Mapping], weights: Mapping[str, float]) -> float:
    """Weighted tracking cost of a set of flights; lower is better.

    RMSE is taken relative to each channel's success band, so the channels weigh alike at
    weight 1; failures (an early end or a channel never held in its band) add ``failure``.
    """
    n = len(summaries)
    total = 0.0
    for c in CHANNELS:
        rmse = [s[ChannelRow.key("rmse", c)] for s in summaries]
        total += weights[c] * sum(r / BAND[c] if math.isfinite(r) else 10.0 for r in rmse) / n
    # undefined (NaN) for a flight under 1 s: an early end, which `failure` already costs
    variation = [s["control_variation"] for s in summaries]
    total += weights["control_variation"] * sum(v for v in variation if math.isfinite(v)) / n
    total += weights["failure"] * sum(not s["success_all"] for s in summaries) / n
    return total


def check_weights(weights) -> None:
    missing = [k for k in (*CHANNELS, "control_variation", "failure") if k not in weights]
    if missing:
        raise TuneError(f"tune.weights lacks {missing}")
    negative = [k for k, w in weights.items() if w < 0]
    if negative:
        raise TuneError(f"tune.weights.{negative[0]} must be >= 0 (got {weights[negative[0]]})")


def check_start(space: Mapping, controller_cfg: Mapping, env) -> None:
    """The searched keys exist, the starting gains lie in the space and build a controller."""
    check_keys(space, controller_cfg)
    sp.check_contains(space, current_params(controller_cfg, space))
    build_controller(dict(controller_cfg), env)


class Objective:
    """The PID objective of a study: ``objective(trial) -> cost`` of the trial's gains on ``flights``.

    :param space: the search space.
    :param base: the starting controller config.
    :param env_kwargs: the env's keyword arguments.
    :param weights: :func:`cost`'s weights.
    """

    def __init__(self, space: Mapping, base: Mapping, env_kwargs: Mapping, flights: Sequence, weights: Mapping,
                 workers: int, seed: int):
        self.space, self.base, self.env_kwargs = dict(space), dict(base), dict(env_kwargs)
        self.flights, self.weights, self.workers, self.seed = list(flights), dict(weights), int(workers), int(seed)

    def __call__(self, trial) -> float:
        params = {key: suggest(trial, key, spec) for key, spec in self.space.items()}
        trial.set_user_attr("worker", worker_label())  # after sampling: a retry copies whole params
        make = functools.partial(build_controller, with_params(self.base, params))
        results, row = harness.score(self.env_kwargs, make, self.flights, workers=self.workers, seed=self.seed,
                                     feasibility=False)
        summaries = [r.summary for r in results]
        trial.set_user_attr("success_all", sum(s["success_all"] for s in summaries) / len(summaries))
        trial.set_user_attr("settle_s", _mean_settle(row))
        return cost(summaries, self.weights)


def _mean_settle(row: Mapping) -> float | None:
    values = [v for v in row["settling_time_s"].values() if v is not None]
    return sum(values) / len(values) if values else None


def write_best(base: Mapping, path: Path, scenarios: str, wind: str, best) -> Path:
    """``best_pid.yaml``: the starting controller config with the best trial's gains."""
    path.write_text(f"# Tuned by `python -m fwexp tune` on '{scenarios}' in {wind}; take it with\n"
                    f"#   python -m fwexp evaluate controller.file={path}\n"
                    + yaml.safe_dump(with_params(base, best.params)))
    return path
