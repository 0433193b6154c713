"""Optuna PID tuning: the objective, the search space, and short real studies."""
import json
import math

import pytest
import yaml

from fwexp.tuning import pid as tune
from fwexp.cli import main
from fwexp.resources import CONF_DIR

BASE = {"type": "pid", "gains": {"default": {"roll": {"tc_s": 0.4, "rate": {"p": 0.3}}}}}


def summary(rmse=(5.0, 5.0, 2.0), ok=True, cv=1.0):
    s = {f"rmse_{c}": r for c, r in zip(("roll", "pitch", "airspeed"), rmse)}
    return {**s, "success_all": ok, "control_variation": cv}


def test_cost_weighs_rmse_by_band_plus_failures_and_control_variation():
    w = {"roll": 1.0, "pitch": 1.0, "airspeed": 1.0, "control_variation": 0.1, "failure": 2.0}
    assert tune.cost([summary()], w) == pytest.approx(3.0 + 0.1)
    assert tune.cost([summary(), summary(ok=False)], w) == pytest.approx(3.0 + 0.1 + 1.0)
    assert tune.cost([summary(rmse=(10.0, 0.0, 0.0), cv=0.0)], w) == pytest.approx(2.0)
    assert tune.cost([summary(rmse=(math.nan, 0.0, 0.0), cv=0.0)], w) == pytest.approx(10.0)


def test_params_round_trip_through_dotted_keys():
    space = {"gains.default.roll.tc_s": {"low": 0.1, "high": 1.0}}
    assert tune.current_params(BASE, space) == {"gains.default.roll.tc_s": 0.4}
    new = tune.with_params(BASE, {"gains.default.roll.tc_s": 0.7})
    assert new["gains"]["default"]["roll"] == {"tc_s": 0.7, "rate": {"p": 0.3}}
    assert BASE["gains"]["default"]["roll"]["tc_s"] == 0.4  # the base is not modified


@pytest.mark.parametrize("params,message", [
    ({"a": {"low": 1.0, "high": 0.5}}, "low < high"),
    ({"a": {"low": 0.0, "high": 1.0, "log": True}}, "log range needs low > 0"),
    ({"a": {"high": 1.0}}, "needs {low, high"),
    ({}, "no 'params'"),
])
def test_bad_search_space_names_the_key(tmp_path, params, message):
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump({"params": params}))
    with pytest.raises(tune.TuneError, match=message):
        tune.load_space(path)


def test_search_key_must_exist_in_the_controller_config():
    with pytest.raises(tune.TuneError, match="gains.default.roll.tcs"):
        tune.check_keys({"gains.default.roll.tcs": {}}, BASE)


def tune_argv(tmp_path, *extra):
    return ["tune", "wind=calm", "tune.trials=2", "tune.episodes=2", "tune.workers=1",
            f"hydra.run.dir={tmp_path}", *extra]


def load_journal(path):
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    return optuna.load_study(study_name="pid", storage=JournalStorage(JournalFileBackend(str(path))))


def cost_of_evaluate_run(run_dir, weights):
    """``tune.cost`` recomputed from an ``evaluate`` run's episodes.csv (one row per scenario and channel)."""
    import csv

    rows = list(csv.DictReader((run_dir / "episodes.csv").open()))
    summaries = {}
    for row in rows:
        s = summaries.setdefault(row["scenario_index"], {"success_all": row["success_all"] == "1",
                                                         "control_variation": float(row["control_variation"])})
        s[f"rmse_{row['channel']}"] = float(row["rmse"]) if row["rmse"] else math.nan
    return tune.cost(list(summaries.values()), weights)


def test_a_short_study_writes_best_gains_and_resumes(tmp_path):
    first = tmp_path / "first"
    assert main(tune_argv(first)) == 0
    out = json.loads((first / "tune.json").read_text())
    study = load_journal(first / "study.journal")
    first_trials = [(t.params, t.value) for t in study.trials]  # a snapshot: the study object reads the journal anew
    hand_set = yaml.safe_load((CONF_DIR / "controller" / "pid.yaml").read_text())
    space = tune.load_space("sweeps/pid.yaml")
    assert study.trials[0].params == pytest.approx(tune.current_params(hand_set, space))  # trial 0 = the hand-set gains
    assert study.trials[1].params != study.trials[0].params  # the sampler moved
    assert out["trials"] == 2 and out["start_value"] == study.trials[0].value
    best = yaml.safe_load((first / "best_pid.yaml").read_text())
    assert best["type"] == "pid"
    for key, value in out["best_params"].items():
        node = best
        for part in key.split("."):
            node = node[part]
        assert node == pytest.approx(value)
    # the written gains, flown again by `evaluate` on the same flights and winds, cost what the study says
    check = tmp_path / "check"
    assert main(["evaluate", f"controller.file={first / 'best_pid.yaml'}", "scenarios=tuning", "wind=calm",
                 "eval.episodes=2", "eval.seed=0", "eval.workers=1", "eval.plots=0", "eval.progress=false",
                 f"hydra.run.dir={check}"]) == 0
    weights = yaml.safe_load((CONF_DIR / "tune.yaml").read_text())["tune"]["weights"]
    assert cost_of_evaluate_run(check, weights) == pytest.approx(out["best_value"], rel=1e-9)
    # resume: the same study gains trials, the first ones are kept as they were
    assert main(tune_argv(tmp_path / "again", f"tune.storage={first / 'study.journal'}")) == 0
    again = json.loads((tmp_path / "again" / "tune.json").read_text())
    resumed = load_journal(first / "study.journal")
    assert again["trials"] == 4 and again["start_value"] == out["start_value"]
    assert [(t.params, t.value) for t in resumed.trials[:2]] == first_trials
    assert len({json.dumps(t.params, sort_keys=True) for t in resumed.trials}) == 4  # new gains, not replays


def test_same_seed_same_study(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(tune_argv(a)) == 0 and main(tune_argv(b)) == 0
    ja, jb = (json.loads((d / "tune.json").read_text()) for d in (a, b))
    assert ja["best_params"] == jb["best_params"] and ja["best_value"] == jb["best_value"]


def test_sqlite_storage(tmp_path):
    url = f"sqlite:///{tmp_path / 'studies.db'}"
    assert main(tune_argv(tmp_path / "run", f"tune.storage={url}", "tune.trials=1")) == 0
    import optuna

    assert len(optuna.load_study(study_name="pid", storage=url).trials) == 1


@pytest.mark.parametrize("override,expected", [
    ("target=sac", "target: unknown 'sac' (allowed: pid, ppo)"),
    ("tune.trials=0", "tune.trials must be >= 1"),
    ("tune.space=nowhere.yaml", "tune.space: cannot read"),
])
def test_bad_tune_input_is_one_line(tmp_path, capsys, override, expected):
    assert main(tune_argv(tmp_path / "run", override)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err
    assert not (tmp_path / "run").exists()


def test_best_gains_file_is_taken_by_evaluate_with_one_override(tmp_path):
    run = tmp_path / "tune"
    assert main(tune_argv(run, "tune.trials=1")) == 0
    best = run / "best_pid.yaml"
    from fwexp.controllers import build_controller
    from fwexp.envs import AttitudeEnv

    env = AttitudeEnv()
    tuned = yaml.safe_load(best.read_text())
    tuned["gains"]["default"]["roll"]["tc_s"] = 0.77
    best.write_text(yaml.safe_dump(tuned))
    controller = build_controller({"type": "pid", "file": str(best), "gains": {"default": {}}}, env)
    assert controller.gains.roll.tc_s == pytest.approx(0.77)
    out = tmp_path / "eval"
    assert main(["evaluate", f"controller.file={best}", "scenarios=paper_steps", "eval.episodes=1", "eval.plots=0",
                 "eval.workers=1", "eval.progress=false", f"hydra.run.dir={out}"]) == 0
    assert (out / "metrics.json").exists()


def test_missing_controller_file_is_one_line(tmp_path, capsys):
    assert main(["evaluate", f"controller.file={tmp_path / 'nope.yaml'}", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "controller.file" in err and "nope.yaml" in err


def test_a_file_that_is_not_a_journal_is_never_touched(tmp_path, capsys):
    notes = tmp_path / "notes.yaml"
    notes.write_text("my: notes\n")
    assert main(tune_argv(tmp_path / "run", f"tune.storage={notes}")) == 2
    assert notes.read_text() == "my: notes\n"
    assert "not an Optuna journal" in capsys.readouterr().err


@pytest.mark.parametrize("override", ["tune.episodes=0", "tune.workers=-1"])
def test_bad_counts_are_refused(tmp_path, capsys, override):
    assert main(tune_argv(tmp_path / "run", override)) == 2
    assert override.split("=")[0] in capsys.readouterr().err
