"""The tracked channels: the one definition of their names, units, keys and tolerance bands."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TrackedChannel:
    """One commanded quantity: its short name, its state/setpoint key (with unit) and its band.

    :param name: short name used in metrics and rewards (``roll``).
    :param key: the state and setpoint key, unit in the name (``roll_deg``).
    :param unit: printed unit (``deg``).
    :param band: tolerance band of the success metrics (Bøhn et al. 2019), in ``unit``.
    """

    name: str
    key: str
    unit: str
    band: float


TRACKED = (
    TrackedChannel("roll", "roll_deg", "deg", 5.0),
    TrackedChannel("pitch", "pitch_deg", "deg", 5.0),
    TrackedChannel("airspeed", "airspeed_mps", "m/s", 2.0),
)
CHANNELS = tuple(c.name for c in TRACKED)          # ("roll", "pitch", "airspeed")
SETPOINT_KEYS = tuple(c.key for c in TRACKED)     # ("roll_deg", "pitch_deg", "airspeed_mps")
BAND = {c.name: c.band for c in TRACKED}
UNITS = {c.name: c.unit for c in TRACKED}
KEYS = {c.name: c.key for c in TRACKED}
