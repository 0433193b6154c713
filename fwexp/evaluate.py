"""``python -m fwexp evaluate``: fly a controller through a scenario set and score it.

Writes into the run dir: ``metrics.json`` (the Bøhn-format row), ``episodes.csv`` (one row
per scenario and channel), ``trajectories.npz`` (time series) and ``plots/``. With
``eval.compare=[name, ...]`` other ``conf/controller`` options fly the same scenarios with
the same wind seeds; their files go to ``compare/<label>/`` and the plots overlay them all.
"""
from __future__ import annotations

import functools
import importlib
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable

from fwexp import config
from fwexp.eval import outputs, plots, rollout
from fwexp.eval.scenarios import load_set


def check(cfg) -> None:
    """Before Hydra starts: the counts, the scenarios, and every controller the run will fly
    (compared ones included), built once with the factory."""
    from fwexp.envs import make_env

    apply_trained_task(cfg)
    config.require_counts(cfg.eval, "eval", {"episodes": True, "workers": True})
    if cfg.eval.plots < 0:
        raise config.ConfigError(f"eval.plots must be >= 0 (got {cfg.eval.plots})")
    load_set(cfg.scenarios, cfg.aircraft.airspeed_mps, cfg.eval.scenario_file, cfg.eval.episodes)
    factory = resolve_factory(cfg.eval.controller_factory)
    env = make_env(config.env_kwargs(cfg))
    try:
        for i, (label, controller_cfg) in enumerate(controllers_to_fly(cfg)):
            _build(factory, "" if i == 0 else f"eval.compare: {label}: ", controller_cfg, env)
    finally:
        env.close()


TRAINED_TASK_KEYS = ("history", "features", "flatten")  # what a policy's observation depends on


def apply_trained_task(cfg) -> None:
    """A policy file (``train``'s policy.yaml) names the task settings it was trained with: fly it
    with them, so ``evaluate controller.file=RUN/policy.yaml`` needs nothing else. A key the user
    set to something else stays, and the policy then refuses the env in one line naming it."""
    import yaml

    from fwexp.resources import load_option

    file = (cfg.controller or {}).get("file") if cfg.get("controller") is not None else None
    if not file or not Path(file).expanduser().is_file():
        return  # no file, or a missing one: the controller factory names it
    trained = (yaml.safe_load(Path(file).expanduser().read_text()) or {}).get("trained_with") or {}
    defaults = load_option("task", _choice("task") or "attitude")
    for key in TRAINED_TASK_KEYS:
        if key in trained and _same(cfg.task[key], defaults[key]):
            cfg.task[key] = trained[key]


def _same(a, b) -> bool:
    from omegaconf import OmegaConf

    plain = (lambda x: OmegaConf.to_container(x) if hasattr(x, "_metadata") else x)
    return plain(a) == plain(b)


def resolve_factory(dotted: str) -> Callable:
    """``"package.module:function"`` -> the function that builds a controller ``(cfg, env)``."""
    module_name, _, attr = dotted.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise config.ConfigError(f"eval.controller_factory: cannot load '{dotted}' ({exc})") from None


def _build(factory: Callable, where: str, controller_cfg: Any, env):
    try:
        return factory(controller_cfg, env)
    except (ValueError, OSError) as exc:
        raise config.ConfigError(f"{where}{exc}") from None


def controllers_to_fly(cfg) -> list[tuple[str, Any]]:
    """[(label, plain controller config)]: the chosen controller, then each of ``eval.compare``,
    composed with its defaults list as ``controller=<name>`` would be."""
    from omegaconf import OmegaConf

    main_cfg = OmegaConf.to_container(cfg.controller, resolve=True) if cfg.controller is not None else None
    out = [(cfg.eval.label or _label(main_cfg), main_cfg)]
    for name in cfg.eval.compare:
        try:
            node = compose_option("controller", name)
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
    import yaml

    base = _choice("controller") or (controller_cfg or {}).get("type") or "controller"
    file = (controller_cfg or {}).get("file")
    if not file:
        return base
    try:
        kind = (yaml.safe_load(Path(file).expanduser().read_text()) or {}).get("type")
    except (OSError, yaml.YAMLError, AttributeError):
        kind = None  # the controller's own build names the bad file
    own = (controller_cfg or {}).get("type")  # the chosen option's type (pid_tuned is a pid)
    return kind if kind and kind != own else f"{base}+{Path(file).stem}"


def compose_option(group: str, name: str) -> dict:
    """One option of a group with its own defaults list (``pid_tuned`` extends ``pid``)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from fwexp.resources import CONF_DIR, group_options

    if name not in group_options(group):
        raise config.ConfigError(f"unknown {group} '{name}' (allowed: {', '.join(group_options(group))})")
    if GlobalHydra.instance().is_initialized():  # inside the precheck or a Hydra run
        node = compose(config_name="evaluate", overrides=[f"{group}={name}"])[group]
    else:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            node = compose(config_name="evaluate", overrides=[f"{group}={name}"])[group]
    return OmegaConf.to_container(node, resolve=True)


def _choice(group: str) -> str | None:
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.get().runtime.choices.get(group) if HydraConfig.initialized() else None


def wind_label(cfg) -> str:
    """The wind option's name (``moderate``), or its class when flown outside Hydra."""
    target = str((cfg.wind or {}).get("_target_", "calm"))
    return _choice("wind") or target.rsplit(".", 1)[-1].lower()


def run(cfg, out_dir: Path) -> dict:
    """Evaluate ``cfg`` into ``out_dir``; returns the primary controller's metrics row."""
    apply_trained_task(cfg)
    name, flights = load_set(cfg.scenarios, cfg.aircraft.airspeed_mps, cfg.eval.scenario_file, cfg.eval.episodes)
    factory = resolve_factory(cfg.eval.controller_factory)
    env_kwargs = config.env_kwargs(cfg)
    workers = cfg.eval.workers or rollout.default_workers()
    labels = outputs.row_labels(cfg.aircraft.name, wind_label(cfg), name, env_kwargs)
    flown, rows = [], []
    for i, (label, controller_cfg) in enumerate(controllers_to_fly(cfg)):
        start_s = time.perf_counter()
        results = rollout.fly_many(env_kwargs, functools.partial(_make, factory, controller_cfg), flights,
                                   workers=workers, seed=cfg.eval.seed, progress=cfg.eval.progress, label=label)
        outputs.label_feasibility(results, env_kwargs["aircraft"], env_kwargs["altitude_m"], env_kwargs["sim_hz"])
        row = outputs.metrics_row(results, controller=label, **labels)
        outputs.write_outputs(results, row, out_dir if i == 0 else out_dir / "compare" / label)
        print(outputs.summary_table(row, time.perf_counter() - start_s))
        flown.append((label, results))
        rows.append(row)
    plots.tracking_plots(flown, out_dir / "plots", count=cfg.eval.plots, labels=labels)
    print(f"run dir: {out_dir}")
    return rows[0]


def _make(factory: Callable, controller_cfg: Any, env):
    """``env -> controller`` for :func:`rollout.fly_many` (a module-level function: it pickles)."""
    return factory(controller_cfg, env)
