"""Tests for fwexp.report: end to end from two real evaluate runs, and the reference data."""
import json
import re
import shutil
from pathlib import Path

import pytest

from fwexp.eval import reporting as R
from fwexp.cli import main

FACTORY = "test_evaluate:build_proportional"  # the stub controller of tests/test_evaluate.py
METRICS_MD = Path(__file__).resolve().parents[1] / "docs" / "METRICS.md"  # the published table, for readers
FLIGHTS = {"scenarios": [
    {"name": "a", "duration_s": 1.5, "initial": {"roll_deg": 20}, "setpoints": [{"t_s": 0.0, "roll_deg": -10}]},
    {"name": "b", "duration_s": 1.5, "setpoints": [{"t_s": 0.0, "pitch_deg": 8, "airspeed_mps": 22}]},
]}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two evaluate runs (calm and light wind), the second with a compared controller."""
    root = tmp_path_factory.mktemp("runs")
    flights = root / "two.json"
    flights.write_text(json.dumps(FLIGHTS))
    dirs = []
    for wind, extra in (("calm", []), ("light", ["eval.compare=[pid]"])):
        out = root / wind
        assert main(["evaluate", f"eval.scenario_file={flights}", f"wind={wind}", f"eval.controller_factory={FACTORY}",
                     "eval.label=prop", "eval.progress=false", "eval.plots=1", f"hydra.run.dir={out}", *extra]) == 0
        dirs.append(out)
    return dirs


def report(tmp_path, *runs, extra=()):
    out = tmp_path / "report"
    assert main(["report", f"runs=[{','.join(map(str, runs))}]", f"report.out={out}",
                 f"hydra.run.dir={tmp_path / 'hydra'}", *extra]) == 0
    return (out / "report.md").read_text(), out


def test_report_from_two_runs_has_tables_reference_rows_and_figures(tmp_path, runs):
    text, out = report(tmp_path, *runs)
    table = [ln for ln in text.splitlines() if ln.startswith("| ")]
    assert table[0].startswith("| turbulence | controller | success φ/θ/Va/all (%)")
    ours = [ln for ln in table if "**prop**" in ln or "**pid**" in ln]
    assert len(ours) == 3  # calm prop, light prop, light pid (compared)
    header = table[0].split(" | ")
    feasible, counts = header.index("feasible success φ/θ/Va/all (%)"), header.index("feasible flights, infeasible segments")
    for ln in ours:  # two one-segment flights, both labelled: counts are numbers, never —
        cells = ln.split(" | ")
        flights, infeasible = map(int, cells[counts].split("/"))
        assert flights + infeasible == 2 and cells[header.index("strict success φ/θ/Va/all (%)")].count("/") == 3
        assert (cells[feasible] == "—/—/—/—") == (flights == 0)
    assert [ln.split(" | ")[0] for ln in ours] == ["| none", "| light", "| light"]
    published = [ln for ln in table if "(published)" in ln]
    assert len(published) == 8  # a user's set is not Bøhn's: the reference gets its own table, every level
    assert "## Published reference" in text
    assert ("| none | *PID (published)* | 100/100/100/100 | 100 [96, 100] | — | — | — | 1.337/0.226/1.016 | 2.018/1.294/2.203 | 3/9/29 | — | — "
            "| 0.291 |") in text
    assert R.PUBLISHED_SOURCE in text
    images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert len(images) == 2 and all((out / img).is_file() for img in images)
    links = re.findall(r"\| \[[^]]*\]\(([^)]+)\) \|", text)
    assert len(links) == 3 and all((out / link / "metrics.json").is_file() for link in links)


def test_report_finds_runs_below_a_multirun_dir_and_defaults_to_its_run_dir(tmp_path, runs):
    multirun = tmp_path / "multirun"
    for i, run in enumerate(runs):
        shutil.copytree(run, multirun / str(i))
    assert main(["report", f"runs=[{multirun}]", "report.reference=false", f"hydra.run.dir={tmp_path / 'h'}"]) == 0
    text = (tmp_path / "h" / "report.md").read_text()
    assert text.count("**prop**") == 2 and "(published)" not in text


def test_tuning_runs_are_left_out_unless_asked(tmp_path, runs):
    tuned = tmp_path / "tuned"
    shutil.copytree(runs[0], tuned)
    row = json.loads((tuned / "metrics.json").read_text())
    (tuned / "metrics.json").write_text(json.dumps({**row, "scenarios": "tuning"}))
    text, _ = report(tmp_path, runs[0], tuned)
    assert "## Scenarios `tuning`" not in text and "Left out 1 run(s) on the tuning set" in text
    text, _ = report(tmp_path, runs[0], tuned, extra=["report.include_tuning=true"])
    assert "## Scenarios `tuning`" in text


@pytest.mark.parametrize("runs", ["[MISSING]", "[]"])
def test_no_runs_exits_2_with_one_line_and_no_run_dir(tmp_path, capsys, runs):
    runs = runs.replace("MISSING", str(tmp_path / "missing"))
    assert main(["report", f"runs={runs}", f"hydra.run.dir={tmp_path / 'h'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and ("does not exist" in err if "missing" in runs else "no metrics.json" in err)
    assert not (tmp_path / "h").exists()  # refused in the precheck: no report.log left behind


def test_published_numbers_match_the_table_in_the_docs():
    rows = [ln.strip("|").split("|") for ln in METRICS_MD.read_text().splitlines()
            if ln.startswith("| ") and ("RL-CNN" in ln or "| PID |" in ln)]
    assert len(rows) == 8
    parsed = [(c[0].strip(), c[1].strip(), *(tuple(float(x) for x in cell.split("/")) for cell in c[2:6]),
               float(c[6])) for c in rows]
    assert parsed == [(lvl, ctl, tuple(map(float, s)), r, st, tuple(map(float, o)), cv)
                      for lvl, ctl, s, r, st, o, cv in R.PUBLISHED]


def test_reference_rows_sit_beside_steps_runs(tmp_path, runs):
    steps = tmp_path / "steps_run"
    shutil.copytree(runs[1], steps)
    row = json.loads((steps / "metrics.json").read_text())
    (steps / "metrics.json").write_text(json.dumps({**row, "scenarios": "steps"}))
    text, _ = report(tmp_path, runs[0], steps)
    steps_table = text.split("## Scenarios `steps`")[1].split("##")[0]
    assert steps_table.count("(published)") == 2 and "| light | *PID (published)* |" in steps_table
    assert "## Published reference" not in text
    assert "(published)" not in text.split("## Scenarios `two`")[1].split("##")[0]
