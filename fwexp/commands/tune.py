"""``python -m fwexp tune target=pid|ppo``: Optuna tunes the PID gains or the PPO hyperparameters.

One mechanism for both targets (fwexp/tuning/): a search space as data (``sweeps/<target>.yaml``),
a study in a storage (a journal file in the run dir by default, or ``tune.storage``: a journal
path or an RDB URL), resumed when a study of that name exists, the starting config enqueued as
trial 0, ``tune.processes`` local workers and any number of other machines on one study, and a
trial table. ``pid``: each trial flies the tuning set (never ``steps``) and is scored by
:func:`fwexp.tuning.pid.cost`. ``ppo``: each trial is a short ``train`` run, pruned on its periodic evaluations
(fwexp/tuning/ppo.py). The journal has no heartbeat (one machine); PostgreSQL
(``postgresql+psycopg2://``) has, and serves many: a killed worker's trial is retried.
"""
from __future__ import annotations

import functools
import json
import time
from pathlib import Path
from typing import Mapping

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.eval import outputs, rollout
from fwexp.eval.scenarios import load_set
from fwexp.tuning import TuneError, pid, ppo
from fwexp.tuning import study as st

TARGETS = ("pid", "ppo")


def check(cfg: DictConfig, env) -> None:
    """A bad target, count, weight, storage, worker setting or search space fails in one line; the
    starting trial's controller (pid, in the precheck's env) or train config (ppo) is built."""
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
    st.check_storage(t.storage)
    st.check_processes(t.storage, int(t.processes))
    pid.check_weights(t.weights)
    if cfg.target == "pid":
        pid.check_start(pid.load_space(t.space), OmegaConf.to_container(cfg.controller, resolve=True), env)
    else:
        config.require_counts(t.trial_budget, "tune.trial_budget", dict.fromkeys(ppo.BUDGET_KEYS, True))
        ppo.check_start(_ppo_sweep(cfg))


def _ppo_sweep(cfg: DictConfig) -> dict:
    return ppo.load(cfg.tune.space, OmegaConf.to_container(cfg.tune.trial_budget))


def run(cfg: DictConfig, run_dir: Path) -> dict:
    """Run trials into the study (this invocation: ``tune.trials`` more, or up to
    ``tune.study_trials`` in all); write the best config, tune.json and trials.csv/.md in ``run_dir``."""
    started_s = time.perf_counter()
    t = cfg.tune
    launch = {"overrides": _launch_overrides(), "choices": config.hydra_choices()}  # before anything composes
    storage = st.open_storage(t.storage, run_dir, _heartbeat(t) if st.is_rdb(t.storage) else None)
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


def _launch_overrides() -> list[str]:
    """This run's command-line overrides (empty outside a Hydra run)."""
    return list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []


LOCAL_KEYS = ("tune.processes", "tune.storage", "tune.study_trials", "tune.seed", "tune.trials_dir")


def _start_local_workers(cfg: DictConfig, run_dir: Path, launch: Mapping, total: int) -> list:
    """``tune.processes - 1`` more processes on this study (this one is the first)."""
    t = cfg.tune
    extra = int(t.processes) - 1
    if extra < 1:
        return []
    storage = t.storage or str(run_dir / st.JOURNAL_NAME)
    kept = [o for o in launch["overrides"] if o.lstrip("+~").partition("=")[0] not in LOCAL_KEYS]

    def local(i: int) -> list[str]:
        return ["tune.processes=1", f"tune.storage={storage}", f"tune.study_trials={total}",
                f"tune.seed={int(t.seed) + i}", f"tune.trials_dir={_trials_dir(cfg, run_dir)}"]

    print(f"started {extra} more worker process(es) on this study; logs in {run_dir / 'workers'}")
    return st.start_workers(kept, extra, run_dir, local)


def _trials_dir(cfg: DictConfig, run_dir: Path) -> Path:
    return Path(cfg.tune.trials_dir).expanduser().resolve() if cfg.tune.trials_dir else run_dir / "trials"


def _wind(cfg: DictConfig) -> str:
    return outputs.wind_label(cfg.wind, config.hydra_choices())


def _pid_target(cfg: DictConfig, run_dir: Path, launch: Mapping) -> dict:
    """The PID objective: the tuning flights of each trial's gains (:class:`fwexp.tuning.pid.Objective`)."""
    space = pid.load_space(cfg.tune.space)
    base = OmegaConf.to_container(cfg.controller, resolve=True)
    name, flights = load_set(cfg.scenarios, cfg.aircraft.airspeed_mps, episodes=cfg.tune.episodes)
    objective = pid.Objective(space, base, config.env_kwargs(cfg), flights, dict(cfg.tune.weights),
                              cfg.tune.workers or rollout.default_workers(), int(cfg.tune.eval_seed))
    write = (lambda study, best: pid.write_best(base, run_dir / "best_pid.yaml", cfg.scenarios.name, _wind(cfg), best))
    return {"start": pid.current_params(base, space), "objective": objective, "scenarios": name, "write_best": write}


def _ppo_target(cfg: DictConfig, run_dir: Path, launch: Mapping) -> dict:
    """The PPO objective: each trial a short training in ``<trials dir>/<number>/``."""
    sweep = _ppo_sweep(cfg)
    choices = launch["choices"]
    base = [f"{group}={choices[group]}" for group in ("aircraft", "wind") if choices.get(group)]
    objective = ppo.Objective(sweep, base, _trials_dir(cfg, run_dir))
    return {"start": ppo.start_params(sweep, base), "objective": objective, "scenarios": "tuning",
            "write_best": functools.partial(ppo.write_best, sweep, base, run_dir / "best_ppo.yaml")}


def _summarise(cfg: DictConfig, run_dir: Path, study, target: Mapping, elapsed_s: float, extra: Mapping) -> dict:
    """tune.json, the trial table and the best config file; the lines printed at the end."""
    csv_path, _ = st.write_table(study, run_dir)
    trials = study.get_trials(deepcopy=False)
    states = [t.state.name for t in trials]
    summary = {"study_name": study.study_name, "target": cfg.target, "trials": len(trials),
               "complete": states.count("COMPLETE"), "pruned": states.count("PRUNED"), "failed": states.count("FAIL"),
               "retried": sum(st.retry_of(t) is not None for t in trials), **extra,
               "elapsed_s": round(elapsed_s, 1), "scenarios": target["scenarios"], "wind": _wind(cfg),
               "start_value": trials[0].value if trials else None, "best_value": None}
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    if complete:
        best = study.best_trial
        summary.update({"best_value": best.value, "best_trial": best.number, "best_params": best.params,
                        "best_success_all": best.user_attrs.get("success_all"),
                        "best_settle_s": best.user_attrs.get("settle_s")})
        summary["best_file"] = str(target["write_best"](study, best))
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
    storage = st.shown(cfg.tune.storage) if cfg.tune.storage else run_dir / st.JOURNAL_NAME
    lines.append(f"study in {storage}  (optuna-dashboard {storage})")
    return "\n".join(lines)
