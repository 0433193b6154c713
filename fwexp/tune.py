"""``python -m fwexp tune target=pid``: Optuna tunes the PID gains on the tuning scenarios.

Each trial flies the whole tuning set (never the report's ``steps`` set) in the configured
wind and scores it by a weighted tracking cost. The study lives in an Optuna journal file
in the run dir unless ``tune.storage`` names another, and a study of the same name there is
resumed, never replaced.
"""
from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml
from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.envs.channels import BAND, CHANNELS
from fwexp.resources import data_file

TARGETS = ("pid",)
JOURNAL_NAME = "study.journal"


class TuneError(ValueError):
    pass


# ----------------------------------------------------------------------------- search space

def load_space(path: str | Path) -> dict:
    """``{dotted key: distribution spec}`` from a sweeps file; one line naming the fault otherwise."""
    path = data_file(path)
    try:
        params = (yaml.safe_load(path.read_text()) or {}).get("params")
    except (OSError, yaml.YAMLError) as exc:
        raise TuneError(f"tune.space: cannot read {path} ({exc})") from None
    if not isinstance(params, dict) or not params:
        raise TuneError(f"tune.space: {path} has no 'params' mapping")
    for key, spec in params.items():
        _check_spec(key, spec, path)
    return params


def _check_spec(key: str, spec: Any, path: Path) -> None:
    if isinstance(spec, dict) and "choices" in spec and isinstance(spec["choices"], list) and spec["choices"]:
        return
    if not (isinstance(spec, dict) and {"low", "high"} <= set(spec)):
        raise TuneError(f"{path}: {key}: needs {{low, high[, log]}} or {{choices: [...]}}")
    low, high = spec["low"], spec["high"]
    if not (isinstance(low, (int, float)) and isinstance(high, (int, float)) and low < high):
        raise TuneError(f"{path}: {key}: needs numbers low < high (got {low}, {high})")
    if spec.get("log") and low <= 0:
        raise TuneError(f"{path}: {key}: a log range needs low > 0 (got {low})")


def check_keys(space: Mapping, controller_cfg: Mapping) -> None:
    """Every searched key must already exist in the controller config (no silent typos)."""
    cfg = OmegaConf.create(dict(controller_cfg))
    for key in space:
        if OmegaConf.select(cfg, key, default=_MISSING) is _MISSING:
            raise TuneError(f"tune.space: '{key}' is not a key of the controller config")


_MISSING = object()


def suggest(trial, key: str, spec: Mapping) -> Any:
    if "choices" in spec:
        return trial.suggest_categorical(key, spec["choices"])
    return trial.suggest_float(key, float(spec["low"]), float(spec["high"]), log=bool(spec.get("log", False)))


def with_params(controller_cfg: Mapping, params: Mapping[str, Any]) -> dict:
    cfg = OmegaConf.create(dict(controller_cfg))
    for key, value in params.items():
        OmegaConf.update(cfg, key, value, merge=False)
    return OmegaConf.to_container(cfg, resolve=True)


def current_params(controller_cfg: Mapping, space: Mapping) -> dict:
    """The starting gains as a trial, so the study never does worse than the hand-set ones."""
    cfg = OmegaConf.create(dict(controller_cfg))
    return {key: OmegaConf.select(cfg, key) for key in space}


# ----------------------------------------------------------------------------- objective

def cost(summaries: Sequence[Mapping], weights: Mapping[str, float]) -> float:
    """Weighted tracking cost of a set of flights; lower is better.

    RMSE is taken relative to each channel's success band, so the channels weigh alike at
    weight 1; failures (an early end or a channel never held in its band) add ``failure``.
    """
    n = len(summaries)
    total = 0.0
    for c in CHANNELS:
        rmse = [s[f"rmse_{c}"] for s in summaries]
        total += weights[c] * sum(r / BAND[c] if math.isfinite(r) else 10.0 for r in rmse) / n
    # undefined (NaN) for a flight under 1 s: an early end, which `failure` already costs
    variation = [s["control_variation"] for s in summaries]
    total += weights["control_variation"] * sum(v for v in variation if math.isfinite(v)) / n
    total += weights["failure"] * sum(not s["success_all"] for s in summaries) / n
    return total


# ----------------------------------------------------------------------------- storage

def open_storage(storage: str | None, run_dir: Path):
    """An Optuna storage: a journal file (default, in the run dir) or an RDB URL."""
    import optuna

    if storage and "://" in storage:
        return storage  # sqlite:///..., postgresql://...: Optuna opens RDB URLs itself
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    path = Path(storage).expanduser() if storage else run_dir / JOURNAL_NAME
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return JournalStorage(JournalFileBackend(str(path)))


def check_storage(storage: str | None) -> None:
    """Refuse, before anything runs, a storage that cannot be opened: a journal whose folder does
    not exist or cannot be written (never created for the user), a file that is not a journal
    (Optuna would append to it and damage it), an RDB URL that cannot be connected to."""
    if not storage:
        return
    if "://" in storage:
        _check_rdb(storage)
        return
    path = Path(storage).expanduser()
    if path.is_dir():
        raise TuneError(f"tune.storage: {path} is a directory; give the journal file inside it")
    _check_writable_dir(path.parent)
    if path.is_file() and path.stat().st_size:
        with open(path, "rb") as f:
            first = f.readline()
        try:
            is_journal = "op_code" in json.loads(first)
        except (ValueError, TypeError):
            is_journal = False
        if not is_journal:
            raise TuneError(f"tune.storage: {path} exists and is not an Optuna journal file; not touching it")


def _check_writable_dir(folder: Path) -> None:
    import os

    if not folder.is_dir():
        raise TuneError(f"tune.storage: folder {folder} does not exist (create it first)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise TuneError(f"tune.storage: folder {folder} is not writable")


def _check_rdb(url: str) -> None:
    """Connect once; SQLite's file folder must exist (SQLAlchemy would say only 'unable to open')."""
    import sqlalchemy

    if url.startswith("sqlite:///"):
        path = url[len("sqlite:///"):]
        if path and path != ":memory:":
            _check_writable_dir(Path(path).expanduser().resolve().parent)
        return  # SQLite opens what a writable folder holds; Optuna creates its tables
    try:
        engine = sqlalchemy.create_engine(url)
        with engine.connect():
            pass
        engine.dispose()
    except Exception as exc:  # driver missing, host down, bad credentials: one line naming the URL
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TuneError(f"tune.storage: cannot open {url.split('@')[-1]} ({detail})") from None


def open_study(cfg: DictConfig, run_dir: Path):
    import optuna

    study = optuna.create_study(study_name=cfg.tune.study_name, storage=open_storage(cfg.tune.storage, run_dir),
                                direction="minimize", load_if_exists=True)
    # A resumed study must not draw the first session's gains again: the seed moves on with its trials.
    study.sampler = optuna.samplers.TPESampler(seed=int(cfg.tune.seed) + len(study.trials))
    return study


# ----------------------------------------------------------------------------- command

def check(cfg: DictConfig) -> None:
    """Run by the CLI before Hydra starts: a bad target, count, weight, storage or search space
    fails in one line."""
    if cfg.target not in TARGETS:
        raise TuneError(f"target: unknown '{cfg.target}' (allowed: {', '.join(TARGETS)})")
    config.require_counts(cfg.tune, "tune", {"trials": False, "episodes": True, "workers": True})
    check_storage(cfg.tune.storage)
    missing = [k for k in (*CHANNELS, "control_variation", "failure") if k not in cfg.tune.weights]
    if missing:
        raise TuneError(f"tune.weights lacks {missing}")
    negative = [k for k, w in cfg.tune.weights.items() if w < 0]
    if negative:
        raise TuneError(f"tune.weights.{negative[0]} must be >= 0 (got {cfg.tune.weights[negative[0]]})")
    controller_cfg = OmegaConf.to_container(cfg.controller, resolve=True)
    check_keys(load_space(cfg.tune.space), controller_cfg)
    from fwexp.envs import make_env

    env = make_env(config.env_kwargs(cfg))
    try:
        _controller(controller_cfg, env)  # the starting gains build
    finally:
        env.close()


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Run ``tune.trials`` trials into the study; write best_pid.yaml and tune.json in ``run_dir``."""
    from fwexp.eval import rollout
    from fwexp.eval.scenarios import load_set
    from fwexp.evaluate import wind_label

    check(cfg)
    space = load_space(cfg.tune.space)
    base = OmegaConf.to_container(cfg.controller, resolve=True)
    name, flights = load_set(cfg.scenarios, cfg.aircraft.airspeed_mps, episodes=cfg.tune.episodes)
    env_kwargs = config.env_kwargs(cfg)
    workers = cfg.tune.workers or rollout.default_workers()
    weights = dict(cfg.tune.weights)
    study = open_study(cfg, run_dir)
    if not study.trials:
        study.enqueue_trial(current_params(base, space))

    def objective(trial) -> float:
        params = {key: suggest(trial, key, spec) for key, spec in space.items()}
        make = functools.partial(_controller, with_params(base, params))
        results = rollout.fly_many(env_kwargs, make, flights, workers=workers, seed=int(cfg.tune.eval_seed))
        summaries = [r.summary for r in results]
        trial.set_user_attr("success_all", sum(s["success_all"] for s in summaries) / len(summaries))
        return cost(summaries, weights)

    study.optimize(objective, n_trials=int(cfg.tune.trials), show_progress_bar=True)
    best = with_params(base, study.best_params)
    wind = wind_label(cfg)
    (run_dir / "best_pid.yaml").write_text(
        f"# Tuned by `python -m fwexp tune` on '{name}' in {wind}; take it with\n"
        f"#   python -m fwexp evaluate controller.file={run_dir / 'best_pid.yaml'}\n" + yaml.safe_dump(best))
    summary = {"study_name": study.study_name, "trials": len(study.trials), "best_value": study.best_value,
               "best_trial": study.best_trial.number, "best_params": study.best_params,
               "start_value": study.trials[0].value, "scenarios": name, "wind": wind,
               "best_success_all": study.best_trial.user_attrs.get("success_all")}
    (run_dir / "tune.json").write_text(json.dumps(summary, indent=2))
    print(f"best cost {summary['best_value']:.4f} (start {summary['start_value']:.4f}) after "
          f"{summary['trials']} trials; all-channel success {summary['best_success_all']:.0%} on "
          f"'{summary['scenarios']}' in {summary['wind']}")
    print(f"wrote {run_dir / 'best_pid.yaml'}; study in {cfg.tune.storage or run_dir / JOURNAL_NAME}")
    return summary


def _controller(controller_cfg: dict, env):
    """A trial's PID for :func:`rollout.fly_many` (module level: it pickles)."""
    from fwexp.controllers import build_controller

    return build_controller(controller_cfg, env)
