"""Versioned multirun grids (``train grid=NAME``), skipping finished cells, and the report's
mean ± std over seeds: units on plain data, then a real two-cell grid on the joblib launcher."""
import json
from pathlib import Path

import pytest
import yaml

from fwexp import grid
from fwexp.cli import main, precheck
from fwexp.eval import cells, plots
from fwexp.resources import SWEEPS_DIR

TINY = {"train.timesteps": 512, "algo.n_envs": 1, "algo.ppo.n_steps": 256, "algo.ppo.batch_size": 128,
        "algo.ppo.n_epochs": 1, "task.episode_s": 2, "train.eval.every_steps": 256, "train.eval.episodes": 1,
        "train.checkpoint.every_steps": 256, "train.final_eval.episodes": 2, "train.final_eval.compare": [],
        "train.final_eval.plots": 0, "train.progress": False}


def test_expand_writes_the_overrides_a_user_would_type():
    out = grid.expand("train", ["grid=paper_c4", "seed=7"])
    assert out[0] == "-m"
    assert "reward=shaped,curriculum" in out and "seed=7" in out and "seed=0,1,2" not in out  # the user's wins
    assert "train.final_eval.compare=[]" in out
    assert "hydra.sweep.dir=multirun/grid/paper_c4" in out
    assert grid.expand("train", ["seed=1"]) == ["seed=1"]  # no grid: untouched


def test_cells_are_named_by_the_swept_keys_only():
    from fwexp.overrides import cell_names

    assert cell_names(["reward=a,b", "seed=0,1", "train.timesteps=5", "+x=1", "hydra.sweep.dir=d"]) == [
        "hydra.job.config.override_dirname.exclude_keys=[train.timesteps,x]"]
    assert cell_names(["hydra.job.config.override_dirname.exclude_keys=[]", "a=1"]) == []  # the user's own


def test_a_cell_dir_can_be_given_back_as_an_override_value():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from fwexp.grid import cell_dir

    name = cell_dir("controller.file=runs/a.yaml,reward=curriculum,seed=1")
    assert name == "controller.file-runs%a.yaml__reward-curriculum__seed-1" and cell_dir("", 3) == "3"
    parsed = OverridesParser.create().parse_overrides([f"resume=multirun/g/{name}", f"runs=[multirun/g/{name},x]"])
    assert parsed[0].value() == f"multirun/g/{name}" and parsed[1].value() == [f"multirun/g/{name}", "x"]


def test_hydra_values():
    """``fixed`` values: a mapping is Hydra's dict, a string with a comma one value (no sweep)."""
    assert [grid.hydra_value(v) for v in ([], [8, 1], None, True, 0.5, {"pi": [8]}, "a,b")] == [
        "[]", "[8,1]", "null", "true", "0.5", "{pi:[8]}", "'a,b'"]


@pytest.mark.parametrize("name", sorted(p.stem for p in (SWEEPS_DIR / "grid").glob("*.yaml")))
def test_every_bundled_grid_composes_and_passes_the_precheck(name):
    spec = yaml.safe_load((SWEEPS_DIR / "grid" / f"{name}.yaml").read_text())
    settings = [o for o in grid.expand(spec["command"], [f"grid={name}"]) if "=" in o]
    precheck(spec["command"], settings, multirun=True)


@pytest.mark.parametrize("args, message", [
    (["grid=nosuch"], "grid: unknown 'nosuch'"),
    (["grid=/nonexistent/g.yaml"], "grid: no file /nonexistent/g.yaml"),
])
def test_bad_grids_fail_in_one_line(args, message, capsys):
    assert main(["train", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_grid_of_another_command_is_refused(tmp_path, capsys):
    path = tmp_path / "g.yaml"
    path.write_text("command: evaluate\nparams: {seed: '0,1'}\n")
    assert main(["train", f"grid={path}"]) == 2
    assert "is a grid of 'evaluate', not of 'train'" in capsys.readouterr().err


def test_mean_std_and_aggregate_of_a_cell(tmp_path):
    rows = [{"controller": "ppo", "wind": "calm", "scenarios": "steps", "episodes": 100, "dir": tmp_path / d,
             "success": {"all": s}, "control_variation": cv, "terminations": t, "seeded": True, "cell": "x"}
            for d, s, cv, t in (("a", 0.8, 2.0, {"crash": 1}), ("b", 0.9, None, {}), ("c", 1.0, 4.0, {"crash": 2}))]
    agg = cells.aggregate(rows)
    mean, std = agg["success"]["all"]
    assert mean == pytest.approx(0.9) and std == pytest.approx(0.1)  # sample std
    assert agg["control_variation"] == pytest.approx((3.0, 2 ** 0.5))  # the undefined one left out
    assert agg["episodes"] == 300 and agg["terminations"] == {"crash": 3} and agg["runs"] == 3
    assert agg["dir"] == tmp_path
    assert cells.mean_std([None, float("nan")]) is None and cells.mean_std([2.0]) == (2.0, 0.0)
    rate = cells.rate(agg)  # each seed's flights, pooled for the interval
    assert rate.successes == (80, 90, 100) and rate.flights == (100, 100, 100) and rate.text() == "90 ± 10 [86, 93]"
    assert cells.rate(rows[0]).text() == "80 [71, 87]" and cells.rate(agg, "success_feasible") is None
    pid = cells.aggregate([{**rows[0], "dir": tmp_path / d} for d in "abc"])  # one evaluation flown beside 3 seeds
    assert cells.rate(pid).flights == (100,)


def test_cells_are_named_by_what_sets_them_apart(tmp_path):
    rows = []
    for over in (["reward=a", "seed=0", "x=1"], ["reward=a", "seed=1", "x=1", "train.progress=false"],
                 ["reward=b", "seed=0", "x=1"], None):
        d = tmp_path / str(len(rows))
        if over is not None:
            (d / ".hydra").mkdir(parents=True)
            (d / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(over))
        rows.append({"dir": d, "controller": "ppo", "wind": "calm", "scenarios": "steps"})
    cells.label_cells(rows)
    assert [r["cell"] for r in rows] == ["reward=a", "reward=a", "reward=b", ""]
    assert [len(g) for g in cells.group(rows)] == [2, 1, 1]


def test_curve_band_interpolates_onto_the_shortest_run():
    import numpy as np

    steps, mean, std = plots.curve_band([(np.array([0.0, 10.0, 20.0]), np.array([0.0, 1.0, 2.0])),
                                         (np.array([0.0, 10.0]), np.array([2.0, 3.0]))])
    assert list(steps) == [0.0, 10.0] and list(mean) == [1.0, 2.0] and std == pytest.approx([2 ** 0.5] * 2)


@pytest.fixture(scope="module")
def grid_dir(tmp_path_factory):
    """A real two-seed grid, flown in parallel by Hydra's joblib launcher."""
    root = tmp_path_factory.mktemp("grid")
    spec = root / "tiny.yaml"
    spec.write_text(yaml.safe_dump({"command": "train", "params": {"seed": "0,1"}, "fixed": TINY}))
    out = root / "cells"
    assert main(["train", f"grid={spec}", f"hydra.sweep.dir={out}", "hydra/launcher=joblib",
                 "hydra.launcher.n_jobs=2"]) == 0
    return spec, out


def test_the_grid_writes_one_dir_per_cell_named_by_its_values(grid_dir):
    _, out = grid_dir
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["seed-0", "seed-1"]
    for seed in (0, 1):
        summary = json.loads((out / f"seed-{seed}" / "summary.json").read_text())
        assert summary["timesteps"] == 512 and summary["interrupted"] is None
    assert json.loads((out / f"seed-{seed}" / "metrics.json").read_text())["perturb"]["mass"] == 1.0


def test_a_grid_run_again_skips_finished_cells_and_resumes_cut_ones(grid_dir, capsys):
    spec, out = grid_dir
    kept = (out / "seed-0" / "model.zip").stat().st_mtime_ns
    (out / "seed-1" / "summary.json").unlink()  # as if killed after its last checkpoint
    capsys.readouterr()
    assert main(["train", f"grid={spec}", f"hydra.sweep.dir={out}"]) == 0
    err = capsys.readouterr().err
    assert f"{out / 'seed-0'} finished before" in err and "resuming" in err
    assert (out / "seed-0" / "model.zip").stat().st_mtime_ns == kept
    assert json.loads((out / "seed-1" / "summary.json").read_text())["interrupted"] is None


def test_a_cell_dir_of_another_config_is_refused_and_kept(grid_dir, capsys):
    spec, out = grid_dir
    changed = yaml.safe_load(spec.read_text())
    changed["fixed"]["algo.ppo.n_epochs"] = 2  # a fixed key: the cell dirs keep their names
    other = spec.with_name("changed.yaml")
    other.write_text(yaml.safe_dump(changed))
    before = (out / "seed-0" / "summary.json").read_text()
    with pytest.raises(SystemExit) as stop:  # raised inside Hydra's job loop, as the process exit
        main(["train", f"grid={other}", f"hydra.sweep.dir={out}"])
    assert stop.value.code == 2
    assert "holds a run of another config (algo.ppo.n_epochs differs)" in capsys.readouterr().err
    assert (out / "seed-0" / "summary.json").read_text() == before
    assert "algo.ppo.n_epochs=2" not in (out / "seed-0" / ".hydra" / "overrides.yaml").read_text()  # put back


def test_report_aggregates_the_grid_into_mean_and_std(grid_dir, tmp_path):
    _, out = grid_dir
    report = tmp_path / "report"
    assert main(["report", f"runs=[{out}]", f"report.out={report}", f"hydra.run.dir={tmp_path / 'h'}"]) == 0
    text = (report / "report.md").read_text()
    row = next(ln for ln in text.splitlines() if "mean ± std of 2 seeds" in ln)
    assert "±" in row.split("|")[3] and "[" in row.split("|")[4]  # the seeds' spread, then the flights' interval
    assert "## Runs of the grid cells" in text and (report / "learning_curves.png").is_file()


def test_an_old_run_dir_is_refused_before_hydra_writes_there(tmp_path, capsys):
    """A run of an older fwexp (no train_config.yaml): its .hydra/ record is never rewritten."""
    old = tmp_path / "old"
    (old / ".hydra").mkdir(parents=True)
    (old / ".hydra" / "config.yaml").write_text("seed: 7\n")
    (old / "summary.json").write_text("{}")
    assert main(["train", f"hydra.run.dir={old}"]) == 2
    assert "holds a run with no train_config.yaml" in capsys.readouterr().err
    assert (old / ".hydra" / "config.yaml").read_text() == "seed: 7\n"


def test_a_compared_controller_gets_no_learning_curves(tmp_path, monkeypatch):
    """compare/<pid>/ rows belong to a train run dir, but the PID learnt nothing: no curve band."""
    from fwexp.eval import reporting as report

    monkeypatch.setattr(report, "run_row", lambda row, out_dir: "| row |")  # the table line is not under test
    drawn = []
    monkeypatch.setattr(report.plots, "learning_curves", lambda cells_, path: drawn.append(cells_))

    rows = []
    for seed in (0, 1):
        run = tmp_path / f"seed-{seed}"
        (run / "tb").mkdir(parents=True)
        (run / ".hydra").mkdir()
        (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([f"seed={seed}"]))
        rows.append({"dir": run / "compare" / "pid_tuned", "controller": "pid_tuned", "wind": "calm",
                     "scenarios": "steps", "success": {}, "rmse": {}})
    cells.label_cells(rows)
    assert report.grid_sections(cells.group(rows), tmp_path)[:1] == ["## Runs of the grid cells"]
    assert drawn == []
