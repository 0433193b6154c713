"""docs/PAPER.md's tables: built from a `make paper` folder with intervals and verdicts, spliced
into the page's marked blocks; `make paper PAPER_SMOKE=1` runs the whole chain end to end."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fwexp.eval import paper_figures, paper_page
from fwexp.eval.reporting import ReportError

REPO_ROOT = Path(__file__).resolve().parents[1]
PAGE = REPO_ROOT / "docs" / "PAPER.md"
TABLES_DIR = REPO_ROOT / "docs" / "paper"


def metrics(controller, success_all, wind="moderate", scenarios="steps", episodes=100):
    return {"controller": controller, "wind": wind, "scenarios": scenarios, "episodes": episodes,
            "success": {"roll": 1.0, "pitch": 1.0, "airspeed": success_all, "all": success_all},
            "success_strict": {"roll": 0.9, "pitch": 0.9, "airspeed": 0.5, "all": 0.5},
            "rise_time_s": {"roll": 0.2, "pitch": 0.3, "airspeed": 1.0},
            "rmse": {"roll_deg": 3.5, "pitch_deg": 2.0, "airspeed_mps": 3.0 - success_all},
            "control_variation": 2.0 + success_all, "terminations": {}}


def write_run(path: Path, row: dict, overrides=(), pid=None):
    path.mkdir(parents=True)
    (path / "metrics.json").write_text(json.dumps(row))
    (path / ".hydra").mkdir()
    (path / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(list(overrides)))
    if pid is not None:
        (path / "compare" / "pid_tuned").mkdir(parents=True)
        (path / "compare" / "pid_tuned" / "metrics.json").write_text(json.dumps(pid))


@pytest.fixture
def c2_only(tmp_path):
    """C2 as make paper lays it out: 3 seeds of the policy, each beside the same PID evaluation."""
    for seed, ppo in enumerate((0.70, 0.72, 0.71)):
        for wind in paper_page.WINDS:
            write_run(tmp_path / "c2" / f"seed-{seed}__wind-{wind}", metrics("ppo", ppo, wind),
                      [f"seed={seed}", "controller.file=P/seed-${seed}/policy.yaml", f"wind={wind}"],
                      pid=metrics("pid_tuned", 0.95, wind))
    return tmp_path


def test_c2_reads_each_success_with_its_interval_and_a_verdict(c2_only):
    text = paper_page.tables(c2_only)["c2"]
    ppo = next(ln for ln in text.splitlines() if ln.startswith("| PPO | `steps` | moderate"))
    assert "| 71 ± 1 [66, 76] |" in ppo and ppo.endswith("| 70, 72, 71 |")
    pid = next(ln for ln in text.splitlines() if ln.startswith("| tuned PID | `steps` | moderate"))
    assert "| 95 [89, 98] |" in pid  # flown beside every seed, counted once: 100 flights, not 300
    assert ("- C2: PPO more stable than the PID in wind (moderate): PPO 71 ± 1 [66, 76] against tuned PID "
            "95 [89, 98] (3 and 1 seeds, 300 and 100 flights): **contradicted**") in text


def test_a_section_without_its_runs_says_missing_and_the_glance_gathers_every_verdict(c2_only):
    texts = paper_page.tables(c2_only)
    assert "no runs of μ curriculum (`curriculum`): **missing**" in texts["c4"]
    rows = [ln for ln in texts["glance"].splitlines() if ln.startswith("| c2 |")]
    alone = [r for r in rows if "the residual" not in r]  # the fixture holds no residual runs
    assert len(alone) == len(paper_page.WINDS) and all(r.endswith("**contradicted** |") for r in alone)
    assert len(rows) == 2 * len(paper_page.WINDS) and all(r.endswith("**missing** |") for r in rows if r not in alone)


def test_splice_replaces_only_the_marked_blocks():
    page = "intro\n<!-- make paper: c2 -->\nold table\n<!-- end make paper: c2 -->\nafter\n"
    assert paper_page.splice(page, {"c2": "new\n"}) == "intro\n<!-- make paper: c2 -->\nnew\n<!-- end make paper: c2 -->\nafter\n"
    with pytest.raises(ReportError, match=r"^report.page: no '<!-- make paper: c3 -->'"):
        paper_page.splice(page, {"c3": "x"})


def test_the_page_has_a_block_for_every_table_and_holds_the_written_ones():
    blocks = paper_page.blocks(PAGE.read_text())
    assert set(blocks) == {"glance", *paper_page.TABLES}
    for name, text in blocks.items():  # once make paper has written docs/paper/, the page is its copy
        written = TABLES_DIR / f"{name}.md"
        if written.is_file():
            assert text == written.read_text(), f"docs/PAPER.md's block {name} differs from {written}"


def test_the_report_command_writes_the_tables_and_splices_a_page(c2_only, tmp_path):
    from fwexp.cli import main

    page = tmp_path / "PAPER.md"
    shutil.copy(PAGE, page)
    out = tmp_path / "tables"
    assert main(["report", f"report.paper={c2_only}", f"report.out={out}", f"report.page={page}",
                 f"hydra.run.dir={tmp_path / 'h'}"]) == 0
    assert sorted(p.stem for p in out.glob("*.md")) == sorted({"glance", *paper_page.TABLES})
    assert paper_page.blocks(page.read_text())["c2"] == (out / "c2.md").read_text()
    assert main(["report", f"report.paper={tmp_path / 'none'}", f"hydra.run.dir={tmp_path / 'h2'}"]) == 2


def test_make_paper_smoke_runs_every_step_and_writes_the_tables(tmp_path):
    """The whole chain of `make paper` at its smoke size: every grid trains, every evaluation flies,
    the report fills a copy of the page (slow: the start-up of 20 trainings and 44 evaluation jobs;
    51 min on 2 cores shared at load 11, docs/BENCHMARKS.md)."""
    if shutil.which("make") is None:
        pytest.skip("no make on this machine")
    venv = Path(sys.executable).parent.parent
    page = tmp_path / "PAPER.md"
    shutil.copy(PAGE, page)
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    done = subprocess.run(["make", "-C", str(REPO_ROOT), "-o", f"{venv}/.installed", "paper", f"VENV={venv}",
                           "PAPER_SMOKE=1", "PAPER_SEEDS=0,1", f"PAPER_DIR={tmp_path / 'runs'}",
                           f"PAPER_TABLES={tmp_path / 'tables'}", f"PAPER_PAGE={page}",
                           f"PAPER_FIGURES={tmp_path / 'figures'}"],
                          env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    written = {p.stem: p.read_text() for p in (tmp_path / "tables").glob("*.md")}
    assert set(written) == {"glance", *paper_page.TABLES}
    assert paper_page.blocks(page.read_text()) == {name: text for name, text in written.items()}
    for name, text in written.items():  # every section found its runs: 2 seeds of every arm
        assert "missing" not in text, (name, text)
    assert "(2 and 1 seeds, 4 and 2 flights)" in written["c2"]  # two policies, the one PID beside them
    assert "(2 and 2 seeds, 4 and 4 flights)" in written["c4_literal"]
    drawn = {p.stem for p in (tmp_path / "figures").glob("*.png")}  # 2 flights a run: flights 2 and 3 not drawn
    assert drawn == set(paper_figures.FLIGHTS) - {"c1_airspeed_steps", "c1_all_sines"} | {
        paper_figures.C3_FIGURE, *(f"{s}_learning_curves" for s in paper_page.TRAINED_ARMS)}


def test_the_figures_copy_the_lowest_seeds_flight_and_average_c3_over_seeds(c2_only):
    for seed in (1, 0):  # the lowest seed's flight is the one drawn, whatever the order on disk
        plots_dir = c2_only / "c2" / f"seed-{seed}__wind-severe" / "plots"
        plots_dir.mkdir()
        (plots_dir / "000_steps_000.png").write_bytes(f"seed {seed}".encode())
    for seed, (nominal, weak) in enumerate(((0.9, 0.5), (0.8, 0.7))):
        for case, success in (("nominal", nominal), ("elevator_0.5", weak)):
            row = {**metrics("ppo", success), "perturb": {} if case == "nominal" else {"elevator": 0.5}}
            write_run(c2_only / "c3" / "cases" / f"perturb-{case}__seed-{seed}", row, [f"seed={seed}", f"perturb={case}"])
    drawn, skipped = paper_figures.write(c2_only, c2_only / "figures")
    assert (c2_only / "figures" / "c2_severe_steps_000.png").read_bytes() == b"seed 0"
    assert "c2_moderate_steps_001" in skipped and "c4_learning_curves" in skipped  # no plots, no trained cells
    assert drawn["c3_robustness"].stat().st_size > 0
    means = {paper_figures.robustness.perturbation(r).label(): round(r["success"]["all"], 6)
             for r in paper_figures.mean_rows([r for r in paper_page.Runs(c2_only).rows if r["where"].startswith("c3/")])}
    assert means == {"nominal": 0.85, "elevator 0.5": 0.6}
