"""``python -m fwexp evaluate``: fly a controller through a scenario set and score it.

Writes into the Hydra run dir: ``metrics.json`` (the Bøhn-format row), ``episodes.csv``
(one row per scenario and channel), ``trajectories.npz`` (time series) and ``plots/``.
With ``eval.compare=[name, ...]`` the other controllers fly the same scenarios with the
same wind seeds; their files go to ``compare/<label>/`` and the plots overlay them all.

:func:`fly_scenarios` is the plain function behind it (the PID tuner's objective calls it).
"""
from __future__ import annotations

import csv
import importlib
import json
import math
import multiprocessing
import os
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from fwexp.envs.setpoints import SETPOINT_KEYS

from fwexp.eval import metrics, scenarios as scen
from fwexp.eval.scenarios import Scenario, ScenarioError

DEFAULT_FACTORY = "fwexp.controllers:build_controller"
ENV_KEYS = ("aircraft", "task", "wind", "reward")  # the parts of a config that make the env
TRACKED = SETPOINT_KEYS  # state columns scored, in metrics.CHANNELS order
UNITS = {"roll": "deg", "pitch": "deg", "airspeed": "m/s"}


class EvaluateError(ValueError):
    """A bad evaluate setting (controller factory, compare list); one line naming the key."""


@dataclass
class EpisodeResult:
    """One flown scenario: its time series and its :func:`metrics.episode_summary`."""

    index: int                 # position in the full scenario set (seeds derive from it)
    name: str
    wind_seed: int
    termination: str | None    # the env's reason for an early end, None when flown to the end
    t_s: np.ndarray            # (T+1,) sample times, s; sample 0 is the reset state
    states: np.ndarray         # (T+1, len(state_names)) as the env's info["state"]
    setpoints: np.ndarray      # (T+1, 3) roll_deg, pitch_deg, airspeed_mps in force
    actions: np.ndarray        # (T, n_channels) normalised actions applied at steps 1..T
    segment_starts: tuple      # sample indices where a setpoint step begins
    summary: dict = field(default_factory=dict)
    state_names: tuple = ()
    action_names: tuple = ()


def wind_seed(eval_seed: int, index: int) -> int:
    """The env's reset seed for scenario ``index``: same eval seed -> same wind, in any order."""
    return int(np.random.SeedSequence([int(eval_seed), int(index)]).generate_state(1)[0])


# --------------------------------------------------------------------------- one flight


class Flyer:
    """One env and one controller, reused across flights (each worker process has its own)."""

    def __init__(self, env_cfg: Mapping, controller_cfg: Any, factory: str, duration_s: float):
        from omegaconf import OmegaConf

        from fwexp.envs import make_env

        self.env = make_env(OmegaConf.create(dict(env_cfg)), episode_s=duration_s)
        try:
            self.controller = resolve_factory(factory)(controller_cfg, self.env)
        except (ValueError, OSError) as exc:  # bad gains, missing checkpoint: the user's to fix
            raise EvaluateError(str(exc)) from None

    def fly(self, index: int, scenario: Scenario, seed: int) -> EpisodeResult:
        env, controller = self.env, self.controller
        base = env.unwrapped
        obs, info = env.reset(seed=seed, options=scenario.reset_options())
        controller.reset()
        steps = int(round(scenario.duration_s * base.control_hz))
        states, setpoints, actions = [list(info["state"].values())], [_setpoint(info)], []
        termination = None
        for _ in range(steps):
            obs, _, terminated, _, info = env.step(controller.act(obs, info))
            states.append(list(info["state"].values()))
            setpoints.append(_setpoint(info))
            actions.append(base.action.copy())  # as applied (clipped), what control variation measures
            if terminated:
                termination = info["termination"]
                break
        result = EpisodeResult(
            index, scenario.name, seed, termination, np.arange(len(states)) * base.dt_s, np.array(states),
            np.array(setpoints), np.array(actions).reshape(len(actions), base.action_space.shape[0]), _segment_starts(base, len(states)),
            state_names=tuple(info["state"]), action_names=tuple(base.aircraft.channel_names))
        result.summary = summarise(result, base.dt_s)
        return result


def _setpoint(info: Mapping) -> list:
    return [info["setpoint"][k] for k in TRACKED]


def _segment_starts(env, samples: int) -> tuple:
    # the env's own schedule knows where its steps fall (its rounding of t_s to steps)
    return tuple(s for s in env.segment_starts if s < samples)


def summarise(result: EpisodeResult, dt_s: float) -> dict:
    """:func:`metrics.episode_summary` of a flight; an early end fails every channel."""
    cols = [result.state_names.index(k) for k in TRACKED]
    signals = {c: result.states[:, j] for c, j in zip(metrics.CHANNELS, cols)}
    targets = {c: result.setpoints[:, j] for j, c in enumerate(metrics.CHANNELS)}
    return metrics.episode_summary(result.t_s, signals, targets, result.segment_starts, result.actions, dt_s,
                                   ended_early=result.termination is not None)


def resolve_factory(dotted: str) -> Callable:
    """``"package.module:function"`` -> the function that builds a controller ``(cfg, env)``."""
    module_name, _, attr = dotted.partition(":")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise EvaluateError(f"eval.controller_factory: cannot load '{dotted}' ({exc})") from None


# --------------------------------------------------------------------------- many flights

_WORKER: Flyer | None = None  # the worker process's Flyer, built once by _init_worker


def _init_worker(env_cfg, controller_cfg, factory, duration_s) -> None:
    global _WORKER
    try:
        _WORKER = Flyer(env_cfg, controller_cfg, factory, duration_s)
    except Exception as exc:  # an initializer that raises only says "BrokenProcessPool": keep it for the job
        _WORKER = exc
    if "torch" in sys.modules:  # one thread per process: the processes already fill the cores
        sys.modules["torch"].set_num_threads(1)


def _fly_in_worker(index: int, scenario: Scenario, seed: int) -> EpisodeResult:
    if isinstance(_WORKER, Exception):
        raise _WORKER
    return _WORKER.fly(index, scenario, seed)


def plain_env_cfg(cfg: Mapping) -> dict:
    """The env part of a composed config as plain containers (picklable, no DictConfig)."""
    from omegaconf import DictConfig, OmegaConf

    return {k: OmegaConf.to_container(cfg[k], resolve=True) if isinstance(cfg[k], DictConfig) else cfg[k]
            for k in ENV_KEYS}


def fly_scenarios(env_cfg: Mapping, scenarios: Sequence[Scenario], controller_cfg: Any, workers: int = 1, *,
                  seed: int = 0, indices: Sequence[int] | None = None, factory: str = DEFAULT_FACTORY,
                  progress: bool = False, label: str = "") -> list[EpisodeResult]:
    """Fly every scenario; results in scenario order, identical for any ``workers``.

    :param env_cfg: a composed config (or a mapping) with aircraft, task, wind, reward.
    :param scenarios: what to fly.
    :param controller_cfg: handed to the factory as is (a ``conf/controller/`` mapping).
    :param workers: processes; 1 flies in this process.
    :param seed: eval seed; scenario ``indices[i]`` gets :func:`wind_seed` (seed, indices[i]).
    :param indices: positions of ``scenarios`` in their full set (default 0..n-1), so a
        subsample flies exactly as the same scenarios do in the full set.
    :param factory: ``module:function`` building the controller from ``(controller_cfg, env)``.
    """
    env_cfg = plain_env_cfg(env_cfg)
    indices = list(range(len(scenarios))) if indices is None else list(indices)
    jobs = [(i, s, wind_seed(seed, i)) for i, s in zip(indices, scenarios)]
    duration_s = max(s.duration_s for s in scenarios)
    bar = _progress(len(jobs), label, progress)
    try:
        if workers <= 1:
            flyer = Flyer(env_cfg, controller_cfg, factory, duration_s)
            results = []
            for job in jobs:
                results.append(flyer.fly(*job))
                bar.update()
        else:
            results = _fly_parallel(jobs, workers, (env_cfg, controller_cfg, factory, duration_s), bar)
    finally:
        bar.close()  # before any error message, so that starts on a line of its own
    return sorted(results, key=lambda r: r.index)


def _fly_parallel(jobs, workers: int, initargs, bar) -> list[EpisodeResult]:
    # fork: workers start in milliseconds and inherit sys.path (tests' stub controllers)
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=context, initializer=_init_worker,
                             initargs=initargs) as pool:
        futures = [pool.submit(_fly_in_worker, *job) for job in jobs]
        results = []
        try:
            for future in as_completed(futures):
                results.append(future.result())
                bar.update()
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise
    return results


def _progress(total: int, label: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=f"evaluate {label}".strip(), unit="flight", disable=not enabled,
                file=sys.stderr, dynamic_ncols=True)


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


# --------------------------------------------------------------------------- outputs


def metrics_row(results: Sequence[EpisodeResult], **labels: str) -> dict:
    """The ``metrics.json`` content: labels, then :func:`metrics.aggregate` of the flights."""
    terminations = Counter(r.termination for r in results if r.termination is not None)
    return {**labels, **metrics.aggregate([r.summary for r in results], dict(sorted(terminations.items())))}


_CSV_FIELDS = ("scenario_index", "scenario", "wind_seed", "channel", "success", "success_strict", "rise_time_s",
               "settling_time_s", "overshoot_pct", "overshoot", "rmse", "unit", "transient_segments", "success_all",
               "success_strict_all", "control_variation", "termination")


def write_episodes_csv(results: Sequence[EpisodeResult], path: Path) -> None:
    """One row per scenario and channel (docs/METRICS.md defines the columns); overshoot and rmse
    in the channel's unit; empty cells where a metric is undefined."""
    def cell(x):
        return "" if isinstance(x, float) and not math.isfinite(x) else x

    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(_CSV_FIELDS)
        for r in results:
            s = r.summary
            for c in metrics.CHANNELS:
                writer.writerow([cell(v) for v in (
                    r.index, r.name, r.wind_seed, c, int(s[f"success_{c}"]), int(s[f"success_strict_{c}"]),
                    s[f"rise_time_s_{c}"], s[f"settling_time_s_{c}"], s[f"overshoot_pct_{c}"], s[f"overshoot_{c}"],
                    s[f"rmse_{c}"], UNITS[c], s[f"transient_segments_{c}"], int(s["success_all"]),
                    int(s["success_strict_all"]), s["control_variation"], r.termination or "")])


def write_trajectories(results: Sequence[EpisodeResult], path: Path) -> None:
    """``trajectories.npz``: per flight ``NNN/t_s``, ``NNN/states``, ``NNN/setpoints``, ``NNN/actions``
    (NNN = scenario index), plus the name arrays that label their rows and columns."""
    first = results[0]
    arrays = {"scenario_index": np.array([r.index for r in results]), "scenario": np.array([r.name for r in results]),
              "wind_seed": np.array([r.wind_seed for r in results], dtype=np.int64),
              "termination": np.array([r.termination or "" for r in results]),
              "state_names": np.array(first.state_names), "setpoint_names": np.array(TRACKED),
              "action_names": np.array(first.action_names)}
    for r in results:
        key = f"{r.index:03d}"
        arrays.update({f"{key}/t_s": r.t_s, f"{key}/states": r.states, f"{key}/setpoints": r.setpoints,
                       f"{key}/actions": r.actions})
    np.savez_compressed(path, **arrays)


def write_outputs(results: Sequence[EpisodeResult], row: dict, out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(row, indent=2) + "\n")
    write_episodes_csv(results, out_dir / "episodes.csv")
    write_trajectories(results, out_dir / "trajectories.npz")


def summary_table(row: dict, seconds: float | None = None) -> str:
    """A one-screen text table of a ``metrics.json`` row."""
    def num(x, fmt="{:.3f}"):
        return "-" if x is None else fmt.format(x)

    head = (f"{row['controller']} on {row['aircraft']}, wind {row['wind']}, scenarios {row['scenarios']}: "
            f"{row['episodes']} flights" + (f" in {seconds:.1f} s" if seconds is not None else ""))
    lines = [head, f"  {'channel':9s} {'success':>8s} {'strict':>7s} {'rise_s':>7s} {'settle_s':>8s} "
                   f"{'overshoot%':>10s} {'overshoot':>13s} {'rmse':>13s} {'over':>5s}"]
    for c in metrics.CHANNELS:
        unit_key = metrics.UNIT_KEY[c]
        lines.append(f"  {c:9s} {num(row['success'][c], '{:.1%}'):>8s} {num(row['success_strict'][c], '{:.1%}'):>7s} "
                     f"{num(row['rise_time_s'][c]):>7s} {num(row['settling_time_s'][c]):>8s} "
                     f"{num(row['overshoot_pct'][c], '{:.1f}'):>10s} {num(row['overshoot'][unit_key], '{:.2f}'):>9s} "
                     f"{UNITS[c]:3s} {num(row['rmse'][unit_key]):>9s} {UNITS[c]:3s} {row['means_over'][c]:5d}")
    ends = ", ".join(f"{k} {v}" for k, v in row["terminations"].items()) or "none"
    lines.append(f"  {'all':9s} {num(row['success']['all'], '{:.1%}'):>8s} {num(row['success_strict']['all'], '{:.1%}'):>7s}"
                 f"   control variation {num(row['control_variation'])} /s   early ends: {ends}")
    if "success_feasible" in row:
        feasible = row["success_feasible"]
        lines.append(f"  {'feasible':9s} {num(feasible['all'], '{:.1%}'):>8s} "
                     f"{num(row['success_strict_feasible']['all'], '{:.1%}'):>7s}   over {row['feasible_flights']} "
                     f"flights with every setpoint holdable; {row['infeasible_segments']} infeasible segments")
    lines.append("  strict: in the band over the last 1 s of every segment. rise/settle/overshoot: means over the")
    lines.append("  'over' flights, all-channel successes with a step larger than the band (docs/METRICS.md)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- the command


def check(cfg) -> None:
    """Run by the CLI before Hydra starts: the eval counts must make sense."""
    e = cfg.eval
    if e.episodes is not None and e.episodes < 1:
        raise EvaluateError(f"eval.episodes must be >= 1 or null (got {e.episodes})")
    if e.workers is not None and e.workers < 1:
        raise EvaluateError(f"eval.workers must be >= 1 or null (got {e.workers})")
    if e.plots < 0:
        raise EvaluateError(f"eval.plots must be >= 0 (got {e.plots})")


def load_scenarios(cfg) -> tuple[str, list[int], list[Scenario]]:
    """(set name, indices in the full set, scenarios) of ``eval.scenario_file`` or ``scenarios``,
    cut to the first ``eval.episodes``."""
    from omegaconf import OmegaConf

    if cfg.eval.scenario_file:
        path = Path(cfg.eval.scenario_file).expanduser()
        name, flights = path.stem, scen.load_file(path)
    else:
        spec = OmegaConf.to_container(cfg.scenarios, resolve=True) if cfg.scenarios is not None else None
        name = (spec or {}).get("name", "scenarios")
        flights = scen.generate(spec, cfg.aircraft.airspeed_mps, source=f"scenarios '{name}'")
    episodes = cfg.eval.episodes
    if episodes is not None and episodes < 1:
        raise EvaluateError(f"eval.episodes must be >= 1 or null (got {episodes})")
    flights = flights[:episodes] if episodes else flights
    return name, list(range(len(flights))), flights


def controllers_to_fly(cfg) -> list[tuple[str, Any]]:
    """[(label, controller config)]: the chosen controller, then each of ``eval.compare``."""
    from omegaconf import OmegaConf

    from fwexp.resources import group_file

    main_cfg = OmegaConf.to_container(cfg.controller, resolve=True) if cfg.controller is not None else None
    out = [(cfg.eval.label or _choice("controller") or (main_cfg or {}).get("name") or "controller", main_cfg)]
    for name in cfg.eval.compare:
        try:
            node = OmegaConf.load(group_file("controller", name))
        except ValueError as exc:
            raise EvaluateError(f"eval.compare: {exc}") from None
        if cfg.eval.compare_checkpoint is not None and "checkpoint" in node:
            node.checkpoint = cfg.eval.compare_checkpoint
        out.append((name, OmegaConf.to_container(node, resolve=True)))
    labels = Counter()
    for i, (label, c) in enumerate(out):  # unique labels: they name directories and legends
        labels[label] += 1
        out[i] = (label if labels[label] == 1 else f"{label}_{labels[label]}", c)
    return out


def _choice(group: str) -> str | None:
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.get().runtime.choices.get(group) if HydraConfig.initialized() else None


def _wind_name(cfg) -> str:
    target = str((cfg.wind or {}).get("_target_", "calm"))
    return _choice("wind") or target.rsplit(".", 1)[-1].lower()


def run(cfg, out_dir: Path) -> dict:
    """Evaluate ``cfg`` into ``out_dir``; returns the primary controller's metrics row."""
    from fwexp.eval import plots

    name, indices, flights = load_scenarios(cfg)
    fliers = controllers_to_fly(cfg)
    resolve_factory(cfg.eval.controller_factory)  # fail before flying anything
    workers = cfg.eval.workers or default_workers()
    labels = {"aircraft": cfg.aircraft.name, "wind": _wind_name(cfg), "scenarios": name}
    flown, rows = [], []
    for i, (label, controller_cfg) in enumerate(fliers):
        start_s = time.perf_counter()
        results = fly_scenarios(cfg, flights, controller_cfg, workers, seed=cfg.eval.seed, indices=indices,
                                factory=cfg.eval.controller_factory, progress=cfg.eval.progress, label=label)
        seconds = time.perf_counter() - start_s
        row = metrics_row(results, controller=label, **labels)
        write_outputs(results, row, out_dir if i == 0 else out_dir / "compare" / label)
        print(summary_table(row, seconds))
        flown.append((label, results))
        rows.append(row)
    plots.tracking_plots(flown, out_dir / "plots", count=cfg.eval.plots)
    return rows[0]


def main(cfg) -> dict:
    """Hydra entry: evaluate into this run's output dir; bad scenario files end with one line, exit 2."""
    from hydra.core.hydra_config import HydraConfig

    try:
        return run(cfg, Path(HydraConfig.get().runtime.output_dir))
    except (ScenarioError, EvaluateError) as exc:
        print(f"fwexp: error: evaluate: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
