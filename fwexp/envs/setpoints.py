"""Setpoint schedules: one row [roll_deg, pitch_deg, airspeed_mps] per control step.

:func:`check_points` and :func:`check_sines` refuse bad commands (a ``ValueError`` whose
message starts with the key); the builders take what they return.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from fwexp.envs.channels import SETPOINT_KEYS

POINT_KEYS = ("t_s", *SETPOINT_KEYS)
SINE_KEYS = ("amplitude", "period_s", "offset", "phase_deg")


@dataclass(frozen=True)
class Schedule:
    values: np.ndarray          # (steps, 3), the setpoint in force at each step's time
    segment_starts: tuple       # step indices where a new step command begins (first is 0)


# --------------------------------------------------------------------------- checks

def finite(value: Any, key: str) -> float:
    """``value`` as a float; a bool, a non-number, NaN or inf is refused naming ``key``."""
    # bool is an int subclass: True as an angle is a mistake, not 1.0
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ValueError(f"{key} must be a finite number (got {value!r})")
    return float(value)


def mapping(value: Any, key: str, allowed: Sequence[str]) -> dict:
    """``value`` as a dict whose keys are all in ``allowed``."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{key} must be a mapping (got {type(value).__name__})")
    unknown = [k for k in value if k not in allowed]
    if unknown:
        raise ValueError(f"{key}: unknown key '{unknown[0]}' (allowed: {', '.join(allowed)})")
    return dict(value)


def check_points(points: Any, episode_s: float, key: str = "setpoints") -> list[dict]:
    """Step commands ``[{t_s, roll_deg?, pitch_deg?, airspeed_mps?}, ...]``, sorted by time.

    :param points: the commands; ``t_s`` is required, in [0, ``episode_s``], each time once.
    :param episode_s: the episode's length, s (a later command would never fly).
    :param key: names the commands in error messages.
    """
    if isinstance(points, (str, bytes, Mapping)) or not isinstance(points, Sequence) or not points:
        raise ValueError(f"{key} must be a non-empty list of {{{', '.join(POINT_KEYS)}}} (got {points!r})")
    out, seen = [], {}
    for i, raw in enumerate(points):
        where = f"{key}[{i}]"
        point = mapping(raw, where, POINT_KEYS)
        if "t_s" not in point:
            raise ValueError(f"{where}.t_s: missing (the command's start time, s)")
        point = {k: finite(v, f"{where}.{k}") for k, v in point.items()}
        t_s = point["t_s"]
        if t_s < 0:
            raise ValueError(f"{where}.t_s must be >= 0 (got {t_s:g})")
        if t_s > episode_s:
            raise ValueError(f"{where}.t_s must be <= the episode's {episode_s:g} s (got {t_s:g})")
        if t_s in seen:
            raise ValueError(f"{where}.t_s: {t_s:g} s is also {key}[{seen[t_s]}]'s time")
        seen[t_s] = i
        out.append(point)
    return sorted(out, key=lambda p: p["t_s"])


def check_sines(spec: Any, key: str = "sines") -> dict:
    """Sine commands ``{channel: {amplitude, period_s, offset?, phase_deg?}}``; period_s > 0."""
    spec = mapping(spec, key, SETPOINT_KEYS)
    if not spec:
        raise ValueError(f"{key} needs at least one channel (allowed: {', '.join(SETPOINT_KEYS)})")
    out = {}
    for channel, raw in spec.items():
        where = f"{key}.{channel}"
        sine = {k: finite(v, f"{where}.{k}") for k, v in mapping(raw, where, SINE_KEYS).items()}
        for required in ("amplitude", "period_s"):
            if required not in sine:
                raise ValueError(f"{where}.{required}: missing")
        if sine["period_s"] <= 0:
            raise ValueError(f"{where}.period_s must be > 0 (got {sine['period_s']:g})")
        out[channel] = sine
    return out


# --------------------------------------------------------------------------- builders

def constant(setpoint: Sequence[float], steps: int) -> Schedule:
    return Schedule(np.tile(np.asarray(setpoint, dtype=float), (steps, 1)), (0,))


def piecewise(points: Sequence[Mapping], steps: int, dt_s: float, start: Sequence[float]) -> Schedule:
    """Step commands at times ``t_s`` (as :func:`check_points` returns them); a channel a
    point omits keeps its previous value."""
    values = np.tile(np.asarray(start, dtype=float), (steps, 1))
    starts = []
    for point in points:
        k = min(int(round(point["t_s"] / dt_s)), steps - 1)
        for j, key in enumerate(SETPOINT_KEYS):
            if key in point:
                values[k:, j] = point[key]
        starts.append(k)
    return Schedule(values, tuple(sorted({0, *starts})))


def sines(spec: Mapping[str, Mapping], steps: int, dt_s: float, start: Sequence[float]) -> Schedule:
    """Per channel ``{amplitude, period_s, offset, phase_deg}`` (as :func:`check_sines`
    returns them); omitted channels, and omitted offsets, stay at ``start``."""
    t_s = np.arange(steps) * dt_s
    values = np.tile(np.asarray(start, dtype=float), (steps, 1))
    for key, s in spec.items():
        j = SETPOINT_KEYS.index(key)
        offset = s.get("offset", start[j])
        phase_rad = np.radians(s.get("phase_deg", 0.0))
        values[:, j] = offset + s["amplitude"] * np.sin(2 * np.pi * t_s / s["period_s"] + phase_rad)
    return Schedule(values, (0,))
