"""Setpoint schedules: one row [roll_deg, pitch_deg, airspeed_mps] per control step."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from fwexp.envs.channels import SETPOINT_KEYS


@dataclass(frozen=True)
class Schedule:
    values: np.ndarray          # (steps, 3), the setpoint in force at each step's time
    segment_starts: tuple       # step indices where a new step command begins (first is 0)



def constant(setpoint: Sequence[float], steps: int) -> Schedule:
    return Schedule(np.tile(np.asarray(setpoint, dtype=float), (steps, 1)), (0,))


def piecewise(points: Sequence[Mapping], steps: int, dt_s: float, start: Sequence[float]) -> Schedule:
    """Step commands at times ``t_s``; a channel a point omits keeps its previous value."""
    values = np.tile(np.asarray(start, dtype=float), (steps, 1))
    starts = []
    for point in sorted(points, key=lambda p: float(p.get("t_s", 0.0))):
        k = int(round(float(point.get("t_s", 0.0)) / dt_s))
        if k >= steps:
            continue
        for j, key in enumerate(SETPOINT_KEYS):
            if key in point:
                values[k:, j] = float(point[key])
        starts.append(max(k, 0))
    return Schedule(values, tuple(sorted({0, *starts})))


def sines(spec: Mapping[str, Mapping], steps: int, dt_s: float, start: Sequence[float]) -> Schedule:
    """Per channel ``{amplitude, period_s, offset, phase_deg}``; omitted channels stay at ``start``."""
    t_s = np.arange(steps) * dt_s
    values = np.tile(np.asarray(start, dtype=float), (steps, 1))
    for key, s in spec.items():
        if key not in SETPOINT_KEYS:
            raise ValueError(f"sines: unknown channel '{key}' (allowed: {', '.join(SETPOINT_KEYS)})")
        j = SETPOINT_KEYS.index(key)
        offset = float(s.get("offset", start[j]))
        phase_rad = np.radians(float(s.get("phase_deg", 0.0)))
        values[:, j] = offset + float(s["amplitude"]) * np.sin(2 * np.pi * t_s / float(s["period_s"]) + phase_rad)
    return Schedule(values, (0,))
