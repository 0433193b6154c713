"""Two tuning workers on one PostgreSQL study: one is killed mid-trial, the other retries its
trial and the study ends with every requested trial COMPLETE or PRUNED (target=pid and ppo).

.ci/run starts PostgreSQL on loopback and sets FWEXP_TEST_POSTGRES_URL; without a reachable
server the test skips and says why.
"""
import os
import signal
import subprocess
import sys
import time
import uuid

import pytest
from fwexp.resources import DATA_DIR as REPO_DIR

URL = os.environ.get("FWEXP_TEST_POSTGRES_URL")


def _unreachable(url) -> str | None:
    if not url:
        return "FWEXP_TEST_POSTGRES_URL is not set (.ci/run starts PostgreSQL on loopback and sets it)"
    try:
        import sqlalchemy

        engine = sqlalchemy.create_engine(url)
        with engine.connect():
            pass
        engine.dispose()
    except Exception as exc:  # no driver, no server, bad credentials
        return f"PostgreSQL at {url.split('@')[-1]} cannot be reached ({str(exc).splitlines()[0]})"
    return None


REASON = _unreachable(URL)
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")


def start_worker(argv, folder, seed):
    env = {**os.environ, "PYTHONPATH": str(REPO_DIR)}
    log = open(folder.parent / f"{folder.name}.log", "w")
    cmd = [sys.executable, "-m", "fwexp", "tune", *argv, f"tune.seed={seed}", f"hydra.run.dir={folder}"]
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, cwd=REPO_DIR)


def running_trial_of(study_name, pid, timeout_s=60.0):
    """The number of a trial worker ``pid`` is running, once it runs one."""
    import optuna

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            study = optuna.load_study(study_name=study_name, storage=URL)
        except KeyError:  # not created yet
            time.sleep(0.2)
            continue
        for t in study.get_trials(deepcopy=False):
            if t.state.name == "RUNNING" and str(t.user_attrs.get("worker", "")).endswith(f":{pid}"):
                return t.number
        time.sleep(0.1)
    raise AssertionError(f"worker {pid} ran no trial within {timeout_s} s")


@pytest.mark.parametrize("target", ["pid", "ppo"])
def test_a_killed_worker_loses_nothing(tmp_path, target, tiny_ppo_sweep):
    import optuna

    name = f"test_{target}_{uuid.uuid4().hex[:8]}"
    trials = 2
    argv = [f"target={target}", f"tune.storage={URL}", f"tune.study_name={name}", f"tune.study_trials={trials}",
            "tune.heartbeat_s=1", "tune.grace_s=3", "tune.retries=2", "wind=calm"]
    if target == "pid":
        argv += ["tune.episodes=3", "tune.workers=1"]
    else:
        argv += [f"tune.space={tiny_ppo_sweep}"]
    victim = start_worker(argv, tmp_path / "victim", seed=0)
    survivor = start_worker(argv, tmp_path / "survivor", seed=1)
    try:
        killed = running_trial_of(name, victim.pid)
        victim.send_signal(signal.SIGKILL)
        victim.wait(10)
        assert survivor.wait(120) == 0, (tmp_path / "survivor.log").read_text()[-3000:]
    finally:
        for proc in (victim, survivor):
            if proc.poll() is None:
                proc.kill()
    study = optuna.load_study(study_name=name, storage=URL)
    states = {t.number: t.state.name for t in study.trials}
    assert sum(s in ("COMPLETE", "PRUNED") for s in states.values()) >= trials, states
    assert set(states.values()) <= {"COMPLETE", "PRUNED", "FAIL"}, states  # nothing left running or queued
    assert states[killed] == "FAIL", states
    retries = [t for t in study.trials if t.system_attrs.get("failed_trial") == killed]
    assert len(retries) == 1 and retries[0].state.name in ("COMPLETE", "PRUNED"), states
    assert retries[0].params == study.trials[killed].params  # the same trial, run again
    table = (tmp_path / "survivor" / "trials.csv").read_text()
    assert f"\n{retries[0].number},{retries[0].state.name}," in table
