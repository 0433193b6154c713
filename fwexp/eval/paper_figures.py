"""The figures of docs/PAPER.md from the runs ``make paper`` lays out (``report report.figures=DIR``).

Three kinds, each named as the page shows it (``docs/figures/paper/<name>.png``):
- a flight of C1 and C2: the tracking figure ``evaluate`` drew (``plots/``) for the lowest seed's
  policy beside the tuned PID, copied;
- C3's success and RMSE against each model change, the seeds' mean;
- the learning curves of every trained section, mean ± std over each arm's seeds (the arms of
  :data:`fwexp.eval.paper_page.TRAINED_ARMS`, the ones its tables read).
A figure whose runs are missing (or were flown with ``eval.plots=0``) is skipped and named.
"""
from __future__ import annotations

import shutil
from pathlib import Path
from typing import Sequence

import numpy as np

from fwexp.eval import cells, plots, robustness
from fwexp.eval.paper_page import TRAINED_ARMS, Runs
from fwexp.rundir import RunDir

# page figure: (folder under the paper dir, scenario set, wind, index of the flight drawn)
FLIGHTS = {
    "c1_roll_steps": ("c1/paper_steps", "paper_steps", "calm", 0),
    "c1_pitch_steps": ("c1/paper_steps", "paper_steps", "calm", 1),
    "c1_airspeed_steps": ("c1/paper_steps", "paper_steps", "calm", 2),
    "c1_all_sines": ("c1/paper_sines", "paper_sines", "calm", 3),
    "c2_severe_steps_000": ("c2", "steps", "severe", 0),
    "c2_moderate_steps_001": ("c2", "steps", "moderate", 1),
}
C3_FIGURE = "c3_robustness"


def _seed(row: dict) -> int:
    return next((int(o.split("=", 1)[1]) for o in row["overrides"] if o.startswith("seed=")), 0)


def flight(runs: Runs, under: str, scenarios: str, wind: str, index: int) -> Path | None:
    """The tracking figure of flight ``index`` of the lowest seed's run, if it drew one."""
    rows = runs.arm("PPO", under, scenarios, wind).rows
    if not rows:
        return None
    drawn = sorted((min(rows, key=_seed)["dir"] / "plots").glob(f"{index:03d}_*.png"))
    return drawn[0] if drawn else None


def mean_rows(rows: Sequence[dict]) -> list[dict]:
    """One row per (perturbation, controller): success and RMSE averaged over its seeds' distinct runs."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((robustness.perturbation(r).label(), r["controller"]), []).append(r)
    out = []
    for members in groups.values():
        members = cells.distinct(members)
        out.append({**members[0],
                    "success": {"all": float(np.mean([m["success"]["all"] for m in members]))},
                    "rmse": {k: float(np.mean([m["rmse"][k] for m in members])) for k in members[0]["rmse"]}})
    return out


def c3_figure(runs: Runs, path: Path) -> Path | None:
    rows = [r for r in runs.rows if r["where"].startswith("c3/")]
    seeds = len({_seed(r) for r in rows})
    fig = robustness.figure(mean_rows(rows), f"C3: moderate air, `steps`, mean of {seeds} seeds")
    if fig is None:
        return None
    fig.savefig(path, dpi=100)
    return path


def learning_curves(runs: Runs, arms: Sequence[tuple[str, str, Sequence[str]]], path: Path) -> Path | None:
    """Each arm's trained cells (their ``tb/``), mean ± std over its seeds."""
    drawn = []
    for label, under, has in arms:
        dirs = sorted({RunDir.of_metrics(r["dir"]) for r in runs.arm(label, under, "steps", has=has).rows})
        drawn.append((label, [cells.scalars(d / "tb") for d in dirs if (d / "tb").is_dir()]))
    return plots.learning_curves([(label, tbs) for label, tbs in drawn if tbs], path)


def write(root: Path, out_dir: Path) -> tuple[dict[str, Path], list[str]]:
    """Every figure of the page into ``out_dir``: ``({name: path}, [names skipped])``."""
    runs = Runs(root)
    out_dir.mkdir(parents=True, exist_ok=True)
    made: dict[str, Path | None] = {}
    for name, (under, scenarios, wind, index) in FLIGHTS.items():
        source = flight(runs, under, scenarios, wind, index)
        made[name] = Path(shutil.copyfile(source, out_dir / f"{name}.png")) if source else None
    made[C3_FIGURE] = c3_figure(runs, out_dir / f"{C3_FIGURE}.png")
    for section, arms in TRAINED_ARMS.items():
        name = f"{section}_learning_curves"
        made[name] = learning_curves(runs, arms, out_dir / f"{name}.png")
    return {k: v for k, v in made.items() if v}, [k for k, v in made.items() if not v]
