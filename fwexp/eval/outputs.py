"""What ``evaluate`` writes: the ``metrics.json`` row, ``episodes.csv``, ``trajectories.npz``
and the one-screen summary table."""
from __future__ import annotations

import csv
import json
import math
from collections import Counter
from pathlib import Path
from typing import Sequence

import numpy as np

from fwexp.envs.channels import CHANNELS, KEYS, SETPOINT_KEYS, UNITS
from fwexp.eval import metrics
from fwexp.eval.rollout import EpisodeResult
from fwexp.eval.rows import ChannelRow
from fwexp.sim.aircraft import aircraft_spec
from fwexp.sim.envelope import BANK_STEP_DEG, envelope_for_roll
from fwexp.sim.perturb import Perturbation


def label_feasibility(results: Sequence[EpisodeResult], aircraft, altitude_m: float, sim_hz: int) -> None:
    """Label every setpoint segment of every flight feasible or not (docs/METRICS.md), into its
    summary: ``segments_feasible`` (a flag per segment) and ``infeasible_segments`` (their count).

    A segment is checked against the envelope that holds at every bank up to its largest |roll|
    setpoint, rounded up to the envelope's bank step so that a few cached envelopes serve all.

    :param results: flown scenarios; their summaries are updated in place.
    :param aircraft: what :func:`fwexp.sim.envelope.envelope_for_roll` takes (a name or mapping).
    :param altitude_m: the start altitude of the flights, m.
    :param sim_hz: JSBSim rate of the flights, Hz.
    """
    roll, pitch, airspeed = (SETPOINT_KEYS.index(KEYS[c]) for c in CHANNELS)
    for r in results:
        bounds = [*r.segment_starts, len(r.setpoints)]
        flags = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            sp = r.setpoints[a:b]
            bank_deg = BANK_STEP_DEG * math.ceil(float(np.max(np.abs(sp[:, roll]))) / BANK_STEP_DEG)
            holds = envelope_for_roll(aircraft, altitude_m, sim_hz, bank_deg).holds
            flags += metrics.segment_feasibility(sp[:, pitch], sp[:, airspeed], [0], holds)
        r.summary["segments_feasible"] = tuple(flags)
        r.summary["infeasible_segments"] = flags.count(False)


def metrics_row(results: Sequence[EpisodeResult], **labels: str) -> dict:
    """The ``metrics.json`` content: labels, then :func:`metrics.aggregate` of the flights."""
    terminations = Counter(r.termination for r in results if r.termination is not None)
    return {**labels, **metrics.aggregate([r.summary for r in results], dict(sorted(terminations.items())))}


_CSV_FIELDS = ("scenario_index", "scenario", "wind_seed", "channel", "success", "success_strict", "rise_time_s",
               "settling_time_s", "overshoot_pct", "overshoot", "rmse", "unit", "transient_segments", "success_all",
               "success_strict_all", "control_variation", "segments_feasible", "termination")


def write_episodes_csv(results: Sequence[EpisodeResult], path: Path) -> None:
    """One row per scenario and channel (docs/METRICS.md defines the columns); overshoot and rmse
    in the channel's unit; empty cells where a metric is undefined."""
    def cell(x):
        return "" if isinstance(x, float) and not math.isfinite(x) else x

    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(_CSV_FIELDS)
        for r in results:
            s = r.summary
            for c in CHANNELS:
                row = ChannelRow.of(s, c)
                writer.writerow([cell(v) for v in (
                    r.index, r.name, r.wind_seed, c, int(row.success), int(row.success_strict),
                    row.rise_time_s, row.settling_time_s, row.overshoot_pct, row.overshoot,
                    row.rmse, UNITS[c], row.transient_segments, int(s["success_all"]),
                    int(s["success_strict_all"]), s["control_variation"], _flags(s.get("segments_feasible")),
                    r.termination or "")])


def _flags(values) -> str:
    """``1;0``: one flag per segment, in order; empty when not labelled."""
    return "" if values is None else ";".join(str(int(v)) for v in values)


def write_trajectories(results: Sequence[EpisodeResult], path: Path) -> None:
    """``trajectories.npz``: per flight ``NNN/t_s``, ``NNN/states``, ``NNN/setpoints``, ``NNN/actions``
    (NNN = scenario index), plus the name arrays that label their rows and columns; ``perturb``
    holds one row per flight of the aircraft it flew (columns ``perturb_names``)."""
    first = results[0]
    perturb_names = list(first.perturb)
    arrays = {"scenario_index": np.array([r.index for r in results]), "scenario": np.array([r.name for r in results]),
              "wind_seed": np.array([r.wind_seed for r in results], dtype=np.int64),
              "termination": np.array([r.termination or "" for r in results]),
              "state_names": np.array(first.state_names), "setpoint_names": np.array(SETPOINT_KEYS),
              "action_names": np.array(first.action_names), "perturb_names": np.array(perturb_names),
              "perturb": np.array([[r.perturb[k] for k in perturb_names] for r in results], dtype=float)}
    for r in results:
        key = f"{r.index:03d}"
        arrays.update({f"{key}/t_s": r.t_s, f"{key}/states": r.states, f"{key}/setpoints": r.setpoints,
                       f"{key}/actions": r.actions})
    np.savez_compressed(path, **arrays)


def write_outputs(results: Sequence[EpisodeResult], row: dict, out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(row, indent=2) + "\n")
    write_episodes_csv(results, out_dir / "episodes.csv")
    write_trajectories(results, out_dir / "trajectories.npz")


def _perturb_note(row: dict) -> str:
    """`` (perturbed: mass 1.2)`` for a row flown on a perturbed aircraft; nothing for the model."""
    label = Perturbation.from_dict(row.get("perturb")).label()
    return "" if label == "nominal" else f" (perturbed: {label})"


def summary_table(row: dict, seconds: float | None = None) -> str:
    """A one-screen text table of a ``metrics.json`` row."""
    def num(x, fmt="{:.3f}"):
        return "-" if x is None else fmt.format(x)

    head = (f"{row['controller']} on {row['aircraft']}{_perturb_note(row)}, wind {row['wind']}, "
            f"scenarios {row['scenarios']}: {row['episodes']} flights"
            + (f" in {seconds:.1f} s" if seconds is not None else ""))
    lines = [head, f"  {'channel':9s} {'success':>8s} {'strict':>7s} {'rise_s':>7s} {'settle_s':>8s} "
                   f"{'overshoot%':>10s} {'overshoot':>13s} {'rmse':>13s} {'over':>5s}"]
    for c in CHANNELS:
        lines.append(f"  {c:9s} {num(row['success'][c], '{:.1%}'):>8s} {num(row['success_strict'][c], '{:.1%}'):>7s} "
                     f"{num(row['rise_time_s'][c]):>7s} {num(row['settling_time_s'][c]):>8s} "
                     f"{num(row['overshoot_pct'][c], '{:.1f}'):>10s} {num(row['overshoot'][KEYS[c]], '{:.2f}'):>9s} "
                     f"{UNITS[c]:3s} {num(row['rmse'][KEYS[c]]):>9s} {UNITS[c]:3s} {row['means_over'][c]:5d}")
    ends = ", ".join(f"{k} {v}" for k, v in row["terminations"].items()) or "none"
    lines.append(f"  {'all':9s} {num(row['success']['all'], '{:.1%}'):>8s} {num(row['success_strict']['all'], '{:.1%}'):>7s}"
                 f"   control variation {num(row['control_variation'])} /s   early ends: {ends}")
    if "success_feasible" in row:
        lines.append(f"  {'feasible':9s} {num(row['success_feasible']['all'], '{:.1%}'):>8s} "
                     f"{num(row['success_strict_feasible']['all'], '{:.1%}'):>7s}   over {row['feasible_flights']} "
                     f"flights with every setpoint holdable; {row['infeasible_segments']} infeasible segments")
    lines.append("  strict: in the band over the last 1 s of every segment. rise/settle/overshoot: means over the")
    lines.append("  'over' flights, all-channel successes with a step larger than the band (docs/METRICS.md)")
    return "\n".join(lines)


def wind_label(wind_cfg, choices) -> str:
    """The wind option's name: the run's group choice (``moderate``), else the wind model's class
    (flown outside Hydra; ``calm`` for none)."""
    target = str((wind_cfg or {}).get("_target_", "calm"))
    return str(choices.get("wind") or target.rsplit(".", 1)[-1].lower())


def row_labels(aircraft_name: str, wind: str, scenarios: str, env_kwargs: dict) -> dict:
    """The labels of a metrics.json row (what flew, where, on which set, how perturbed): one
    place for ``evaluate`` and ``train``'s final evaluation."""
    return {"aircraft": aircraft_name, "wind": wind, "scenarios": scenarios,
            "perturb": aircraft_spec(env_kwargs["aircraft"]).perturb.as_dict()}
