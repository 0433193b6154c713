"""The commands as a user types them: ``python -m fwexp ...`` from a folder outside the
repository, on the default paths (no ``hydra.run.dir``/``hydra.sweep.dir``): where the files
land, what is printed, and the one-line errors."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

QUICK_EVAL = ["scenarios=paper_steps", "eval.episodes=1", "eval.plots=0", "eval.workers=1", "eval.progress=false"]


def fwexp(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    """``python -m fwexp ARGS`` run in ``cwd`` by this venv's Python, as a user would."""
    return subprocess.run([sys.executable, "-m", "fwexp", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def only(paths) -> Path:
    paths = list(paths)
    assert len(paths) == 1, paths
    return paths[0]


def test_a_single_run_goes_under_outputs_of_its_command_and_prints_its_run_dir(tmp_path):
    done = fwexp(tmp_path, "evaluate", *QUICK_EVAL)
    assert done.returncode == 0, done.stderr
    run = only(tmp_path.glob("outputs/evaluate/*/*/metrics.json")).parent
    assert f"run dir: {run}" in done.stdout.splitlines()
    assert [p.name for p in tmp_path.iterdir()] == ["outputs"] and (run / "evaluate.log").is_file()


@pytest.fixture(scope="module")
def wind_multirun(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("user")
    done = fwexp(cwd, "evaluate", "-m", "wind=calm,severe", *QUICK_EVAL)
    assert done.returncode == 0, done.stderr
    return cwd


def test_a_multirun_writes_its_cells_under_multirun_of_its_command(wind_multirun):
    sweep = only(wind_multirun.glob("multirun/evaluate/*/*"))
    assert sorted(p.parent.name for p in sweep.glob("*/metrics.json")) == ["wind-calm", "wind-severe"]
    assert json.loads((sweep / "wind-severe" / "metrics.json").read_text())["wind"] == "severe"
    assert not (wind_multirun / "outputs").exists()


def test_the_flag_may_come_last(tmp_path):
    done = fwexp(tmp_path, "evaluate", "wind=light", *QUICK_EVAL, "-m")
    assert done.returncode == 0, done.stderr
    only(tmp_path.glob("multirun/evaluate/*/*/0/metrics.json"))  # a sweep of nothing: the cell is its job number


def test_report_takes_one_dir_without_brackets(wind_multirun):
    done = fwexp(wind_multirun, "report", "runs=multirun/evaluate")
    assert done.returncode == 0, done.stderr
    report = only(wind_multirun.glob("outputs/report/*/*/report.md"))
    assert f"report: {report}" in done.stdout and "severe" in report.read_text()


def test_help_names_the_command_and_its_defaults(tmp_path):
    done = fwexp(tmp_path, "train", "--help")
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.splitlines()[:2]
    assert first.startswith("fwexp train: ") and "usage: python -m fwexp train" in second
    assert "powered by Hydra" not in done.stdout and "cli" not in first
    assert "μ shrinking on airspeed" in first  # the default reward (curriculum_airspeed); reward=shaped holds μ fixed
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("command", ["report", "export", "evaluate", "envelope", "tune", "bench"])
def test_every_commands_help_shows_even_where_a_run_needs_a_key_set(tmp_path, command):
    """report needs runs=, export a run dir: their --help shows anyway, and nothing is written."""
    done = fwexp(tmp_path, command, "--help")
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.splitlines()[:2]
    assert first.startswith(f"fwexp {command}: ") and f"usage: python -m fwexp {command}" in second
    assert not done.stderr and not list(tmp_path.iterdir())


def test_envelope_prints_its_run_dir(tmp_path):
    done = fwexp(tmp_path, "envelope", "envelope.scenarios=[]", "envelope.bank_deg=[]")
    assert done.returncode == 0, done.stderr
    run = only(tmp_path.glob("outputs/envelope/*/*/envelope.json")).parent
    assert f"run dir: {run} (envelope.json, envelope.png)" in done.stdout.splitlines()


def test_a_train_run_goes_under_outputs_train_where_tensorboard_looks(tmp_path):
    """``tensorboard --logdir outputs/train`` (the README) finds the run's events."""
    done = fwexp(tmp_path, "train", "algo.n_envs=1", "algo.ppo.n_steps=256", "algo.ppo.batch_size=64",
                 "algo.ppo.n_epochs=1", "task.episode_s=2", "train.timesteps=256", "train.eval.every_steps=0",
                 "train.final_eval.episodes=1", "train.final_eval.compare=[]", "train.final_eval.plots=0",
                 "train.progress=false")
    assert done.returncode == 0, done.stderr
    run = only(tmp_path.glob("outputs/train/*/*/model.zip")).parent
    from tensorboard.backend.event_processing.event_multiplexer import EventMultiplexer

    found = EventMultiplexer().AddRunsFromDirectory(str(tmp_path / "outputs" / "train")).Runs()
    assert str(run.relative_to(tmp_path / "outputs" / "train") / "tb") in found
    assert f"tensorboard --logdir {run / 'tb'}" in done.stdout
    assert "best checkpoint: none (no periodic evaluation ran)" in done.stdout


def test_a_ppo_study_takes_its_trial_budget_from_the_command_line(tiny_ppo_sweep, tmp_path):
    """``tune.trial_budget.*`` over the sweep file's budget; best_ppo.yaml and trials.md agree on
    what the winner trained (the budget rounded up to whole rollouts)."""
    sweep = yaml.safe_load(tiny_ppo_sweep.read_text())
    sweep["budget"] = {"timesteps": 100000, "eval_every_steps": 25000, "eval_episodes": 6}  # too long for a test
    tiny_ppo_sweep.write_text(yaml.safe_dump(sweep, sort_keys=False))
    done = fwexp(tmp_path, "tune", "target=ppo", "wind=calm", f"tune.space={tiny_ppo_sweep}", "tune.trials=1",
                 "tune.trial_budget.timesteps=300", "tune.trial_budget.eval_every_steps=256",
                 "tune.trial_budget.eval_episodes=1")
    assert done.returncode == 0, done.stderr
    run = only(tmp_path.glob("outputs/tune/*/*/best_ppo.yaml")).parent
    best = yaml.safe_load((run / "best_ppo.yaml").read_text())
    assert best["budget_timesteps"] == 300 and best["tuned_at_timesteps"] == 512  # two rollouts of 256
    table = (run / "trials.md").read_text()
    assert "| 0 | COMPLETE |" in table and " | 512 | " in table and "rounded up to whole rollouts" in table


def _evaluate_run(cwd: Path) -> Path:
    done = fwexp(cwd, "evaluate", *QUICK_EVAL)
    assert done.returncode == 0, done.stderr
    return only(cwd.glob("outputs/evaluate/*/*/metrics.json")).parent


BAD = [  # (argv; a file the test writes first, or None; what the one line says)
    (["evaluate", "eval.episode=5"], None, "eval.episode: Key 'episode' not in 'EvalOptions'; did you mean `eval.episodes`?"),
    (["train", "algo.ppo.n_step=5"], None, "algo.ppo.n_step: Key 'n_step' is not in struct; did you mean `algo.ppo.n_steps`?"),
    (["evaluate", "evall.episodes=5"], None, "Key 'evall' not in 'EvaluateConfig'; did you mean `eval.episodes`?"),
    (["evaluate", "eval.scenario_file=flights.json"], b'{"scenarios": [\xff]}',
     "flights.json: not UTF-8 text (byte 0xff at offset 15)"),
    (["tune", "target=ppo", "tune.trial_budget.timesteps=0"], None, "tune.trial_budget.timesteps must be >= 1 or null (got 0)"),
]


@pytest.mark.parametrize("argv,content,expected", BAD, ids=[" ".join(a) for a, _, _ in BAD])
def test_bad_input_from_a_users_folder_is_one_line_and_exit_2(tmp_path, argv, content, expected):
    if content is not None:
        (tmp_path / "flights.json").write_bytes(content)
    done = fwexp(tmp_path, *argv)
    assert done.returncode == 2 and done.stderr.strip() == f"fwexp: error: {argv[0]}: {expected}", done.stderr
    assert not (tmp_path / "outputs").exists() and not (tmp_path / "multirun").exists()


def test_exporting_an_evaluate_run_says_what_it_is(tmp_path):
    run = _evaluate_run(tmp_path)
    done = fwexp(tmp_path, "export", str(run.relative_to(tmp_path)))
    assert done.returncode == 2
    assert done.stderr.strip() == (f"fwexp: error: export: export.run: {run.relative_to(tmp_path)} is not a train run "
                                   f"dir (an evaluate run, by its .hydra/hydra.yaml)"), done.stderr
    assert not (tmp_path / "outputs" / "export").exists()
