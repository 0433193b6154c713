"""The tracked channels: the one definition of their names, units, keys and tolerance bands."""
from __future__ import annotations

from dataclasses import dataclass

from fwexp.sim.properties import STATE_INDEX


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
ERROR_KEYS = tuple(c.key.replace("_", "_err_", 1) for c in TRACKED)  # ("roll_err_deg", ..., "airspeed_err_mps")
_STATE_COLS = tuple(STATE_INDEX[k] for k in SETPOINT_KEYS)  # each channel's column in a state row


def tracking_errors(setpoint: list, state: list) -> list:
    """Setpoint minus state per channel (CHANNELS order), roll wrapped to ±180°; ``state`` is a
    row of :data:`fwexp.sim.properties.STATE`."""
    roll, pitch, airspeed = _STATE_COLS
    return [(setpoint[0] - state[roll] + 180.0) % 360.0 - 180.0, setpoint[1] - state[pitch],
            setpoint[2] - state[airspeed]]
