"""The text of ``report.md``: Bøhn-format tables from evaluate runs (``python -m fwexp report``).

Every ``metrics.json`` under the given directories (run dirs, multirun dirs, and their
``compare/<label>/`` subdirs) becomes one table row. Rows are grouped into one table per
scenario set, ordered by turbulence level, then controller; the numbers published by
Bøhn et al. sit beside them as clearly labelled reference rows. ``report.md`` links each
run's tracking figures.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable, Sequence

import yaml

from fwexp.eval import cells, plots, robustness
from fwexp.eval.intervals import Rate
from fwexp.rundir import RunDir
from fwexp.eval.metrics import CHANNELS
from fwexp.resources import CONF_DIR

# Published results on the Skywalker X8, Bøhn et al., "Deep Reinforcement Learning Attitude
# Control of Fixed-Wing UAVs Using Proximal Policy Optimization", ICUAS 2019, as given in the
# PyFly v0.1.2 README table (the authors say it shows the paper's trends, not its exact
# values). Their test set: 100 flights, initial roll ±60°, pitch ±25°, Va 17-28 m/s; setpoints
# roll ±15°, pitch ±10°, |ΔVa| ~3 m/s; 15 s each (fwexp's `steps` set). Success in %,
# rise/settle in s, overshoot in %, control variation per s; per channel roll/pitch/airspeed.
# docs/METRICS.md shows the same table to readers; tests/test_report.py checks they agree.
PUBLISHED_SOURCE = "Bøhn et al. 2019 (ICUAS), PyFly v0.1.2 README table"
PUBLISHED = [
    # turbulence, controller, success φ/θ/Va/all, rise φ/θ/Va, settle φ/θ/Va, overshoot φ/θ/Va, ctrl var
    ("none", "RL-CNN", (100, 100, 100, 100), (0.253, 0.614, 0.803), (1.594, 1.580, 2.704), (25, 34, 31), 0.638),
    ("none", "PID", (100, 100, 100, 100), (1.337, 0.226, 1.016), (2.018, 1.294, 2.203), (3, 9, 29), 0.291),
    ("light", "RL-CNN", (100, 100, 100, 100), (0.201, 0.657, 0.654), (1.652, 1.699, 2.521), (32, 50, 52), 0.779),
    ("light", "PID", (100, 100, 100, 100), (1.132, 0.291, 0.967), (2.008, 1.364, 2.225), (7, 11, 38), 0.476),
    ("moderate", "RL-CNN", (100, 100, 100, 100), (0.185, 0.861, 0.557), (2.000, 2.117, 3.748), (53, 87, 105), 0.823),
    ("moderate", "PID", (100, 98, 97, 93), (0.835, 0.406, 0.739), (2.131, 1.674, 2.920), (22, 22, 82), 0.702),
    ("severe", "RL-CNN", (98, 98, 97, 97), (0.148, 1.492, 0.349), (2.232, 2.458, 6.146), (90, 152, 226), 0.885),
    ("severe", "PID", (98, 98, 94, 83), (0.683, 0.557, 0.642), (2.463, 2.560, 4.280), (64, 51, 126), 0.826),
]
REFERENCE_SETS = ("steps",)  # scenario sets flown like Bøhn's test set: their tables carry the published rows
# fwexp wind option -> Bøhn's level; the pyfly_* options match PyFly's (weaker) intensities
TURBULENCE = {"calm": "none", "light": "light", "moderate": "moderate", "severe": "severe",
              "pyfly_light": "light", "pyfly_moderate": "moderate", "pyfly_severe": "severe"}
_LEVEL_ORDER = ("none", "light", "moderate", "severe")
_HEADER = ("| turbulence | controller | success φ/θ/Va/all (%) | success all: seeds' mean ± std [95 % Wilson "
           "interval over the flights] (%) | strict success φ/θ/Va/all (%) "
           "| feasible success φ/θ/Va/all (%) | feasible flights, infeasible segments | rise φ/θ/Va (s) "
           "| settle φ/θ/Va (s) | overshoot φ/θ/Va (%) | overshoot φ/θ (deg), Va (m/s) | means over φ/θ/Va (flights) "
           "| ctrl var (1/s) | RMSE φ/θ (deg), Va (m/s) | episodes | early ends | run |")
_UNITS = ("roll_deg", "pitch_deg", "airspeed_mps")  # metrics.json keys of the metrics in units


class ReportError(ValueError):
    """No runs to report, or an unreadable one; one line naming the path."""


def find_runs(paths: Iterable[str]) -> list[Path]:
    """Every ``metrics.json`` at or below each path, in a stable order."""
    found = []
    for p in paths:
        path = Path(p).expanduser()
        if not path.exists():
            raise ReportError(f"runs: '{p}' does not exist")
        found += [path] if path.is_file() else sorted(path.rglob("metrics.json"))
    if not found:
        raise ReportError(f"runs: no metrics.json under {', '.join(map(str, paths)) or '(none given)'}")
    return found


def load_row(path: Path) -> dict:
    try:
        row = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ReportError(f"{path}: unreadable metrics.json ({exc})") from None
    missing = [k for k in ("controller", "wind", "scenarios", "success", "rise_time_s") if k not in row]
    if missing:
        raise ReportError(f"{path}: not an evaluate metrics.json (missing {missing[0]})")
    return {**row, "dir": path.parent.resolve()}


def purpose(scenario_set: str) -> str:
    """``purpose`` of a bundled set (test / tuning); ``test`` for a user's file."""
    path = CONF_DIR / "scenarios" / f"{scenario_set}.yaml"
    return (yaml.safe_load(path.read_text()) or {}).get("purpose", "test") if path.is_file() else "test"


# --------------------------------------------------------------------------- formatting


def _pct(values) -> str:
    return "/".join(_one(v, lambda x: f"{100 * x:.0f}") for v in values)


def _nums(values, fmt: str = "{:.3f}") -> str:
    return "/".join(_one(v, fmt.format) for v in values)


def _one(value, fmt) -> str:
    """A number, or a grid cell's (mean, std) as mean±std; — when undefined."""
    if value is None:
        return "—"
    if isinstance(value, tuple):
        return f"{fmt(value[0])}±{fmt(value[1])}"
    return fmt(value)


def _rel(path: Path, start: Path) -> str:
    return Path(os.path.relpath(path, start)).as_posix()


def run_row(row: dict, out_dir: Path) -> str:
    """One table line for a ``metrics.json`` row; a column that an older run lacks reads —."""
    def per(key: str, keys=CHANNELS) -> list:
        return [row.get(key, {}).get(k) for k in keys]

    perturbed = robustness.perturbation(row).label()
    columns = (
        _level_cell(row["wind"]), _controller_cell(row) + ("" if perturbed == "nominal" else f" ({perturbed})"),
        _pct(per("success", (*CHANNELS, "all"))),
        _rate_cell(row),
        _pct(per("success_strict", (*CHANNELS, "all"))),
        _pct(per("success_feasible", (*CHANNELS, "all"))),
        _nums([row.get("feasible_flights"), row.get("infeasible_segments")], "{:d}"),
        _nums(per("rise_time_s")),
        _nums(per("settling_time_s")),
        _nums(per("overshoot_pct"), "{:.0f}"),
        _nums(per("overshoot", _UNITS), "{:.2f}"),
        _nums(per("means_over"), "{:d}"),
        _nums([row["control_variation"]]),
        _nums(list(row["rmse"].values()), "{:.2f}"),
        str(row["episodes"]),
        ", ".join(f"{k} {v}" for k, v in row["terminations"].items()) or "0",
        f"[{'/'.join(row['dir'].parts[-2:])}]({_rel(row['dir'], out_dir)})",
    )
    return "| " + " | ".join(columns) + " |"


def _rate_cell(row: dict) -> str:
    rate = cells.rate(row)
    return "—" if rate is None else rate.text()


def _controller_cell(row: dict) -> str:
    """The controller, the one it was flown beside, the overrides that set its run apart, and how
    many seeds a cell averages."""
    text = f"**{row['controller']}**"
    if row.get("compared_with"):
        text += f" (beside {row['compared_with']})"
    if row.get("cell_shown"):
        text += f" `{row['cell_shown']}`"
    if row.get("runs"):
        text += f" (mean ± std of {row['runs']} seeds)"
    return text


def _level_cell(wind: str) -> str:
    level = TURBULENCE.get(wind, wind)
    return level if level == wind or wind == "calm" else f"{level} (`{wind}`)"


def reference_row(ref: tuple) -> str:
    level, controller, success, rise, settle, overshoot, ctrl_var = ref
    interval = Rate.of([success[-1] / 100], [100]).text()  # their test set: 100 flights, one policy
    cells = (level, f"*{controller} (published)*", "/".join(f"{v:g}" for v in success), interval, "—", "—", "—", _nums(rise),
             _nums(settle), "/".join(f"{v:g}" for v in overshoot), "—", "—", f"{ctrl_var:.3f}", "—", "100", "—",
             "*reference*")
    return "| " + " | ".join(cells) + " |"


def _level_key(level: str) -> tuple:
    return (_LEVEL_ORDER.index(level), "") if level in _LEVEL_ORDER else (len(_LEVEL_ORDER), level)


def table(rows: Sequence[dict], out_dir: Path, reference: bool) -> list[str]:
    """Markdown table of one scenario set: per turbulence level, our rows then the published ones."""
    lines = [_HEADER, "|" + "---|" * _HEADER.count(" | ") + "---|"]
    levels = sorted({TURBULENCE.get(r["wind"], r["wind"]) for r in rows} | (set(_LEVEL_ORDER) if reference and
                    not rows else set()), key=_level_key)
    for level in levels:
        ours = sorted((r for r in rows if TURBULENCE.get(r["wind"], r["wind"]) == level),
                      key=lambda r: (r["controller"], str(r["dir"])))
        lines += [run_row(r, out_dir) for r in ours]
        if reference:
            lines += [reference_row(ref) for ref in PUBLISHED if ref[0] == level]
    return lines


def figures(rows: Sequence[dict], out_dir: Path) -> list[str]:
    lines = []
    for r in rows:
        pngs = sorted((r["dir"] / "plots").glob("*.png"))
        if not pngs:
            continue
        lines += ["", f"### {r['controller']} · wind {r['wind']} · {r['scenarios']} ({_rel(r['dir'], out_dir)})", ""]
        lines += [f"![{p.stem}]({_rel(p, out_dir)})" for p in pngs]
    return lines


def build(paths: Sequence[str], out_dir: Path, title: str = "fwexp evaluation report", reference: bool = True,
          include_tuning: bool = False) -> str:
    """The text of ``report.md`` for the runs under ``paths``, links relative to ``out_dir``."""
    rows = [load_row(p) for p in find_runs(paths)]
    skipped = [r for r in rows if not include_tuning and purpose(r["scenarios"]) == "tuning"]
    rows = [r for r in rows if r not in skipped]
    if not rows:
        raise ReportError("runs: only tuning-set runs found (report.include_tuning=true to report them)")
    lines = [f"# {title}", "",
             "Metrics of Bøhn et al. 2019, defined in fwexp's docs/METRICS.md: success = error inside the band "
             "(5°, 5°, 2 m/s) for 1 s at any time; strict success = inside the band over the last 1 s of every "
             "segment (the setpoint held); feasible success = success over the flights whose every setpoint the "
             "aircraft can hold in steady flight (its envelope). Rise, settling and overshoot are per channel means over the same "
             "flights, the all-channel successes with a step larger than the band on that channel (their number "
             "is *means over*); no percentage is taken of a step inside the band. An early end fails every "
             "channel. Each all-channel success also reads as the mean ± sample std over a cell's seeds and, in "
             "brackets, Wilson's 95 % binomial interval over all its flights (fwexp/eval/intervals.py): two "
             "controllers differ only where those ranges do not overlap.", ""]
    if reference:
        lines += [f"Reference rows (*published*): {PUBLISHED_SOURCE}, flown on their own 100-flight test set "
                  "(fwexp's `steps` is built like it) in PyFly, not JSBSim: compare trends, not digits. "
                  "They sit in the tables of the sets " + ", ".join(f"`{s}`" for s in REFERENCE_SETS) + ".", ""]
    if skipped:
        lines += [f"Left out {len(skipped)} run(s) on the tuning set: "
                  + ", ".join(_rel(r["dir"], out_dir) for r in skipped), ""]
    cells.label_cells(rows)
    grouped = cells.group(rows)
    shown = [cells.aggregate(g) if len(g) > 1 else g[0] for g in grouped]
    if any(len(g) > 1 for g in grouped):
        lines += ["Runs that differ only in `seed` form one grid cell, shown as mean ± sample std over its "
                  "seeds; each run's own row is under *Runs of the grid cells*.", ""]
    sets = sorted({r["scenarios"] for r in rows})
    for scenario_set in sets:
        group = [r for r in shown if r["scenarios"] == scenario_set]
        with_reference = reference and scenario_set in REFERENCE_SETS
        lines += [f"## Scenarios `{scenario_set}`", ""] + table(group, out_dir, with_reference) + [""]
    if reference and not set(sets) & set(REFERENCE_SETS):  # nothing to lay them beside: show them alone
        lines += ["## Published reference (no `steps` run given)", ""] + table([], out_dir, True) + [""]
    lines += grid_sections(grouped, out_dir)
    lines += robustness_sections(rows, out_dir)
    lines += ["## Figures"] + figures(rows, out_dir)
    return "\n".join(lines) + "\n"


def grid_sections(grouped: Sequence[Sequence[dict]], out_dir: Path) -> list[str]:
    """Learning curves of the trained cells (mean ± std band) and every run of each cell."""
    multi = [g for g in grouped if len(g) > 1]
    if not multi:
        return []
    lines = []
    trained = [g for g in multi if all(RunDir.of_metrics(r["dir"]) == r["dir"] and (r["dir"] / "tb").is_dir() for r in g)]
    if trained:
        figure = plots.learning_curves(
            [(_cell_name(g[0]), [cells.scalars(RunDir.of_metrics(r["dir"]) / "tb") for r in g]) for g in trained],
            out_dir / "learning_curves.png")
        if figure:
            lines += ["## Learning curves", "",
                      "Periodic evaluation on the tuning set (`eval/success_all`) and the training episodes' mean "
                      "absolute errors, mean ± std over each cell's seeds.", "",
                      f"![learning curves]({_rel(figure, out_dir)})", ""]
    lines += ["## Runs of the grid cells", "", _HEADER, "|" + "---|" * _HEADER.count(" | ") + "---|"]
    for g in multi:
        lines += [run_row(r, out_dir) for r in sorted(g, key=lambda r: str(r["dir"]))]
    return lines + [""]


def _cell_name(row: dict) -> str:
    return f"{row['controller']} {row['cell']} ({row['wind']})".strip()


def robustness_sections(rows: Sequence[dict], out_dir: Path) -> list[str]:
    """Per scenario set and wind whose runs fly perturbed aircraft (docs/ROBUSTNESS.md): success and
    RMSE against the perturbation, a table and ``robustness_<set>_<wind>.png`` in ``out_dir``."""
    lines = []
    for scenario_set, wind in sorted({(r["scenarios"], r["wind"]) for r in rows}):
        group = [r for r in rows if (r["scenarios"], r["wind"]) == (scenario_set, wind)]
        if not robustness.is_study(group):
            continue
        link = (lambda r: f"[{'/'.join(r['dir'].parts[-2:])}]({_rel(r['dir'], out_dir)})")
        lines += [f"## Robustness: scenarios `{scenario_set}`, wind `{wind}`", ""] + robustness.table(group, link)
        fig = robustness.figure(group, f"{scenario_set}, wind {wind}: metric against model perturbation")
        if fig is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            png = out_dir / f"robustness_{scenario_set}_{wind}.png"
            fig.savefig(png, dpi=80)
            lines += ["", f"![robustness]({_rel(png, out_dir)})"]
        lines.append("")
    return lines
