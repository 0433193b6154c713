"""Tracking figures: roll, pitch and airspeed against their setpoints, and the actions.

One controller gives the paper's Figs. 4-6 layout; several controllers flown on the same
scenarios are overlaid on the same axes (Figs. 7-8). Figures are drawn with matplotlib's
object API on an Agg canvas, so nothing here touches pyplot's global state or needs a display.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

# (state name, axis label) of the tracked channels; setpoint columns follow the same order
PANELS = (("roll_deg", "roll φ [deg]"), ("pitch_deg", "pitch θ [deg]"), ("airspeed_mps", "airspeed Va [m/s]"))
_STYLES = ("-", "--", "-.", ":")


def tracking_figure(series: Sequence[tuple[str, object]], title: str) -> Figure:
    """One flight of one or more controllers.

    :param series: ``(label, flight)`` pairs; a flight has ``t_s``, ``states``, ``setpoints``,
        ``actions``, ``state_names``, ``action_names`` (an ``evaluate.EpisodeResult``), all
        flown on the same scenario.
    :param title: figure title (the scenario).
    """
    fig = Figure(figsize=(8.0, 9.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(PANELS) + 1, 1, sharex=True)
    longest = max(series, key=lambda s: len(s[1].t_s))[1]
    for j, (state, ylabel) in enumerate(PANELS):
        ax = axes[j]
        ax.plot(longest.t_s, longest.setpoints[:, j], color="black", lw=1.2, ls=(0, (4, 2)), label="setpoint")
        for k, (label, flight) in enumerate(series):
            col = list(flight.state_names).index(state)
            ax.plot(flight.t_s, flight.states[:, col], lw=1.2, color=f"C{k}", label=label)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    _actions(axes[-1], series)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def _actions(ax, series) -> None:
    """Normalised actions: colour = channel, line style = controller."""
    for k, (label, flight) in enumerate(series):
        t_s = flight.t_s[1:len(flight.actions) + 1]  # action k is applied over step k -> k+1
        for c, channel in enumerate(flight.action_names):
            name = channel if len(series) == 1 else f"{label} {channel}"
            ax.plot(t_s, flight.actions[:, c], lw=1.0, color=f"C{c + 3}", ls=_STYLES[k % len(_STYLES)], label=name)
    ax.set_ylabel("action [-1, 1]")
    ax.set_ylim(-1.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, ncol=max(1, len(series)))


def tracking_plots(flown: Sequence[tuple[str, Sequence]], out_dir: Path, count: int) -> list[Path]:
    """PNG per scenario for the first ``count`` scenarios, every controller overlaid.

    :param flown: ``(label, results)`` per controller, results in the same scenario order.
    :return: the files written, ``<index>_<scenario>.png``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for j in range(min(count, len(flown[0][1]))):
        series = [(label, results[j]) for label, results in flown]
        first = series[0][1]
        ends = {f"{label}: {r.termination}" for label, r in series if r.termination}
        title = f"{first.name} (#{first.index})" + (f" — ended early: {', '.join(sorted(ends))}" if ends else "")
        path = out_dir / f"{first.index:03d}_{first.name}.png"
        tracking_figure(series, title).savefig(path, dpi=100)
        paths.append(path)
    return paths


def load_flights(npz_path: Path) -> list:
    """The flights of a ``trajectories.npz`` as simple objects :func:`tracking_figure` draws."""
    from types import SimpleNamespace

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
    """Mean ± std bands of each cell's runs against timesteps, a panel per tag; None if no run logged one.

    :param cells: ``(label, [scalars of each run])``, scalars as :func:`fwexp.eval.cells.scalars`.
    """
    from fwexp.eval.cells import curve_band

    panels = [(tag, label) for tag, label in CURVE_PANELS if any(tag in run for _, runs in cells for run in runs)]
    if not panels:
        return None
    fig = Figure(figsize=(8.0, 2.4 * len(panels)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    for ax, (tag, ylabel) in zip(axes, panels):
        for k, (label, runs) in enumerate(cells):
            curves = [run[tag] for run in runs if tag in run]
            if not curves:
                continue
            steps, mean, std = curve_band(curves)
            ax.plot(steps, mean, color=f"C{k}", lw=1.4, label=f"{label} (n={len(curves)})")
            ax.fill_between(steps, mean - std, mean + std, color=f"C{k}", alpha=0.2, lw=0)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("timesteps")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return Path(path)
