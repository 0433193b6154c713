"""Bad input on the command line: one line naming the key or file, exit 2, no run dir, nothing lost."""
import subprocess
import sys
from pathlib import Path

import pytest

from fwexp.cli import main

CASES = [  # (argv, what the one line must say)
    (["evaluate", "eval.compare=[nosuch]"], "eval.compare: unknown controller 'nosuch'"),
    (["evaluate", "eval.compare=[ppo]"], "eval.compare: ppo: controller.checkpoint"),
    (["evaluate", "eval.seed=-1"], "eval.seed must be an integer >= 0 (got -1)"),
    (["evaluate", "+eval.episods=3"], "eval.episods: unknown key 'episods' (did you mean `eval.episodes`?"),
    (["evaluate", "eval.episods=3"], "eval.episods: Key 'episods' not in 'EvalOptions'; did you mean `eval.episodes`?"),
    (["evaluate", "eval.compare=nosuch"], "eval.compare: unknown controller 'nosuch'"),  # one name: a list of one
    (["evaluate", "+task.foo=3"], "task.foo: unknown key 'foo'"),
    (["train", "+experiment=model_free", "algo.caps.weights={aileron: 0.3}"],  # a map merges into the recipe's
     "algo.caps.weights.aileron: Key 'aileron' is not in struct; did you mean `+algo.caps.weights.aileron=<value>`?"),
    (["evaluate", "eval.scenario_file=/nonexistent/flights.json"], "/nonexistent/flights.json"),
    (["evaluate", "controller.file=/nonexistent/best.yaml"], "controller.file"),
    (["evaluate", "reward.mu.roll=inf"], "reward.mu.roll must be finite"),
    (["evaluate", "reward.lam.pitch=nan"], "reward.lam.pitch must be finite"),
    (["evaluate", "reward.smoothness.weights={rudder: 1}"], "reward.smoothness.weights.rudder: not a channel of this aircraft"),
    (["evaluate", "reward.smoothness.weights={throttle: -1}"], "reward.smoothness.weights.throttle must be finite and >= 0"),
    (["evaluate", "task.control_hz=0"], "task.control_hz"),
    (["evaluate", "task.control_hz=-100"], "task.control_hz"),
    (["evaluate", "task.sim_hz=0"], "task.sim_hz"),
    (["evaluate", "task.altitude_m=-5"], "task.altitude_m"),
    (["evaluate", "task.features=[]"], "task.features"),
    (["evaluate", "task.history=0"], "task.history"),
    (["tune", "tune.storage=/nonexistent/dir/x.journal"], "tune.storage: folder /nonexistent/dir does not exist"),
    (["tune", "tune.storage=sqlite:////nonexistent/x.db"], "tune.storage: folder /nonexistent does not exist"),
    (["tune", "tune.weights.roll=nan"], "tune.weights.roll must be finite"),
    (["tune", "tune.weights.failure=-1"], "tune.weights.failure must be >= 0"),
    (["tune", "tune.eval_seed=-3"], "tune.eval_seed must be an integer >= 0"),
    (["tune", "tune.trials=0"], "tune.trials must be >= 1"),
    (["tune", "eval.episodes=3"], "eval"),  # tune has no eval section: its own keys are tune.*
    (["report", "runs=[/nonexistent]"], "runs: '/nonexistent' does not exist"),
    (["report"], "runs: no metrics.json"),
    (["bench", "seed=-1"], "seed must be an integer >= 0"),
    (["train", "wind=typhoon", "--help"], "unknown wind 'typhoon'"),  # help composes what it is given
]


@pytest.mark.parametrize("argv,expected", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_no_run_dir(argv, expected, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2  # as typed: the default run dir, which must not be made
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"fwexp: error: {argv[0]}: ") and expected in err, err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("content,expected", [
    ("[1, 2\n", "is not valid YAML (while parsing a flow sequence)"),  # a YAML typo
    ("import os\nx = {'a': 1}\n", "is not valid YAML"),  # a Python file given by mistake
    (b"\x80\x81\xfe", "is not a text file"),  # a binary file
    ("- 1\n- 2\n", "must hold a mapping of controller keys"),
], ids=["typo", "python", "binary", "a-list"])
def test_a_controller_file_that_is_not_a_controller_is_named(content, expected, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "policy.yaml"
    bad.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert main(["evaluate", f"controller.file={bad}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"fwexp: error: evaluate: controller.file: {bad} {expected}" in err, err
    assert [p.name for p in tmp_path.iterdir()] == ["policy.yaml"]


def test_bench_eval_names_a_policy_file_that_is_not_yaml(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "typo.yaml").write_text("[1, 2\n")
    assert main(["bench", "eval", "bench.eval.policy=typo.yaml"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "fwexp: error: bench: bench.eval.policy: typo.yaml is not valid YAML (while parsing a flow sequence)"
    assert [p.name for p in tmp_path.iterdir()] == ["typo.yaml"]


def test_a_controller_file_under_home_is_read(tmp_path, monkeypatch):
    from fwexp.controllers import load_file

    monkeypatch.setenv("HOME", str(tmp_path))
    (tmp_path / "best.yaml").write_text("type: pid\n")
    assert load_file("~/best.yaml") == {"type": "pid"}


def test_an_empty_controller_file_is_refused_not_read_as_the_default_pid(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "controller.file="]) == 2
    assert "controller.file: empty" in capsys.readouterr().err and not list(tmp_path.iterdir())


def test_a_journal_folder_is_never_created_and_a_users_file_never_touched(tmp_path, capsys):
    mine = tmp_path / "notes.txt"
    mine.write_text("my notes\n")
    assert main(["tune", f"tune.storage={mine}", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    assert mine.read_text() == "my notes\n" and "not an Optuna journal" in capsys.readouterr().err
    assert main(["tune", f"tune.storage={tmp_path / 'new' / 'x.journal'}", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    assert not (tmp_path / "new").exists()


def test_a_run_flown_with_a_controller_file_is_labelled_by_it(tmp_path):
    gains = tmp_path / "best_pid.yaml"
    gains.write_text("gains: {default: {roll: {tc_s: 0.35}}}\n")
    argv = ["evaluate", f"controller.file={gains}", "scenarios=paper_steps", "eval.episodes=1", "eval.plots=0",
            "eval.workers=1", "eval.progress=false", f"hydra.run.dir={tmp_path / 'run'}"]
    assert main(argv) == 0
    import json

    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["controller"] == "pid+best_pid"


def test_compare_takes_an_option_with_a_defaults_list(tmp_path):
    argv = ["evaluate", "eval.compare=[pid_tuned]", "scenarios=paper_steps", "eval.episodes=1", "eval.plots=1",
            "eval.workers=1", "eval.progress=false", f"hydra.run.dir={tmp_path / 'run'}"]
    assert main(argv) == 0
    assert (tmp_path / "run" / "compare" / "pid_tuned" / "metrics.json").is_file()


def test_a_closed_stdout_loses_no_file(tmp_path):
    """``fwexp evaluate | head -1``: the reader goes away; the run still writes everything, quietly."""
    argv = [sys.executable, "-m", "fwexp", "evaluate", "scenarios=paper_steps", "eval.episodes=1", "eval.plots=1",
            "eval.workers=1", "eval.progress=false", f"hydra.run.dir={tmp_path / 'run'}"]
    cmd = " ".join(f"'{a}'" for a in argv) + " | head -c 1 > /dev/null"
    run = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True, timeout=300,
                         cwd=Path(__file__).resolve().parent.parent)
    assert "Traceback" not in run.stderr and "BrokenPipe" not in run.stderr, run.stderr
    assert (tmp_path / "run" / "metrics.json").is_file() and list((tmp_path / "run" / "plots").glob("*.png"))


def test_a_tuned_pid_file_over_pid_tuned_keeps_both_names(tmp_path):
    """A file of the option's own type is named option+file, never the bare type (``pid``)."""
    import json

    from fwexp.commands.evaluate import _label

    gains = tmp_path / "best_pid.yaml"
    gains.write_text("type: pid\ngains: {default: {roll: {tc_s: 0.35}}}\n")
    argv = ["evaluate", "controller=pid_tuned", f"controller.file={gains}", "scenarios=paper_steps",
            "eval.episodes=1", "eval.plots=0", "eval.workers=1", "eval.progress=false",
            f"hydra.run.dir={tmp_path / 'run'}"]
    assert main(argv) == 0
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["controller"] == "pid_tuned+best_pid"
    policy = tmp_path / "policy.yaml"
    policy.write_text("type: ppo\ncheckpoint: model.zip\n")
    assert _label({"type": "pid", "file": str(policy)}) in ("ppo",)  # a trained policy: its own type
