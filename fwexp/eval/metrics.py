"""Tracking metrics for attitude control, after Bøhn et al. (ICUAS 2019).

Pure numpy. Every definition, the subsets each mean is taken over and the published numbers
they are compared with are in ``docs/METRICS.md``; in short, per channel and setpoint segment:

* success (Bøhn's): the error stays inside the band for ``SUCCESS_HOLD_S`` (counted in
  samples) at some time in the segment;
* strict success: the error is inside the band over the last ``SUCCESS_HOLD_S`` of the
  segment, i.e. the setpoint is held, not passed through;
* a *step* segment has a fixed setpoint and an initial error larger than the band; only
  steps have a rise time (10 % -> 90 %) and an overshoot in % of the step, so no percentage
  is ever taken of a step smaller than the band;
* settling time: segment start -> the error enters the band for good;
* overshoot in the signal's units (deg, m/s): largest excursion past a fixed setpoint in the
  step direction;
* control variation: summed absolute action change per second, over at least
  ``MIN_RATE_DURATION_S``.

Angles are expected in degrees and airspeed in m/s, matching ``BAND``. Errors are plain
differences (no angle wrapping), which is fine for the roll/pitch ranges used here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from fwexp.envs.channels import BAND, CHANNELS, KEYS as UNIT_KEY  # noqa: F401 (BAND: deg, deg, m/s)
from fwexp.eval.rows import ChannelRow

SUCCESS_HOLD_S = 1.0
# A rate of change taken over less than this is one transient's, not the flight's: undefined.
MIN_RATE_DURATION_S = 1.0
# Means over a step's transient: per flight over the same segments, then over the same flights.
# UNIT_KEY (channel -> key with its unit) names the metrics given in the channel's units.
TRANSIENT_FIELDS = ("rise_time_s", "settling_time_s", "overshoot_pct", "overshoot")


@dataclass(frozen=True)
class SegmentMetrics:
    """Metrics of one channel over one setpoint segment (NaN where undefined).

    ``step`` and ``overshoot`` are in the units of the signal; ``step`` is setpoint minus the
    value at the segment start (NaN when the setpoint varies within the segment).
    """

    success: bool
    success_strict: bool
    step: float
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    overshoot: float

    @property
    def transient(self) -> bool:
        """True when rise, settling and overshoot are all defined: the segment enters the means."""
        return all(math.isfinite(getattr(self, f)) for f in TRANSIENT_FIELDS)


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


def _frac(summaries: Sequence[Mapping], key: str) -> float | None:
    """Fraction of the summaries whose ``key`` is true; None for no summaries.

    :param summaries: episode summaries.
    :param key: a boolean key of them.
    """
    return float(np.mean([bool(s[key]) for s in summaries])) if summaries else None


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


def _successes(in_band: np.ndarray, t_s: np.ndarray, hold_s: float) -> tuple[bool, bool]:
    """Bøhn's success (a run of ``hold_s`` anywhere) and the strict one (the last ``hold_s``).

    :param in_band: 1-D boolean, error inside the band per sample.
    :param t_s: sample times, s, same length.
    :param hold_s: required hold duration, s.
    :return: ``(success, success_strict)``; both False for a segment shorter than the hold.
    """
    if in_band.size < 2:
        # A single sample cannot hold for any positive time.
        ok = bool(in_band[0]) and hold_s <= 0.0
        return ok, ok
    # Count samples, not seconds, so the edge (exactly hold_s) is unambiguous.
    need = _hold_samples(hold_s, (t_s[-1] - t_s[0]) / (in_band.size - 1))
    strict = in_band.size >= need and bool(in_band[-need:].all())
    return _longest_run(in_band) >= need, strict


def _rise_time_s(t_s: np.ndarray, y: np.ndarray, step: float) -> float:
    """10 % -> 90 % time of a step from ``y[0]``; NaN when 90 % is never reached.

    :param t_s: sample times, s.
    :param y: signal (NaN samples never count as reached).
    :param step: setpoint minus ``y[0]``, non-zero.
    :return: rise time, s.
    """
    # Fraction of the way from y[0] to the setpoint; sign-free, so both directions work.
    progress = (y - y[0]) / step
    reached_90 = np.flatnonzero(progress >= 0.9)
    if not reached_90.size:
        return math.nan
    # Any sample at >= 90 % is also at >= 10 %, so this is non-empty.
    reached_10 = np.flatnonzero(progress >= 0.1)
    return float(t_s[reached_90[0]] - t_s[reached_10[0]])


# --------------------------------------------------------------------------- per segment


def segment_metrics(t_s, y, setpoint, band: float, hold_s: float = SUCCESS_HOLD_S) -> SegmentMetrics:
    """Success (both kinds), rise time, settling time and overshoot for one setpoint segment.

    :param t_s: 1-D sample times, s, uniform step; the segment starts at ``t_s[0]``.
    :param y: measured signal, same length as ``t_s``; non-finite samples count as out of
        band and are left out of maxima.
    :param setpoint: scalar, or array the same length as ``y`` (may vary in time).
    :param band: half-width of the tolerance band, in the units of ``y``, > 0.
    :param hold_s: how long the error must stay in the band for success, s.
    :return: :class:`SegmentMetrics`. Rise time and overshoot % are NaN unless the segment is
        a step (fixed setpoint, ``|step| > band``); overshoot in units is NaN for a varying
        setpoint or a zero step; settling time is NaN when the last sample is out of band.
    """
    t_s = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or t_s.shape != y.shape:
        raise ValueError(f"t_s and y must be 1-D of equal length, got {t_s.shape} and {y.shape}")
    if y.size == 0:
        raise ValueError("y: empty segment")
    if not band > 0.0:
        raise ValueError(f"band must be > 0, got {band}")
    y = np.where(np.isfinite(y), y, np.nan)  # an inf sample must not become an infinite overshoot
    sp = np.broadcast_to(np.asarray(setpoint, dtype=float), y.shape)

    # NaN samples compare False, i.e. count as out of band.
    in_band = np.abs(y - sp) <= band
    success, success_strict = _successes(in_band, t_s, hold_s)

    # Settling: first sample after the last out-of-band sample, if the segment ends inside.
    settling_time_s = math.nan
    if in_band[-1]:
        outside = np.flatnonzero(~in_band)
        i_settle = int(outside[-1]) + 1 if outside.size else 0
        settling_time_s = float(t_s[i_settle] - t_s[0])

    sp0 = float(sp[0])
    fixed_target = bool(np.all(sp == sp0)) and math.isfinite(y[0])
    step = sp0 - float(y[0]) if fixed_target else math.nan
    rise_time_s = overshoot_pct = overshoot = math.nan
    if fixed_target and step != 0.0:
        # Positive excursion = beyond the setpoint in the direction of the step.
        excursion = np.sign(step) * (y - sp0)
        if np.any(~np.isnan(excursion)):
            overshoot = max(float(np.nanmax(excursion)), 0.0)
    # A percentage of a step inside the band is noise over noise: only steps get one. The
    # denominator is then > band, so overshoot % <= 100 * overshoot / band.
    if fixed_target and abs(step) > band:
        rise_time_s = _rise_time_s(t_s, y, step)
        overshoot_pct = 100.0 * overshoot / abs(step)

    return SegmentMetrics(
        success=bool(success),
        success_strict=bool(success_strict),
        step=step,
        rise_time_s=rise_time_s,
        settling_time_s=settling_time_s,
        overshoot_pct=overshoot_pct,
        overshoot=overshoot,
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


def control_variation(actions, dt_s: float, min_duration_s: float = MIN_RATE_DURATION_S) -> float:
    """Summed absolute change of the normalised actions per second.

    :param actions: array (T, K) of normalised actions (a 1-D array is one channel).
    :param dt_s: control step, s, > 0.
    :param min_duration_s: shortest span, s, over which a rate is defined; a flight that
        ended after a few steps would otherwise report one jump divided by a few 10 ms.
    :return: (1/duration_s) * sum_t sum_k |a_t - a_{t-1}| with duration_s = (T-1)*dt_s;
        NaN when duration_s < ``min_duration_s`` or T < 2.
    """
    if not dt_s > 0.0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    a = np.asarray(actions, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    steps = a.shape[0] - 1
    # Compared in samples, so 100 steps of 0.01 s are exactly 1 s.
    if steps < 1 or (min_duration_s > 0.0 and steps < _hold_samples(min_duration_s, dt_s)):
        return math.nan
    return float(np.abs(np.diff(a, axis=0)).sum() / (steps * dt_s))


def rmse(y, setpoint) -> float:
    """Root-mean-square tracking error.

    :param y: measured signal.
    :param setpoint: scalar or array broadcastable to ``y``.
    :return: sqrt(mean((y - setpoint)^2)), in the units of ``y``; NaN for an empty signal
        or one with a non-finite sample.
    """
    err = np.asarray(y, dtype=float) - np.asarray(setpoint, dtype=float)
    if not err.size or not np.all(np.isfinite(err)):
        return math.nan
    return float(np.sqrt(np.mean(err**2)))


# --------------------------------------------------------------------------- feasibility


def segment_feasibility(pitch_deg, airspeed_mps, segment_starts: Sequence[int],
                        holds: Callable[[float, float], bool]) -> tuple[bool, ...]:
    """Whether each setpoint segment asks only for pitch/airspeed pairs the aircraft can hold.

    :param pitch_deg: pitch setpoint per sample, deg.
    :param airspeed_mps: airspeed setpoint per sample, m/s, same length.
    :param segment_starts: start indices of the segments, first 0, strictly increasing.
    :param holds: ``holds(pitch_deg, airspeed_mps) -> bool``, e.g. an envelope's ``holds``.
    :return: one flag per segment: True when every pair in it holds (a moving setpoint is
        checked at every sample).
    """
    pairs = np.stack([np.asarray(pitch_deg, dtype=float), np.asarray(airspeed_mps, dtype=float)], axis=1)
    bounds = [int(i) for i in segment_starts] + [len(pairs)]
    if bounds[0] != 0 or any(b <= a for a, b in zip(bounds[:-1], bounds[1:])):
        raise ValueError(f"segment_starts must begin with 0 and increase within {len(pairs)} samples, "
                         f"got {list(segment_starts)}")
    # A step segment repeats one pair: ask once per distinct pair.
    return tuple(all(holds(float(p), float(v)) for p, v in np.unique(pairs[a:b], axis=0))
                 for a, b in zip(bounds[:-1], bounds[1:]))


# --------------------------------------------------------------------------- episodes



def episode_summary(
    t_s,
    signals: Mapping[str, np.ndarray],
    setpoints: Mapping,
    segment_starts: Sequence[int],
    actions,
    dt_s: float,
    ended_early: bool = False,
) -> dict:
    """Flat per-episode summary over all channels.

    :param t_s: 1-D sample times, s.
    :param signals: channel -> measured signal (roll/pitch in deg, airspeed in m/s).
    :param setpoints: channel -> scalar or array setpoint, same units.
    :param segment_starts: start indices of the setpoint segments, first 0.
    :param actions: array (T, K) of normalised actions.
    :param dt_s: control step, s.
    :param ended_early: the flight stopped before its end (the env terminated it): every
        success, Bøhn's and strict, is then False.
    :return: for each channel c: ``success_c`` and ``success_strict_c`` (every segment
        succeeds), ``rise_time_s_c``, ``settling_time_s_c``, ``overshoot_pct_c``,
        ``overshoot_c`` (in the channel's units), each the mean over the same segments, those
        where all four are defined (their number is ``transient_segments_c``; NaN when 0),
        and ``rmse_c``; plus ``success_all``, ``success_strict_all`` and ``control_variation``.
    """
    out: dict = {}
    rows = {}
    for c in CHANNELS:
        segs = channel_metrics(t_s, signals[c], setpoints[c], segment_starts, BAND[c])
        measured = [s for s in segs if s.transient]
        rows[c] = ChannelRow(all(s.success for s in segs) and not ended_early,
                             all(s.success_strict for s in segs) and not ended_early,
                             *(_nanmean(getattr(s, field) for s in measured) for field in TRANSIENT_FIELDS),
                             len(measured), rmse(signals[c], setpoints[c]))
        out.update(rows[c].items(c))
    out["success_all"] = all(rows[c].success for c in CHANNELS)
    out["success_strict_all"] = all(rows[c].success_strict for c in CHANNELS)
    out["control_variation"] = control_variation(actions, dt_s)
    return out


def aggregate(summaries: list[dict], terminations: dict[str, int] | None = None) -> dict:
    """Combine episode summaries into one JSON-ready table row.

    :param summaries: outputs of :func:`episode_summary`.
    :param terminations: optional termination-reason -> count, passed through.
    :return: ``{"episodes", "success", "success_strict", "rise_time_s", "settling_time_s",
        "overshoot_pct", "overshoot", "means_over", "rmse", "control_variation",
        "terminations"}``, and after ``success_strict`` ``"success_feasible"``,
        ``"success_strict_feasible"``, ``"feasible_flights"`` and ``"infeasible_segments"``
        when every summary carries ``infeasible_segments`` (see :func:`segment_feasibility`):
        both successes over the flights with no infeasible segment (None when there is none),
        their number, and the infeasible segments of all flights. Both successes are fractions over all episodes. Rise, settling and
        overshoot (% and units) of channel c are means over the same flights: those that
        succeeded on every channel (Bøhn's subset, as fixed-wing-gym's ``print_results``)
        and have a step on c with all four defined; ``means_over[c]`` counts them, and
        ``means_over["control_variation"]`` the flights behind that mean (the all-channel
        successes). RMSE, fwexp's addition, is over all episodes. None where no value exists.
    """
    result: dict = {"episodes": len(summaries)}
    for kind in ("success", "success_strict"):
        result[kind] = {c: _frac(summaries, ChannelRow.key(kind, c)) for c in (*CHANNELS, "all")}
    # labelled by evaluate from the envelope (section "Feasible setpoints" of docs/METRICS.md)
    if summaries and all("infeasible_segments" in s for s in summaries):
        feasible = [s for s in summaries if s["infeasible_segments"] == 0]
        for kind in ("success", "success_strict"):
            result[f"{kind}_feasible"] = {c: _frac(feasible, ChannelRow.key(kind, c)) for c in (*CHANNELS, "all")}
        result["feasible_flights"] = len(feasible)
        result["infeasible_segments"] = int(sum(s["infeasible_segments"] for s in summaries))
    successful = [s for s in summaries if s["success_all"]]
    measured = {c: [ChannelRow.of(s, c) for s in successful if ChannelRow.of(s, c).transient_segments > 0]
                for c in CHANNELS}
    for field in TRANSIENT_FIELDS:
        keys = UNIT_KEY if field == "overshoot" else {c: c for c in CHANNELS}
        result[field] = {keys[c]: _json_float(_nanmean(getattr(r, field) for r in measured[c])) for c in CHANNELS}
    cv = [s["control_variation"] for s in successful if math.isfinite(s["control_variation"])]
    result["means_over"] = {**{c: len(measured[c]) for c in CHANNELS}, "control_variation": len(cv)}
    result["rmse"] = {UNIT_KEY[c]: _json_float(_nanmean(ChannelRow.of(s, c).rmse for s in summaries)) for c in CHANNELS}
    result["control_variation"] = _json_float(_nanmean(cv))
    result["terminations"] = {str(k): int(v) for k, v in (terminations or {}).items()}
    return result
