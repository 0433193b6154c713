"""The observation: its feature catalogue (Table I's clips and scales) and the history of rows.

Each control step the env hands over one raw row, named by :func:`row_sources`: the state
(:data:`fwexp.sim.properties.STATE`), the tracking errors, the previous action. The features
pick their columns from it by name, are clipped and scaled, and the last ``history`` rows make
the observation, oldest first.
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
DEFAULT_FEATURES = ("roll_deg", "pitch_deg", "airspeed_mps", "p_dps", "q_dps", "r_dps", "alpha_deg",
                    "beta_deg", "roll_err_deg", "pitch_err_deg", "airspeed_err_mps", "action")


@dataclass(frozen=True)
class Feature:
    """Clip to [lo, hi] (Table I constraints), then (x - center) / scale."""

    lo: float
    hi: float
    center: float = 0.0
    scale: float = 1.0


def feature_catalogue(aircraft: AircraftSpec) -> dict[str, Feature]:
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
    cat.update({ACTION_PREFIX + c: Feature(-1, 1) for c in aircraft.channel_names})
    return cat


def row_sources(aircraft: AircraftSpec) -> tuple[str, ...]:
    """Names of the raw row's columns: the state, the errors, the previous action per channel."""
    return STATE_NAMES + ERROR_KEYS + tuple(ACTION_PREFIX + c for c in aircraft.channel_names)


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
    """

    def __init__(self, aircraft: AircraftSpec, features: Sequence[str], history: int, flatten: bool):
        catalogue = feature_catalogue(aircraft)
        self.names = feature_names(features, catalogue)
        sources = row_sources(aircraft)
        cols = [sources.index(n) for n in self.names]
        pick = operator.itemgetter(*cols)
        self._pick = pick if len(cols) > 1 else lambda row: (pick(row),)
        spec = [catalogue[n] for n in self.names]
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
        self._ring[:] = self._features(raw)
        self._newest = self.history - 1
        return self.array()

    def push(self, raw: list) -> np.ndarray:
        """The observation with ``raw``'s row as the newest."""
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
