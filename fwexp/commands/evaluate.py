"""``python -m fwexp evaluate``: fly a controller through a scenario set and score it.

Writes into the run dir, through the evaluate harness (:mod:`fwexp.eval.harness`):
``metrics.json`` (the Bøhn-format row), ``episodes.csv`` (one row per scenario and channel),
``trajectories.npz`` (time series), ``plots/``, with ``eval.replays=N`` ``replays/`` and with ``eval.video=N`` ``videos/``; with
``eval.flightgear=HOST:PORT`` the flights are then streamed to FlightGear (docs/VISUALISE.md). With ``eval.compare=[name, ...]`` other
``conf/controller`` options fly the same scenarios with the same wind seeds; their files go to
``compare/<label>/`` and the plots overlay them all.
"""
from __future__ import annotations

import functools
import importlib
import importlib.util
from collections import Counter
from pathlib import Path
from typing import Any, Callable

from omegaconf import OmegaConf

from fwexp import config
from fwexp.controllers import load_file
from fwexp.controllers.trained import TRAINED_TASK_KEYS
from fwexp.eval import flightgear, harness, outputs, rollout
from fwexp.eval.scenarios import load_set
from fwexp.resources import load_option


def prepare(cfg) -> None:
    """A policy file (``train``'s policy.yaml) names the task settings it was trained with: fly it
    with them, so ``evaluate controller.file=RUN/policy.yaml`` needs nothing else. A key the user
    set to something else stays, and the policy then refuses the env in one line naming it."""
    file = (cfg.controller or {}).get("file") if cfg.get("controller") is not None else None
    if not file or not Path(file).expanduser().is_file():
        return  # no file, or a missing one: the controller factory names it
    trained = load_file(file).get("trained_with") or {}
    defaults = load_option("task", config.hydra_choices().get("task") or "attitude")
    for key in TRAINED_TASK_KEYS:
        if key in trained and _plain(cfg.task[key]) == _plain(defaults[key]):
            cfg.task[key] = trained[key]


def _plain(value):
    return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value


def check(cfg, env) -> None:
    """The counts, the scenarios, and every controller the run will fly (compared ones included),
    built once with the factory in the precheck's env."""
    config.require_counts(cfg.eval, "eval", {"episodes": True, "workers": True})
    for key in ("plots", "replays", "video"):
        if cfg.eval[key] < 0:
            raise config.ConfigError(f"eval.{key} must be >= 0 (got {cfg.eval[key]})")
    if cfg.eval.video > 0 and importlib.util.find_spec("moviepy") is None:  # a dependency, unless removed by hand
        raise config.ConfigError("eval.video: writing videos needs MoviePy (pip install moviepy)")
    if cfg.eval.flightgear is not None:
        flightgear.parse_address(cfg.eval.flightgear)
    flightgear.check_speed(cfg.eval.flightgear_speed)
    load_set(cfg.scenarios, cfg.aircraft.airspeed_mps, cfg.eval.scenario_file, cfg.eval.episodes)
    factory = resolve_factory(cfg.eval.controller_factory)
    for i, (label, controller_cfg) in enumerate(controllers_to_fly(cfg)):
        try:
            factory(controller_cfg, env)
        except (ValueError, OSError) as exc:
            raise config.ConfigError(f"{'' if i == 0 else f'eval.compare: {label}: '}{exc}") from None


def resolve_factory(dotted: str) -> Callable:
    """``"package.module:function"`` -> the function that builds a controller ``(cfg, env)``."""
    module_name, _, attr = dotted.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise config.ConfigError(f"eval.controller_factory: cannot load '{dotted}' ({exc})") from None


def controllers_to_fly(cfg) -> list[tuple[str, Any]]:
    """[(label, plain controller config)]: the chosen controller, then each of ``eval.compare``,
    composed with its defaults list as ``controller=<name>`` would be."""
    main_cfg = OmegaConf.to_container(cfg.controller, resolve=True) if cfg.controller is not None else None
    out = [(cfg.eval.label or _label(main_cfg), main_cfg)]
    for name in cfg.eval.compare:
        try:
            node = config.compose_option("controller", name)
        except ValueError as exc:
            raise config.ConfigError(f"eval.compare: {exc}") from None
        if cfg.eval.compare_checkpoint is not None and "checkpoint" in node:
            node["checkpoint"] = cfg.eval.compare_checkpoint
        out.append((name, node))
    labels = Counter()
    for i, (label, c) in enumerate(out):  # unique labels: they name directories and legends
        labels[label] += 1
        out[i] = (label if labels[label] == 1 else f"{label}_{labels[label]}", c)
    return out


def _label(controller_cfg: dict | None) -> str:
    """The option chosen, and the file merged over it (``pid+best_pid``): a tuned PID is not the
    hand-set one. A file of another type (a trained ``policy.yaml``) is named by its type (``ppo``)."""
    base = config.hydra_choices().get("controller") or (controller_cfg or {}).get("type") or "controller"
    file = (controller_cfg or {}).get("file")
    if not file:
        return base
    try:
        kind = load_file(file).get("type")
    except OSError:
        kind = None  # a missing file: the controller's own build names it
    own = (controller_cfg or {}).get("type")  # the chosen option's type (pid_tuned is a pid)
    return kind if kind and kind != own else f"{base}+{Path(file).stem}"


def run(cfg, out_dir: Path) -> dict:
    """Evaluate the checked, prepared ``cfg`` into ``out_dir``; returns the primary controller's metrics row."""
    name, flights = load_set(cfg.scenarios, cfg.aircraft.airspeed_mps, cfg.eval.scenario_file, cfg.eval.episodes)
    factory = resolve_factory(cfg.eval.controller_factory)
    env_kwargs = config.env_kwargs(cfg)
    labels = outputs.row_labels(cfg.aircraft.name, outputs.wind_label(cfg.wind, config.hydra_choices()), name,
                                env_kwargs)
    fliers = [(label, functools.partial(_make, factory, c)) for label, c in controllers_to_fly(cfg)]
    rows = harness.evaluate(env_kwargs, fliers, flights, out_dir, labels,
                            workers=cfg.eval.workers or rollout.default_workers(), seed=cfg.eval.seed,
                            progress=cfg.eval.progress, plots_count=cfg.eval.plots,
                            replays_count=cfg.eval.replays, videos_count=cfg.eval.video,
                            flightgear=cfg.eval.flightgear, flightgear_speed=cfg.eval.flightgear_speed)
    print(f"run dir: {out_dir}")
    return rows[0]


def _make(factory: Callable, controller_cfg: Any, env):
    """``env -> controller`` for :func:`rollout.fly_many` (a module-level function: it pickles)."""
    return factory(controller_cfg, env)
