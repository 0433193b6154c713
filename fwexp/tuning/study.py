"""Optuna storages, study creation, heartbeats, worker processes and the trial table: the
parts of ``python -m fwexp tune`` that do not depend on what is tuned.

Storages: a journal file (the default) serves the processes of one machine; it has no
heartbeat, so a trial of a killed process stays RUNNING. An RDB URL
(``postgresql+psycopg2://...``) serves many machines, with heartbeats: a trial whose worker
stopped beating for ``tune.grace_s`` is marked FAIL by the next worker that starts a trial and
queued again as a copy (system attrs ``failed_trial``, ``retry_history``).

Optuna and SQLAlchemy are imported in the functions that use them: at the top they would add
half a second to the start of every command (the CLI imports each command's machinery).
"""
from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Mapping, Sequence

from fwexp.tuning import TuneError

JOURNAL_NAME = "study.journal"
PRUNERS = ("none", "median", "halving")
FINISHED = ("COMPLETE", "PRUNED")  # the states that count towards the trial budget


class StudyError(TuneError):
    pass


# ----------------------------------------------------------------------------- storage


def is_rdb(storage: str | None) -> bool:
    return bool(storage) and "://" in storage and not is_grpc(storage)


def is_grpc(storage: str | None) -> bool:
    """``grpc://host:port``: Optuna's storage proxy in front of one RDB, for very many workers."""
    return bool(storage) and storage.startswith("grpc://")


def shown(storage: str) -> str:
    """A storage as printed: an RDB URL's password masked."""
    if not is_rdb(storage):
        return storage
    from sqlalchemy.engine import make_url

    return make_url(storage).render_as_string(hide_password=True)


def check_storage(storage: str | None) -> None:
    """Refuse, before anything runs, a storage that cannot be opened: a journal whose folder does
    not exist or cannot be written (never created for the user), a file that is not a journal
    (Optuna would append to it and damage it), an RDB URL that cannot be connected to."""
    if not storage:
        return
    if is_grpc(storage):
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
    import sqlalchemy  # late: as optuna (the module docstring)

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


def open_storage(storage: str | None, run_dir: Path, heartbeat: Mapping | None = None):
    """A journal file (default: ``run_dir/study.journal``) or an RDB storage with heartbeats.

    :param heartbeat: ``{"interval_s", "grace_s", "retries"}``; RDB only (None: no heartbeat).
    """
    import warnings

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # heartbeats and their retry callback are "experimental" since Optuna 2.8: stable in use, noisy in logs
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    if is_rdb(storage):
        return _rdb(storage, heartbeat)
    if is_grpc(storage):
        from optuna.storages import GrpcStorageProxy

        host, _, port = storage[len("grpc://"):].rstrip("/").rpartition(":")
        return GrpcStorageProxy(host=host or "localhost", port=int(port or 13000))
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    path = Path(storage).expanduser() if storage else run_dir / JOURNAL_NAME
    return JournalStorage(JournalFileBackend(str(path)))


def _rdb(url: str, heartbeat: Mapping | None, attempts: int = 5):
    """RDBStorage; workers starting together may race on creating the tables: try again."""
    import sqlalchemy.exc
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    kwargs = {}
    if heartbeat and heartbeat.get("interval_s"):
        kwargs = {"heartbeat_interval": int(heartbeat["interval_s"]), "grace_period": int(heartbeat["grace_s"]),
                  "heartbeat_stale_trial_callback": RetryHeartbeatStaleTrialCallback(max_retry=heartbeat["retries"])}
    engine = {"pool_pre_ping": True} if not url.startswith("sqlite") else {}  # a long trial outlives idle connections
    for attempt in range(attempts):
        try:
            return RDBStorage(url, engine_kwargs=engine, **kwargs)
        except sqlalchemy.exc.SQLAlchemyError:
            if attempt == attempts - 1:
                raise
            time.sleep(0.5 * (attempt + 1))


def has_heartbeat(storage) -> bool:
    from optuna.storages._heartbeat import is_heartbeat_enabled

    return is_heartbeat_enabled(storage)


def check_processes(storage: str | None, processes: int) -> None:
    """SQLite locks the whole file per write: several writers time out; refuse before running."""
    if processes > 1 and storage and storage.startswith("sqlite"):
        raise StudyError(f"tune.processes={processes}: SQLite cannot serve several workers; use the journal "
                         f"(default) on one machine or postgresql+psycopg2://... on many")


# ----------------------------------------------------------------------------- study


def create_or_load(name: str, storage) -> tuple:
    """``(study, created)``: the study is created by exactly one of the workers starting together
    (``load_if_exists`` alone can race on an RDB), which alone enqueues the starting trial."""
    import optuna
    from optuna.exceptions import DuplicatedStudyError

    try:
        return optuna.create_study(study_name=name, storage=storage, direction="minimize"), True
    except DuplicatedStudyError:
        return optuna.load_study(study_name=name, storage=storage), False


def sampler(seed: int, trials_so_far: int):
    """TPE seeded from ``tune.seed`` and the study's size, so a resumed study does not draw the
    first session's values again; the constant liar keeps parallel workers from sampling the
    same point while the others' trials run."""
    import optuna

    return optuna.samplers.TPESampler(seed=int(seed) + trials_so_far, constant_liar=True)


def pruner(name: str, warmup_steps: int = 0):
    """``median`` (after 3 finished trials, prune below the median of the same timestep, from
    ``warmup_steps`` on) or ``halving`` (asynchronous successive halving, rungs from the first
    report), or ``none``."""
    import optuna

    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=3, n_warmup_steps=int(warmup_steps))
    if name == "halving":
        return optuna.pruners.SuccessiveHalvingPruner()
    if name == "none":
        return optuna.pruners.NopPruner()
    raise StudyError(f"tune.pruner: unknown '{name}' (allowed: {', '.join(PRUNERS)})")


def finished(study) -> int:
    return sum(t.state.name in FINISHED for t in study.get_trials(deepcopy=False))


def worker_label() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def work(study, objective: Callable, total: int, heartbeat: bool, poll_s: float = 1.0) -> None:
    """Run trials until ``total`` trials of the study are COMPLETE or PRUNED (counted over every
    worker; a FAIL does not count, its retry does). Several workers ending together may
    overshoot by one trial each. With heartbeats, a worker then waits for the others' running
    trials: each either ends or goes stale and comes back queued, and is run here."""
    from optuna.study import MaxTrialsCallback
    from optuna.trial import TrialState

    budget = MaxTrialsCallback(total, states=(TrialState.COMPLETE, TrialState.PRUNED))
    if finished(study) < total:
        study.optimize(objective, callbacks=[budget], gc_after_trial=True)
    while heartbeat:
        from optuna.storages import fail_stale_trials

        fail_stale_trials(study)
        states = [t.state for t in study.get_trials(deepcopy=False)]
        waiting = states.count(TrialState.WAITING)
        if waiting:
            study.optimize(objective, n_trials=waiting, gc_after_trial=True)
        elif TrialState.RUNNING in states:
            time.sleep(poll_s)
        else:
            return


def retry_of(trial) -> int | None:
    """The number of the failed trial this one re-runs (Optuna's retry callback), or None."""
    return trial.system_attrs.get("failed_trial")


# ----------------------------------------------------------------------------- local workers


def start_workers(overrides: Sequence[str], count: int, run_dir: Path, extra: Callable[[int], list[str]]) -> list:
    """``count`` more ``python -m fwexp tune`` processes joining this study, each with its own
    run dir ``run_dir/workers/<i>`` and log ``worker.log`` there; ``extra(i)`` adds overrides."""
    procs = []
    for i in range(1, count + 1):
        folder = run_dir / "workers" / str(i)
        folder.mkdir(parents=True, exist_ok=True)
        argv = [sys.executable, "-m", "fwexp", "tune", *overrides, *extra(i), f"hydra.run.dir={folder}"]
        log = open(folder / "worker.log", "w")
        procs.append((subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL), log))
    return procs


def wait_workers(procs: list) -> list[int]:
    """Wait for every worker; their exit codes."""
    codes = []
    for proc, log in procs:
        codes.append(proc.wait())
        log.close()
    return codes


# ----------------------------------------------------------------------------- the trial table


def trial_rows(study) -> list[dict]:
    """One row per trial: number, state, value, success, settle_s, retry_of, worker, params."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        rows.append({"number": t.number, "state": t.state.name,
                     "value": t.value if t.value is not None else "",
                     "success": _attr(t, "success_all"), "settle_s": _attr(t, "settle_s"),
                     "timesteps": _attr(t, "timesteps"), "retry_of": "" if retry_of(t) is None else retry_of(t),
                     "worker": t.user_attrs.get("worker", ""), "note": t.user_attrs.get("note", ""),
                     **{f"param:{k}": v for k, v in t.params.items()}})
    return rows


def _attr(trial, key: str):
    value = trial.user_attrs.get(key)
    return "" if value is None else value


def write_table(study, run_dir: Path) -> tuple[Path, Path]:
    """``trials.csv`` and ``trials.md`` in ``run_dir``: every trial of the study."""
    rows = trial_rows(study)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    csv_path, md_path = run_dir / "trials.csv", run_dir / "trials.md"
    with open(csv_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| " + " | ".join(fields) + " |", "|" + "---|" * len(fields)]
    lines += ["| " + " | ".join(_cell(r.get(k, "")) for k in fields) + " |" for r in rows]
    trained = any(r["timesteps"] != "" for r in rows)  # ppo: the budget was rounded up to whole rollouts
    note = "`timesteps`: what each trial trained, its budget rounded up to whole rollouts (n_steps × n_envs).\n\n"
    md_path.write_text(f"# Trials of study '{study.study_name}'\n\n" + (note if trained else "") + "\n".join(lines) + "\n")
    return csv_path, md_path


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (dict, list)):
        return json.dumps(value)
    return str(value)
