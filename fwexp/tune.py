"""``python -m fwexp tune target=pid|ppo``: Optuna tunes the PID gains or the PPO hyperparameters.

One mechanism for both targets (fwexp/tuning/): a search space as data (``sweeps/<target>.yaml``),
a study in a storage (a journal file in the run dir by default, or ``tune.storage``: a journal
path or an RDB URL), resumed when a study of that name exists, the starting config enqueued as
trial 0, ``tune.processes`` local workers and any number of other machines on one study, and a
trial table. ``pid``: each trial flies the tuning set (never ``steps``) and is scored by
:func:`cost`. ``ppo``: each trial is a short ``train`` run, pruned on its periodic evaluations
(fwexp/tuning/ppo.py). The journal has no heartbeat (one machine); PostgreSQL
(``postgresql+psycopg2://``) has, and serves many: a killed worker's trial is retried.
"""
from __future__ import annotations

import functools
import json
import math
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml
from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.envs.channels import BAND, CHANNELS
from fwexp.tuning import TuneError
from fwexp.tuning import space as sp
from fwexp.tuning import study as st
from fwexp.tuning.study import JOURNAL_NAME, open_storage  # noqa: F401  (the public names of before)

TARGETS = ("pid", "ppo")


# ----------------------------------------------------------------------------- search space

def load_space(path: str | Path) -> dict:
    """``{dotted key: distribution spec}`` from a sweeps file; one line naming the fault otherwise."""
    return sp.load_sweep(path)["params"]


def check_keys(space: Mapping, controller_cfg: Mapping) -> None:
    """Every searched key must already exist in the controller config (no silent typos)."""
    cfg = OmegaConf.create(dict(controller_cfg))
    for key in space:
        if OmegaConf.select(cfg, key, default=_MISSING) is _MISSING:
            raise TuneError(f"tune.space: '{key}' is not a key of the controller config")


_MISSING = object()


suggest = sp.suggest  # the PID keys are float ranges and choices: the parameter is the key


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

def check_storage(storage: str | None) -> None:
    """Refuse, before anything runs, a storage that cannot be opened: a journal whose folder does
    not exist or cannot be written (never created for the user), a file that is not a journal
    (Optuna would append to it and damage it), an RDB URL that cannot be connected to."""
    if not storage:
        return
    if st.is_grpc(storage):
        _check_grpc(storage)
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


def _check_grpc(url: str) -> None:
    host, _, port = url[len("grpc://"):].rstrip("/").rpartition(":")
    if not (host and port.isdigit()):
        raise TuneError(f"tune.storage: {url}: a gRPC proxy is grpc://HOST:PORT")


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


# ----------------------------------------------------------------------------- command


def check(cfg: DictConfig) -> None:
    """Run by the CLI before Hydra starts: a bad target, count, weight, storage, worker setting or
    search space fails in one line; the starting trial's controller (pid) or train config (ppo)
    is built."""
    if cfg.target not in TARGETS:
        raise TuneError(f"target: unknown '{cfg.target}' (allowed: {', '.join(TARGETS)})")
    t = cfg.tune
    config.require_counts(t, "tune", {"trials": False, "episodes": True, "workers": True, "processes": False,
                                      "study_trials": True, "heartbeat_s": True, "grace_s": False})
    if t.retries is not None and int(t.retries) < 0:
        raise TuneError(f"tune.retries must be >= 0 or null (got {t.retries})")
    if t.heartbeat_s and int(t.grace_s) <= int(t.heartbeat_s):
        raise TuneError(f"tune.grace_s must exceed tune.heartbeat_s (got {t.grace_s} <= {t.heartbeat_s})")
    st.pruner(t.pruner)
    if int(t.pruner_warmup_steps) < 0:
        raise TuneError(f"tune.pruner_warmup_steps must be >= 0 (got {t.pruner_warmup_steps})")
    check_storage(t.storage)
    st.check_processes(t.storage, int(t.processes))
    _check_weights(t.weights)
    if cfg.target == "pid":
        _check_pid(cfg)
    else:
        _check_ppo(cfg)


def _check_weights(weights) -> None:
    missing = [k for k in (*CHANNELS, "control_variation", "failure") if k not in weights]
    if missing:
        raise TuneError(f"tune.weights lacks {missing}")
    negative = [k for k, w in weights.items() if w < 0]
    if negative:
        raise TuneError(f"tune.weights.{negative[0]} must be >= 0 (got {weights[negative[0]]})")


def _check_pid(cfg: DictConfig) -> None:
    controller_cfg = OmegaConf.to_container(cfg.controller, resolve=True)
    space = load_space(cfg.tune.space)
    check_keys(space, controller_cfg)
    sp.check_contains(space, current_params(controller_cfg, space))
    from fwexp.envs import make_env

    env = make_env(config.env_kwargs(cfg))
    try:
        _controller(controller_cfg, env)  # the starting gains build
    finally:
        env.close()


def _check_ppo(cfg: DictConfig) -> None:
    from fwexp import train
    from fwexp.tuning import ppo

    config.require_counts(cfg.tune.trial_budget, "tune.trial_budget", dict.fromkeys(ppo.BUDGET_KEYS, True))
    sweep = _ppo_sweep(cfg)
    start = _ppo_start(sweep, [])
    train.check(ppo.compose_train(ppo.trial_overrides([], sweep, start)))  # trial 0 is a valid train run


def _ppo_sweep(cfg: DictConfig) -> dict:
    """The PPO sweep file, checked, with ``tune.trial_budget`` over its budget."""
    from fwexp.tuning import ppo

    sweep = sp.load_sweep(cfg.tune.space)
    ppo.check_sweep(sweep, cfg.tune.space)
    return ppo.with_budget(sweep, OmegaConf.to_container(cfg.tune.trial_budget))


def _ppo_start(sweep: Mapping, base: Sequence[str]) -> dict:
    """Trial 0's parameters: the train config's defaults (conf/algo/ppo.yaml, policy), as proxies."""
    from fwexp.tuning import ppo

    defaults = ppo.compose_train([*base, *ppo.budget_overrides(sweep)])
    start = sp.proxies_of(sweep["params"], ppo.current_values(sweep["params"], defaults))
    sp.check_contains(sweep["params"], start)
    return start


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Run trials into the study (this invocation: ``tune.trials`` more, or up to
    ``tune.study_trials`` in all); write the best config, tune.json and trials.csv/.md in ``run_dir``."""
    check(cfg)
    started_s = time.perf_counter()
    t = cfg.tune
    launch = _launch_info()  # read before anything composes another config
    storage = open_storage(t.storage, run_dir, _heartbeat(t) if st.is_rdb(t.storage) else None)
    study, created = st.create_or_load(t.study_name, storage)
    target = (_pid_target if cfg.target == "pid" else _ppo_target)(cfg, run_dir, launch)
    if created:
        study.enqueue_trial(target["start"])
    study.sampler = st.sampler(int(t.seed), len(study.trials))
    study.pruner = st.pruner(t.pruner, int(t.pruner_warmup_steps))
    finished_before = st.finished(study)
    total = int(t.study_trials) if t.study_trials else finished_before + int(t.trials)
    procs = _start_local_workers(cfg, run_dir, launch, total)
    interrupted = False
    try:
        st.work(study, target["objective"], total, st.has_heartbeat(storage))
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: the running trial is marked FAIL; the study keeps every finished trial")
    codes = st.wait_workers(procs)
    summary = _summarise(cfg, run_dir, study, target, time.perf_counter() - started_s,
                         {"finished_here": st.finished(study) - finished_before, "worker_exit_codes": codes})
    if interrupted:
        summary["exit_code"] = 130
    elif any(codes):
        summary["exit_code"] = 1
        print(f"a worker failed (exit codes {codes}); logs in {run_dir / 'workers'}")
    return summary


def _heartbeat(t) -> dict | None:
    if not t.heartbeat_s:
        return None
    return {"interval_s": int(t.heartbeat_s), "grace_s": int(t.grace_s),
            "retries": None if t.retries is None else int(t.retries)}


def _launch_info() -> dict:
    """This run's command-line overrides and group choices (empty outside a Hydra run)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return {"overrides": [], "choices": {}}
    hc = HydraConfig.get()
    return {"overrides": list(hc.overrides.task), "choices": dict(hc.runtime.choices)}


LOCAL_KEYS = ("tune.processes", "tune.storage", "tune.study_trials", "tune.seed", "tune.trials_dir")


def _start_local_workers(cfg: DictConfig, run_dir: Path, launch: Mapping, total: int) -> list:
    """``tune.processes - 1`` more processes on this study (this one is the first)."""
    t = cfg.tune
    extra = int(t.processes) - 1
    if extra < 1:
        return []
    storage = t.storage or str(run_dir / JOURNAL_NAME)
    kept = [o for o in launch["overrides"] if o.lstrip("+~").partition("=")[0] not in LOCAL_KEYS]

    def local(i: int) -> list[str]:
        return ["tune.processes=1", f"tune.storage={storage}", f"tune.study_trials={total}",
                f"tune.seed={int(t.seed) + i}", f"tune.trials_dir={_trials_dir(cfg, run_dir)}"]

    print(f"started {extra} more worker process(es) on this study; logs in {run_dir / 'workers'}")
    return st.start_workers(kept, extra, run_dir, local)


def _trials_dir(cfg: DictConfig, run_dir: Path) -> Path:
    return Path(cfg.tune.trials_dir).expanduser().resolve() if cfg.tune.trials_dir else run_dir / "trials"


# ----------------------------------------------------------------------------- targets


def _pid_target(cfg: DictConfig, run_dir: Path, launch: Mapping) -> dict:
    """The PID objective: the tuning flights of each trial's gains, scored by :func:`cost`."""
    from fwexp.eval import outputs, rollout
    from fwexp.eval.scenarios import load_set

    space = load_space(cfg.tune.space)
    base = OmegaConf.to_container(cfg.controller, resolve=True)
    name, flights = load_set(cfg.scenarios, cfg.aircraft.airspeed_mps, episodes=cfg.tune.episodes)
    env_kwargs = config.env_kwargs(cfg)
    workers = cfg.tune.workers or rollout.default_workers()
    weights = dict(cfg.tune.weights)

    def objective(trial) -> float:
        params = {key: suggest(trial, key, spec) for key, spec in space.items()}
        trial.set_user_attr("worker", st.worker_label())  # after sampling: a retry copies whole params
        make = functools.partial(_controller, with_params(base, params))
        results = rollout.fly_many(env_kwargs, make, flights, workers=workers, seed=int(cfg.tune.eval_seed))
        summaries = [r.summary for r in results]
        trial.set_user_attr("success_all", sum(s["success_all"] for s in summaries) / len(summaries))
        trial.set_user_attr("settle_s", _mean_settle(outputs.metrics_row(results)))
        return cost(summaries, weights)

    return {"start": current_params(base, space), "objective": objective, "scenarios": name,
            "write_best": functools.partial(_write_best_pid, base)}


def _mean_settle(row: Mapping) -> float | None:
    values = [v for v in row["settling_time_s"].values() if v is not None]
    return sum(values) / len(values) if values else None


def _ppo_target(cfg: DictConfig, run_dir: Path, launch: Mapping) -> dict:
    """The PPO objective: each trial a short train run in ``<trials dir>/<number>/``."""
    from fwexp.tuning import ppo

    sweep = _ppo_sweep(cfg)
    choices = launch["choices"]
    base = [f"{group}={choices[group]}" for group in ("aircraft", "wind") if choices.get(group)]
    objective = ppo.Objective(sweep, base, _trials_dir(cfg, run_dir))
    return {"start": _ppo_start(sweep, base), "objective": objective, "scenarios": "tuning",
            "write_best": functools.partial(_write_best_ppo, sweep, base)}


# ----------------------------------------------------------------------------- results


def _summarise(cfg: DictConfig, run_dir: Path, study, target: Mapping, elapsed_s: float, extra: Mapping) -> dict:
    """tune.json, the trial table and the best config file; the lines printed at the end."""
    from optuna.trial import TrialState

    csv_path, _ = st.write_table(study, run_dir)
    trials = study.get_trials(deepcopy=False)
    states = [t.state.name for t in trials]
    summary = {"study_name": study.study_name, "target": cfg.target, "trials": len(trials),
               "complete": states.count("COMPLETE"), "pruned": states.count("PRUNED"), "failed": states.count("FAIL"),
               "retried": sum(st.retry_of(t) is not None for t in trials), **extra,
               "elapsed_s": round(elapsed_s, 1), "scenarios": target["scenarios"], "wind": _wind(cfg),
               "start_value": trials[0].value if trials else None, "best_value": None}
    complete = [t for t in trials if t.state == TrialState.COMPLETE]
    if complete:
        best = study.best_trial
        summary.update({"best_value": best.value, "best_trial": best.number, "best_params": best.params,
                        "best_success_all": best.user_attrs.get("success_all"),
                        "best_settle_s": best.user_attrs.get("settle_s")})
        summary["best_file"] = str(target["write_best"](cfg, run_dir, study, best))
    (run_dir / "tune.json").write_text(json.dumps(summary, indent=2, default=str))
    print(_summary_text(summary, cfg, run_dir, csv_path))
    return summary


def _summary_text(summary: Mapping, cfg: DictConfig, run_dir: Path, csv_path: Path) -> str:
    lines = [f"{summary['trials']} trials in study '{summary['study_name']}': {summary['complete']} complete, "
             f"{summary['pruned']} pruned, {summary['failed']} failed ({summary['retried']} retried); table {csv_path}"]
    if summary["best_value"] is None:
        lines.append("no trial completed yet: no best config written")
    else:
        start = summary["start_value"]
        lines.append(f"best cost {summary['best_value']:.4f} (trial {summary['best_trial']}; start "
                     f"{'-' if start is None else f'{start:.4f}'}); all-channel success "
                     f"{summary['best_success_all']:.0%} on '{summary['scenarios']}' in {summary['wind']}")
        lines.append(f"wrote {summary['best_file']}")
    storage = st.shown(cfg.tune.storage) if cfg.tune.storage else run_dir / JOURNAL_NAME
    lines.append(f"study in {storage}  (optuna-dashboard {storage})")
    return "\n".join(lines)


def _wind(cfg: DictConfig) -> str:
    from fwexp.evaluate import wind_label

    return wind_label(cfg)


def _write_best_pid(base: Mapping, cfg: DictConfig, run_dir: Path, study, best) -> Path:
    path = run_dir / "best_pid.yaml"
    path.write_text(f"# Tuned by `python -m fwexp tune` on '{cfg.scenarios.name}' in {_wind(cfg)}; take it with\n"
                    f"#   python -m fwexp evaluate controller.file={path}\n"
                    + yaml.safe_dump(with_params(base, best.params)))
    return path


def _write_best_ppo(sweep: Mapping, base: Sequence[str], cfg: DictConfig, run_dir: Path, study, best) -> Path:
    """``best_ppo.yaml``: the winner's train overrides (the converter's, from its stored params)."""
    from fwexp.tuning import ppo

    path = run_dir / "best_ppo.yaml"
    content = {"study": study.study_name, "trial": best.number, "value": best.value,
               "success_all": best.user_attrs.get("success_all"), "settle_s": best.user_attrs.get("settle_s"),
               # as trials.md: what the trial trained, its budget rounded up to whole rollouts
               "tuned_at_timesteps": best.user_attrs.get("timesteps"), "budget_timesteps": sweep["budget"]["timesteps"],
               "params": dict(best.params),
               "overrides": ppo.winner_overrides(base, sweep, best.params)}
    path.write_text(f"# Best trial of `python -m fwexp tune target=ppo`; train it at the full budget with\n"
                    f"#   python -m fwexp train overrides_file={path.resolve()}\n"
                    + yaml.safe_dump(content, sort_keys=False))
    return path


def _controller(controller_cfg: dict, env):
    """A trial's PID for :func:`rollout.fly_many` (module level: it pickles)."""
    from fwexp.controllers import build_controller

    return build_controller(controller_cfg, env)
