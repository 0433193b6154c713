"""The observation: its feature catalogue (Table I's clips and scales) and the history of rows.

Each control step the env hands over one raw row: the state (:data:`fwexp.sim.properties.STATE`),
the tracking errors, the previous action. When a feature asks for it, the observation appends
each error's exponential mean over ``error_avg_s`` (``<channel>_err_avg_<unit>``) or its integral
since the reset, held within ± the error's scale × ``error_avg_s`` (``<channel>_err_int_<unit·s>``):
the memory of a persistent error that a PID's integral has and ``history`` rows (50 ms) do not. With the
feature ``setpoint_in_envelope`` the env appends where the setpoint lies in the envelope
(:func:`envelope_position`): what a PID's throttle feed-forward knows. The features
pick their columns from this row by name (:func:`row_sources`), are clipped and scaled, and the
last ``history`` rows make the observation, oldest first.
"""
from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Sequence

import gymnasium as gym
import numpy as np

from fwexp.envs.channels import ERROR_KEYS
from fwexp.sim.aircraft import AircraftSpec
from fwexp.sim.properties import STATE_NAMES

ACTION_PREFIX = "action_"  # action_<channel>: the previous action of that channel
ENVELOPE_KEY = "setpoint_in_envelope"  # the setpoint's pitch in the envelope's range at its airspeed: envelope_position()
AVG_KEYS = tuple(k.replace("_err_", "_err_avg_", 1) for k in ERROR_KEYS)  # roll_err_avg_deg, ...: each error's mean
INT_UNITS = {"deg": "degs", "mps": "m"}  # an error's unit times the second: deg·s, (m/s)·s = m
INT_KEYS = tuple(f"{channel}_err_int_{INT_UNITS[unit]}" for channel, unit in (k.split("_err_") for k in ERROR_KEYS))
# roll_err_int_degs, pitch_err_int_degs, airspeed_err_int_m: each error's integral
MEMORY_KEYS = AVG_KEYS + INT_KEYS  # the features that read error_avg_s


@dataclass(frozen=True)
class Feature:
    """Clip to [lo, hi] (Table I constraints), then (x - center) / scale."""

    lo: float
    hi: float
    center: float = 0.0
    scale: float = 1.0


def feature_catalogue(aircraft: AircraftSpec, error_avg_s: float) -> dict[str, Feature]:
    """Every feature's clip and scale; an integral's bound and scale are its error's scale ×
    ``error_avg_s`` (the anti-windup of a PID's integral: it remembers that long at full error)."""
    v_lo, v_hi = aircraft.airspeed_mps
    v_mid, v_half = (v_lo + v_hi) / 2, max((v_hi - v_lo) / 2, 1.0)
    cat = {
        "roll_deg": Feature(-180, 180, 0, 180), "pitch_deg": Feature(-85, 85, 0, 85),
        "airspeed_mps": Feature(max(v_mid - 4 * v_half, 0), v_mid + 4 * v_half, v_mid, v_half),
        "p_dps": Feature(-720, 720, 0, 180), "q_dps": Feature(-720, 720, 0, 180), "r_dps": Feature(-720, 720, 0, 180),
        "alpha_deg": Feature(-45, 45, 0, 15), "beta_deg": Feature(-45, 45, 0, 15),
        "roll_err_deg": Feature(-180, 180, 0, 60), "pitch_err_deg": Feature(-120, 120, 0, 60),
        "airspeed_err_mps": Feature(-4 * v_half, 4 * v_half, 0, v_half),
    }
    cat.update({avg: cat[err] for err, avg in zip(ERROR_KEYS, AVG_KEYS)})  # a mean lies in its error's range
    for err, key in zip(ERROR_KEYS, INT_KEYS):
        bound = cat[err].scale * error_avg_s
        cat[key] = Feature(-bound, bound, 0.0, bound)
    cat[ENVELOPE_KEY] = Feature(-2, 2)  # beyond ±1: a setpoint outside the envelope
    cat.update({ACTION_PREFIX + c: Feature(-1, 1) for c in aircraft.channel_names})
    return cat


def row_sources(aircraft: AircraftSpec, envelope: bool = False) -> tuple[str, ...]:
    """Names of the raw row's columns: the state, the errors, the previous action per channel, the
    setpoint's place in the envelope when ``envelope``, the errors' means and integrals."""
    return (STATE_NAMES + ERROR_KEYS + tuple(ACTION_PREFIX + c for c in aircraft.channel_names)
            + ((ENVELOPE_KEY,) if envelope else ()) + MEMORY_KEYS)


def envelope_position(envelope, pitch_deg: float, airspeed_mps: float) -> float:
    """Where ``pitch_deg`` lies in the pitch range that ``envelope`` holds at ``airspeed_mps``
    (clamped into its airspeeds): -1 at its lowest pitch (the glide at idle), 1 at its highest
    (the climb at full throttle), linear between: how much throttle holding the setpoint takes,
    monotone in it (the X8's level trims lie about 0.2 above this line)."""
    lo_v, hi_v = envelope.airspeed_range_mps
    lo, hi = envelope.pitch_range(min(max(airspeed_mps, lo_v), hi_v))
    return 2.0 * (pitch_deg - lo) / (hi - lo) - 1.0 if hi > lo else 0.0


def feature_names(features: Sequence[str], catalogue: dict[str, Feature]) -> tuple[str, ...]:
    """``features`` with ``action`` expanded to every channel's; unknown names raise ValueError."""
    if isinstance(features, (str, bytes)) or not isinstance(features, (Sequence, np.ndarray)) or not len(features):
        raise ValueError(f"features must be a non-empty list of feature names (got {features!r})")
    actions = [n for n in catalogue if n.startswith(ACTION_PREFIX)]
    names = []
    for f in features:
        names += actions if f == "action" else [f]
    unknown = [n for n in names if n not in catalogue]
    if unknown:
        allowed = [n for n in catalogue if n not in actions]
        raise ValueError(f"features: unknown {unknown} (allowed: {', '.join(allowed)}, action)")
    return tuple(names)


class Observation:
    """The last ``history`` rows of the features, oldest first, as a float32 array of shape
    ``(history, N)`` (``(history * N,)`` with ``flatten``).

    The rows live twice in a ring of ``2 * history`` rows: the window of ``history`` rows that
    ends at the newest is the observation, one copy a step and no shift.

    :param dt_s: the control step, s.
    :param error_avg_s: time constant of the errors' exponential means, s (>= ``dt_s``), and the
        span that bounds their integrals; the means start at the first error, the integrals at 0,
        and both are computed only when a feature names one.
    """

    def __init__(self, aircraft: AircraftSpec, features: Sequence[str], history: int, flatten: bool,
                 dt_s: float = 0.01, error_avg_s: float = 2.0):
        if not error_avg_s >= dt_s:
            raise ValueError(f"error_avg_s must be >= the control step {dt_s:g} s (got {error_avg_s!r})")
        catalogue = feature_catalogue(aircraft, float(error_avg_s))
        self.names = feature_names(features, catalogue)
        self.wants_envelope = ENVELOPE_KEY in self.names  # the env then appends it to each row
        sources = row_sources(aircraft, self.wants_envelope)
        self._errors = slice(len(STATE_NAMES), len(STATE_NAMES) + len(ERROR_KEYS))  # their columns in the row
        # None: no feature reads a mean or an integral, and the policy does not depend on error_avg_s
        self.error_avg_s = float(error_avg_s) if any(n in MEMORY_KEYS for n in self.names) else None
        self._avg_gain = None if self.error_avg_s is None else dt_s / self.error_avg_s
        self._dt_s = dt_s
        self._int_bound = [catalogue[k].hi for k in INT_KEYS]
        self._avg, self._int = [0.0] * len(ERROR_KEYS), [0.0] * len(ERROR_KEYS)
        cols = [sources.index(n) for n in self.names]
        pick = operator.itemgetter(*cols)
        self._pick = pick if len(cols) > 1 else lambda row: (pick(row),)
        self.specs = spec = tuple(catalogue[n] for n in self.names)  # each feature's clip and scale, in order
        lo, hi = np.array([s.lo for s in spec]), np.array([s.hi for s in spec])
        center, inv_scale = np.array([s.center for s in spec]), 1.0 / np.array([s.scale for s in spec])
        self._bounds = [x.tolist() for x in (lo, hi, center, inv_scale)]
        self.history = history
        self.shape = (history * len(spec),) if flatten else (history, len(spec))
        self._ring = np.zeros((2 * history, len(spec)), dtype=np.float32)
        # Windows are taken from this view: rows, or flat values (a flat window needs no reshape).
        self._windows, self._unit = (self._ring.reshape(-1), len(spec)) if flatten else (self._ring, 1)
        self._newest = 0  # ring row of the newest row (also at + history)
        low = np.tile(((lo - center) * inv_scale).astype(np.float32), (history, 1)).reshape(self.shape)
        high = np.tile(((hi - center) * inv_scale).astype(np.float32), (history, 1)).reshape(self.shape)
        self.space = gym.spaces.Box(low, high, dtype=np.float32)

    def reset(self, raw: list) -> np.ndarray:
        """Every row of the history is the first one."""
        if self._avg_gain is not None:
            self._avg, self._int = raw[self._errors], [0.0] * len(ERROR_KEYS)
            raw = raw + self._avg + self._int
        self._ring[:] = self._features(raw)
        self._newest = self.history - 1
        return self.array()

    def push(self, raw: list) -> np.ndarray:
        """The observation with ``raw``'s row as the newest."""
        if self._avg_gain is not None:
            k, dt, errors = self._avg_gain, self._dt_s, raw[self._errors]
            self._avg = [m + k * (e - m) for m, e in zip(self._avg, errors)]
            # held within its bound as it sums, so that it unwinds as soon as the error turns
            self._int = [min(max(i + e * dt, -b), b) for i, e, b in zip(self._int, errors, self._int_bound)]
            raw = raw + self._avg + self._int
        ring, h = self._ring, self.history
        i = self._newest = (self._newest + 1) % h
        ring[i] = self._features(raw)
        ring[i + h] = ring[i]
        return self.array()

    def array(self) -> np.ndarray:
        start = (self._newest + 1) * self._unit
        return self._windows[start:start + self.history * self._unit].copy()

    def _features(self, raw: list) -> list:
        """One row: clip, then scale; NaN becomes 0 (the episode is ending anyway)."""
        return [((hi if v > hi else lo if v < lo else v if v == v else 0.0) - center) * inv
                for v, lo, hi, center, inv in zip(self._pick(raw), *self._bounds)]
