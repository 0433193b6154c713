"""Tracking metrics for attitude control, following Bøhn et al. (ICUAS 2019).

Pure numpy. Definitions are those of ``/work/shared/reference/metrics.md`` so fwexp's
tables can be laid beside the published PyFly / fixed-wing-gym numbers:

* success: the error stays inside the band for ``SUCCESS_HOLD_S`` continuously
  (counted in samples) at some point before the segment ends;
* rise time: 10 % -> 90 % of the way from the segment's first value to the setpoint;
* settling time: segment start -> the error enters the band for good;
* overshoot: largest excursion past the setpoint in the step direction, % of |step|;
* control variation: summed absolute action change per second.

Angles are expected in degrees and airspeed in m/s, matching ``BAND``. Errors are plain
differences (no angle wrapping), which is fine for the roll/pitch ranges used here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from fwexp.envs.channels import BAND, CHANNELS, KEYS as _RMSE_KEY  # noqa: F401 (BAND: deg, deg, m/s)

SUCCESS_HOLD_S = 1.0
_SEGMENT_FIELDS = ("rise_time_s", "settling_time_s", "overshoot_pct")


@dataclass(frozen=True)
class SegmentMetrics:
    """Metrics of one channel over one setpoint segment (NaN where undefined)."""

    success: bool
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float


# --------------------------------------------------------------------------- helpers


def _nanmean(values) -> float:
    """Mean ignoring NaN; NaN (without numpy's warning) when nothing is finite.

    :param values: iterable of numbers.
    :return: the mean of the non-NaN values, or NaN.
    """
    arr = np.asarray(list(values), dtype=float)
    arr = arr[~np.isnan(arr)]
    return float(arr.mean()) if arr.size else math.nan


def _json_float(x) -> float | None:
    """Plain float for JSON, with None standing in for NaN / missing.

    :param x: a number or None.
    :return: ``float(x)`` or None when x is None or not finite.
    """
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of consecutive True values.

    :param mask: 1-D boolean array.
    :return: number of samples in the longest True run (0 if none).
    """
    if not mask.any():
        return 0
    # Pad with False so every run has a rising and a falling edge.
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    return int((ends - starts).max())


def _hold_samples(hold_s: float, dt_s: float) -> int:
    """Number of consecutive samples that make up ``hold_s``.

    Rounded so that float noise in dt does not turn 100 samples at 0.01 s into 99.999.

    :param hold_s: required hold duration, s.
    :param dt_s: sample step, s.
    :return: required sample count, at least 1.
    """
    return max(1, int(round(hold_s / dt_s)))


# --------------------------------------------------------------------------- per segment


def segment_metrics(t_s, y, setpoint, band: float, hold_s: float = SUCCESS_HOLD_S) -> SegmentMetrics:
    """Success, rise time, settling time and overshoot for one setpoint segment.

    :param t_s: 1-D sample times, s, uniform step; the segment starts at ``t_s[0]``.
    :param y: measured signal, same length as ``t_s``.
    :param setpoint: scalar, or array the same length as ``y`` (may vary in time).
    :param band: half-width of the tolerance band, in the units of ``y``.
    :param hold_s: how long the error must stay in the band for success, s.
    :return: :class:`SegmentMetrics`; rise time and overshoot are NaN when the initial
        error is inside the band or the setpoint is not constant; settling time is NaN
        when the error is outside the band at the last sample.
    """
    t_s = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or t_s.shape != y.shape:
        raise ValueError(f"t_s and y must be 1-D of equal length, got {t_s.shape} and {y.shape}")
    if y.size == 0:
        raise ValueError("empty segment")
    sp = np.broadcast_to(np.asarray(setpoint, dtype=float), y.shape)

    # NaN samples compare False, i.e. count as out of band.
    in_band = np.abs(y - sp) <= band

    # Success: count samples, not seconds, so the edge (exactly hold_s) is unambiguous.
    if y.size >= 2:
        dt_s = (t_s[-1] - t_s[0]) / (y.size - 1)
        success = _longest_run(in_band) >= _hold_samples(hold_s, dt_s)
    else:
        # A single sample cannot hold for any positive time.
        success = bool(in_band[0]) and hold_s <= 0.0

    # Settling: first sample after the last out-of-band sample, if the segment ends inside.
    if in_band[-1]:
        outside = np.flatnonzero(~in_band)
        i_settle = int(outside[-1]) + 1 if outside.size else 0
        settling_time_s = float(t_s[i_settle] - t_s[0])
    else:
        settling_time_s = math.nan

    rise_time_s = math.nan
    overshoot_pct = math.nan
    sp0 = float(sp[0])
    step = sp0 - float(y[0])
    # Rise/overshoot only mean something for a step to a fixed target; rise time is also
    # skipped when the error starts inside the band (metrics.md), overshoot is not.
    fixed_target = bool(np.all(sp == sp0)) and step != 0.0
    if fixed_target and abs(step) > band:
        # Fraction of the way from y[0] to the setpoint; sign-free, so both directions work.
        progress = (y - y[0]) / step
        reached_10 = np.flatnonzero(progress >= 0.1)
        reached_90 = np.flatnonzero(progress >= 0.9)
        if reached_90.size:
            # Any sample at >= 90 % is also at >= 10 %, so reached_10 is non-empty here.
            rise_time_s = float(t_s[reached_90[0]] - t_s[reached_10[0]])
    if fixed_target:
        # Positive excursion = beyond the setpoint in the direction of the step.
        excursion = np.sign(step) * (y - sp0)
        if np.any(~np.isnan(excursion)):
            overshoot_pct = 100.0 * max(float(np.nanmax(excursion)), 0.0) / abs(step)

    return SegmentMetrics(
        success=bool(success),
        rise_time_s=rise_time_s,
        settling_time_s=settling_time_s,
        overshoot_pct=overshoot_pct,
    )


def channel_metrics(t_s, y, setpoint, segment_starts: Sequence[int], band: float) -> list[SegmentMetrics]:
    """Split one channel at the setpoint changes and measure each segment.

    :param t_s: 1-D sample times, s.
    :param y: measured signal, same length as ``t_s``.
    :param setpoint: scalar or array the same length as ``y``.
    :param segment_starts: strictly increasing start indices, the first being 0.
    :param band: half-width of the tolerance band, in the units of ``y``.
    :return: one :class:`SegmentMetrics` per segment, in order.
    """
    t_s = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    sp = np.broadcast_to(np.asarray(setpoint, dtype=float), y.shape)
    starts = [int(i) for i in segment_starts]
    if not starts or starts[0] != 0:
        raise ValueError(f"segment_starts must begin with 0, got {starts}")
    bounds = starts + [y.size]
    if any(b <= a for a, b in zip(bounds[:-1], bounds[1:])):
        raise ValueError(f"segment_starts must be strictly increasing and < len(y)={y.size}, got {starts}")
    return [segment_metrics(t_s[a:b], y[a:b], sp[a:b], band) for a, b in zip(bounds[:-1], bounds[1:])]


# --------------------------------------------------------------------------- whole signal


def control_variation(actions, dt_s: float) -> float:
    """Summed absolute change of the normalised actions per second.

    :param actions: array (T, K) of normalised actions (a 1-D array is one channel).
    :param dt_s: control step, s.
    :return: (1/duration_s) * sum_t sum_k |a_t - a_{t-1}| with duration_s = (T-1)*dt_s;
        0.0 when T < 2.
    """
    a = np.asarray(actions, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.shape[0] < 2:
        return 0.0
    duration_s = (a.shape[0] - 1) * dt_s
    return float(np.abs(np.diff(a, axis=0)).sum() / duration_s)


def rmse(y, setpoint) -> float:
    """Root-mean-square tracking error.

    :param y: measured signal.
    :param setpoint: scalar or array broadcastable to ``y``.
    :return: sqrt(mean((y - setpoint)^2)), in the units of ``y``; NaN for an empty signal.
    """
    err = np.asarray(y, dtype=float) - np.asarray(setpoint, dtype=float)
    return float(np.sqrt(np.mean(err**2))) if err.size else math.nan


# --------------------------------------------------------------------------- episodes


def episode_summary(
    t_s,
    signals: Mapping[str, np.ndarray],
    setpoints: Mapping,
    segment_starts: Sequence[int],
    actions,
    dt_s: float,
) -> dict:
    """Flat per-episode summary over all channels.

    :param t_s: 1-D sample times, s.
    :param signals: channel -> measured signal (roll/pitch in deg, airspeed in m/s).
    :param setpoints: channel -> scalar or array setpoint, same units.
    :param segment_starts: start indices of the setpoint segments, first 0.
    :param actions: array (T, K) of normalised actions.
    :param dt_s: control step, s.
    :return: for each channel c: ``success_c`` (every segment succeeds),
        ``rise_time_s_c``, ``settling_time_s_c``, ``overshoot_pct_c`` (mean over the
        segments where defined, else NaN) and ``rmse_c``; plus ``success_all`` and
        ``control_variation``.
    """
    out: dict = {}
    for c in CHANNELS:
        segs = channel_metrics(t_s, signals[c], setpoints[c], segment_starts, BAND[c])
        out[f"success_{c}"] = all(s.success for s in segs)
        for field in _SEGMENT_FIELDS:
            out[f"{field}_{c}"] = _nanmean(getattr(s, field) for s in segs)
        out[f"rmse_{c}"] = rmse(signals[c], setpoints[c])
    out["success_all"] = all(out[f"success_{c}"] for c in CHANNELS)
    out["control_variation"] = control_variation(actions, dt_s)
    return out


def aggregate(summaries: list[dict], terminations: dict[str, int] | None = None) -> dict:
    """Combine episode summaries into one JSON-ready table row.

    :param summaries: outputs of :func:`episode_summary`.
    :param terminations: optional termination-reason -> count, passed through.
    :return: ``{"episodes", "success", "rise_time_s", "settling_time_s",
        "overshoot_pct", "rmse", "control_variation", "terminations"}``. Success is a
        fraction over all episodes; rise/settle/overshoot and control variation are averaged
        over the episodes that succeeded on every channel, as Bøhn et al.'s evaluation code
        does (``print_results`` in fixed-wing-gym), ignoring NaN; RMSE, fwexp's addition, is
        averaged over all episodes. None where no value exists.
    """
    n = len(summaries)

    def frac(key: str) -> float | None:
        return float(np.mean([bool(s[key]) for s in summaries])) if n else None

    result: dict = {"episodes": n}
    result["success"] = {c: frac(f"success_{c}") for c in CHANNELS}
    result["success"]["all"] = frac("success_all")
    successful = [s for s in summaries if s["success_all"]]
    for field in _SEGMENT_FIELDS:
        result[field] = {
            c: _json_float(_nanmean(s[f"{field}_{c}"] for s in successful)) for c in CHANNELS
        }
    result["rmse"] = {_RMSE_KEY[c]: _json_float(_nanmean(s[f"rmse_{c}"] for s in summaries)) for c in CHANNELS}
    result["control_variation"] = _json_float(_nanmean(s["control_variation"] for s in successful))
    result["terminations"] = {str(k): int(v) for k, v in (terminations or {}).items()}
    return result
