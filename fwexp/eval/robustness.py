"""The robustness study: success and RMSE of evaluate runs against the size of the model
perturbation they flew (``aircraft.perturb``, :mod:`fwexp.sim.perturb`).

Each ``metrics.json`` row carries its ``perturb`` mapping. A row that changes one key belongs to
that key's *family* (``mass``, ``elevator``, ...; ``random`` for ``random_pct`` and
``random_cg_m``), at the key's value; the nominal row sits in every family at its nominal value;
a row that changes several keys is tabled as ``combined`` but not drawn. ``report`` calls
:func:`table` and :func:`figure` for the runs of each scenario set and wind.
"""
from __future__ import annotations

from typing import Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fwexp.sim.perturb import FACTORS, Perturbation

FAMILIES = ("nominal", "random", *FACTORS, "cg_aft_m", "combined")
AXIS_LABELS = {"random": "random spread ± [%]", "cg_aft_m": "CG shift aft [m]",
               **{f: f"{f} factor" for f in FACTORS}}
NOMINAL_X = {"random": 0.0, "cg_aft_m": 0.0, **{f: 1.0 for f in FACTORS}}
METRICS = (("success all [%]", lambda r: 100 * _num(r["success"].get("all"))),
           ("RMSE roll [deg]", lambda r: _num(r["rmse"].get("roll_deg"))),
           ("RMSE pitch [deg]", lambda r: _num(r["rmse"].get("pitch_deg"))),
           ("RMSE airspeed [m/s]", lambda r: _num(r["rmse"].get("airspeed_mps"))))
HEADER = ("| perturbation | controller | success all (%) | success φ/θ/Va (%) | RMSE φ/θ (deg), Va (m/s) "
          "| early ends | episodes | run |")


def _num(x) -> float:
    return float("nan") if x is None else float(x)


def perturbation(row: dict) -> Perturbation:
    """The row's perturbation; a row written before perturbations existed flew the model."""
    return Perturbation.from_dict(row.get("perturb"))


def family(row: dict) -> tuple[str, float]:
    """``(family, x)`` of a row: which key it changes and to what (see the module docstring)."""
    changes = perturbation(row).changes()
    if not changes:
        return "nominal", 0.0
    if set(changes) <= {"random_pct", "random_cg_m"}:
        return "random", changes.get("random_pct", 0.0)
    if len(changes) == 1:
        (key, value), = changes.items()
        return key, value
    return "combined", 0.0


def is_study(rows: Sequence[dict]) -> bool:
    """True when the rows fly more than one aircraft, or one perturbed aircraft."""
    labels = {perturbation(r).label() for r in rows}
    return len(labels) > 1 or labels - {"nominal"} != set()


def _order(row: dict) -> tuple:
    fam, x = family(row)
    return FAMILIES.index(fam), x, row["controller"], str(row.get("dir", ""))


def table(rows: Sequence[dict], link) -> list[str]:
    """Markdown lines: one per row, by family, size, then controller; ``link(row)`` names its run."""
    lines = [HEADER, "|" + "---|" * HEADER.count(" | ") + "---|"]
    for r in sorted(rows, key=_order):
        success = [r["success"].get(c) for c in ("roll", "pitch", "airspeed")]
        cells = (perturbation(r).label(), f"**{r['controller']}**", _pct(r["success"].get("all")),
                 "/".join(_pct(s) for s in success), "/".join(f"{_num(v):.2f}" for v in r["rmse"].values()),
                 ", ".join(f"{k} {v}" for k, v in r["terminations"].items()) or "0", str(r["episodes"]), link(r))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _pct(x) -> str:
    return "—" if x is None else f"{100 * x:.0f}"


def series(rows: Sequence[dict]) -> dict:
    """``{family: {controller: [(x, row), ...]}}`` sorted by x; the nominal rows join every family."""
    out: dict = {}
    nominal = [r for r in rows if family(r)[0] == "nominal"]
    for r in rows:
        fam, x = family(r)
        if fam not in ("nominal", "combined"):
            out.setdefault(fam, {}).setdefault(r["controller"], []).append((x, r))
    for fam, by_controller in out.items():
        for r in nominal:
            if r["controller"] in by_controller:
                by_controller[r["controller"]].append((NOMINAL_X[fam], r))
        for points in by_controller.values():
            points.sort(key=lambda p: p[0])
    return dict(sorted(out.items(), key=lambda kv: FAMILIES.index(kv[0])))


def figure(rows: Sequence[dict], title: str) -> Figure | None:
    """One row of panels per family (success, then RMSE per channel, against its size); None
    when no family has a perturbed row."""
    data = series(rows)
    if not data:
        return None
    fig = Figure(figsize=(13.0, 2.6 * len(data) + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(data), len(METRICS), squeeze=False)
    for i, (fam, by_controller) in enumerate(data.items()):
        for j, (label, value) in enumerate(METRICS):
            ax = axes[i][j]
            for k, (controller, points) in enumerate(sorted(by_controller.items())):
                ax.plot([x for x, _ in points], [value(r) for _, r in points], "o-", color=f"C{k}", label=controller)
            ax.set_xlabel(AXIS_LABELS[fam])
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[i][0].legend(fontsize="small")
    fig.suptitle(title)
    return fig


__all__ = ["table", "figure", "family", "series", "is_study"]
