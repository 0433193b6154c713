"""Tracking figures: roll, pitch and airspeed against their setpoints, and the actions.

One controller gives the paper's Figs. 4-6 layout; several controllers flown on the same
scenarios are overlaid on the same axes (Figs. 7-8). Each tracked channel carries its success
band around the setpoint (the metrics judge by it). Figures are drawn with matplotlib's object
API on an Agg canvas, so nothing here touches pyplot's global state or needs a display.
"""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fwexp.envs.channels import TRACKED
from fwexp.sim.perturb import Perturbation

# (state name, axis label) of the tracked channels; setpoint columns follow the same order
PANELS = (("roll_deg", "roll φ [deg]"), ("pitch_deg", "pitch θ [deg]"), ("airspeed_mps", "airspeed Va [m/s]"))
BANDS = {c.key: (c.band, c.unit) for c in TRACKED}  # success half-width around the setpoint, and its unit
BAND_LABEL = "success band"
FONT_PT = {"title": 13, "label": 12, "tick": 11, "legend": 10}  # readable at dpi 100 (TensorBoard shows pixels as they are)
_STYLES = ("-", "--", "-.", ":")


FIXED_MARGINS = {"left": 0.08, "right": 0.98, "bottom": 0.06, "top": 0.915, "hspace": 0.1}  # of a 10 x 10 in figure


def tracking_figure(series: Sequence[tuple[str, object]], title: str, fixed: bool = False) -> Figure:
    """One flight of one or more controllers.

    :param series: ``(label, flight)`` pairs; a flight has ``t_s``, ``states``, ``setpoints``,
        ``actions``, ``state_names``, ``action_names`` (an ``evaluate.EpisodeResult``), all
        flown on the same scenario.
    :param title: figure title (:func:`flight_title`).
    :param fixed: fixed margins instead of matplotlib's constrained layout, whose solver is a
        third of the drawing's cost (training draws one at every periodic evaluation, while its
        workers wait).
    """
    fig = Figure(figsize=(10.0, 10.0), layout=None if fixed else "constrained")
    FigureCanvasAgg(fig)
    if fixed:
        fig.subplots_adjust(**FIXED_MARGINS)
    axes = fig.subplots(len(PANELS) + 1, 1, sharex=True)
    longest = max(series, key=lambda s: len(s[1].t_s))[1]
    for j, (state, ylabel) in enumerate(PANELS):
        ax = axes[j]
        setpoint, (band, unit) = longest.setpoints[:, j], BANDS[state]
        ax.fill_between(longest.t_s, setpoint - band, setpoint + band, color="0.5", alpha=0.18, lw=0,
                        label=f"{BAND_LABEL} ±{band:g} {unit}")
        ax.plot(longest.t_s, setpoint, color="black", lw=1.2, ls=(0, (4, 2)), label="setpoint")
        for k, (label, flight) in enumerate(series):
            col = list(flight.state_names).index(state)
            ax.plot(flight.t_s, flight.states[:, col], lw=1.4, color=f"C{k}", label=label)
        ax.set_ylabel(ylabel, fontsize=FONT_PT["label"])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=FONT_PT["legend"], ncol=2 + len(series))
    _actions(axes[-1], series)
    axes[-1].set_xlabel("time [s]", fontsize=FONT_PT["label"])
    for ax in axes:
        ax.tick_params(labelsize=FONT_PT["tick"])
    fig.suptitle(title, fontsize=FONT_PT["title"])
    return fig


def flight_title(series: Sequence[tuple[str, object]], labels: Mapping | None = None,
                 timesteps: int | None = None) -> str:
    """Two lines naming what flew where: controllers, scenario, aircraft and its perturbation,
    wind, scenario set, early ends; ``timesteps`` for a policy caught in training.

    :param series: ``(label, flight)`` pairs as :func:`tracking_figure` takes.
    :param labels: a metrics row's labels (``aircraft``, ``wind``, ``scenarios``, ``perturb``:
        :func:`fwexp.eval.outputs.row_labels`); parts it lacks are left out.
    """
    labels = labels or {}
    first = series[0][1]
    who = " vs ".join(label for label, _ in series)
    head = f"{who}" + (f" at {timesteps:,} timesteps" if timesteps is not None else "") + f" — {first.name} (#{first.index})"
    # the configured perturbation (``random_pct 10``) before the flight's own draw of it
    perturb = Perturbation.from_dict(labels.get("perturb") or getattr(first, "perturb", None)).label()
    where = [f"{labels['aircraft']} ({perturb})" if "aircraft" in labels else perturb]
    where += [f"wind {labels['wind']}"] if "wind" in labels else []
    where += [f"set {labels['scenarios']}"] if "scenarios" in labels else []
    ends = sorted({f"{label}: {r.termination}" for label, r in series if r.termination})
    where += [f"ended early: {', '.join(ends)}"] if ends else []
    return head + "\n" + ", ".join(where)


def _actions(ax, series) -> None:
    """Normalised actions: colour = channel, line style = controller."""
    for k, (label, flight) in enumerate(series):
        t_s = flight.t_s[1:len(flight.actions) + 1]  # action k is applied over step k -> k+1
        for c, channel in enumerate(flight.action_names):
            name = channel if len(series) == 1 else f"{label} {channel}"
            ax.plot(t_s, flight.actions[:, c], lw=1.0, color=f"C{c + 3}", ls=_STYLES[k % len(_STYLES)], label=name)
    ax.set_ylabel("action [-1, 1]", fontsize=FONT_PT["label"])
    ax.set_ylim(-1.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=FONT_PT["legend"], ncol=max(1, len(series)))


def tracking_plots(flown: Sequence[tuple[str, Sequence]], out_dir: Path, count: int,
                   labels: Mapping | None = None) -> list[Path]:
    """PNG per scenario for the first ``count`` scenarios, every controller overlaid.

    :param flown: ``(label, results)`` per controller, results in the same scenario order.
    :param labels: the metrics row's labels, for the titles (:func:`flight_title`).
    :return: the files written, ``<index>_<scenario>.png``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for j in range(min(count, len(flown[0][1]))):
        series = [(label, results[j]) for label, results in flown]
        first = series[0][1]
        path = out_dir / f"{first.index:03d}_{first.name}.png"
        tracking_figure(series, flight_title(series, labels)).savefig(path, dpi=100)
        paths.append(path)
    return paths


def load_flights(npz_path: Path) -> list:
    """The flights of a ``trajectories.npz`` as simple objects :func:`tracking_figure` draws."""
    z = np.load(npz_path)
    names = dict(state_names=tuple(z["state_names"]), action_names=tuple(z["action_names"]))
    return [SimpleNamespace(index=int(i), name=str(n), termination=str(e) or None, **names,
                            **{k: z[f"{int(i):03d}/{k}"] for k in ("t_s", "states", "setpoints", "actions")})
            for i, n, e in zip(z["scenario_index"], z["scenario"], z["termination"])]


CURVE_PANELS = (("eval/success_all", "eval success, all channels"),
                ("tracking/abs_err_roll_deg", "|roll error| [deg]"),
                ("tracking/abs_err_pitch_deg", "|pitch error| [deg]"),
                ("tracking/abs_err_airspeed_mps", "|airspeed error| [m/s]"))


def learning_curves(cells: Sequence[tuple[str, Sequence[dict]]], path: Path) -> Path | None:
    """:func:`learning_curves_figure` saved at ``path``; None if no run logged any of its tags."""
    fig = learning_curves_figure(cells)
    if fig is None:
        return None
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return Path(path)


def learning_curves_figure(cells: Sequence[tuple[str, Sequence[dict]]]) -> Figure | None:
    """Mean ± std of each cell's runs against timesteps, a panel per tag of :data:`CURVE_PANELS`
    (a panel no run logged says so); None if no run logged any. Every logged point carries a
    marker: a short run has a single one.

    :param cells: ``(label, [scalars of each run])``, scalars as :func:`fwexp.eval.cells.scalars`.
    """
    if not any(tag in run for tag, _ in CURVE_PANELS for _, runs in cells for run in runs):
        return None
    fig = Figure(figsize=(8.0, 2.4 * len(CURVE_PANELS)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(CURVE_PANELS), 1, sharex=True)
    for ax, (tag, ylabel) in zip(axes, CURVE_PANELS):
        drawn = [_curve(ax, k, label, [run[tag] for run in runs if tag in run]) for k, (label, runs) in enumerate(cells)]
        if not any(drawn):
            ax.text(0.5, 0.5, f"no run logged {tag}" + (NO_EVAL_NOTE if tag.startswith("eval/") else ""),
                    transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.3")
        if tag.startswith("eval/success"):
            ax.set_ylim(-0.03, 1.03)  # a fraction of flights: the whole range, never zoomed into noise
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    with_lines = next(ax for ax in axes if ax.get_legend_handles_labels()[0])
    with_lines.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("timesteps")
    return fig


NO_EVAL_NOTE = ":\nthe runs ended before their first periodic evaluation (train.eval.every_steps)"


def _curve(ax, k: int, label: str, curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> bool:
    """One cell's mean line with markers and its ± std band (an error bar at a lone step)."""
    if not curves:
        return False
    steps, mean, std = curve_band(curves)
    ax.plot(steps, mean, color=f"C{k}", lw=1.4, marker="o", ms=4, label=f"{label} (n={len(curves)})")
    if len(steps) > 1:
        ax.fill_between(steps, mean - std, mean + std, color=f"C{k}", alpha=0.2, lw=0)
    else:
        ax.errorbar(steps, mean, yerr=std, color=f"C{k}", capsize=4, lw=1.0)
    return True


def curve_band(curves: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(steps, mean, std) of several runs' curves, on the steps of the shortest run."""
    ref = min(curves, key=lambda c: c[0][-1] if len(c[0]) else 0.0)[0]
    stacked = np.array([np.interp(ref, s, v) for s, v in curves if len(s)])
    std = stacked.std(axis=0, ddof=1) if len(stacked) > 1 else np.zeros(len(ref))
    return ref, stacked.mean(axis=0), std
