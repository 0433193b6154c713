"""The typed rows of an episode summary (:func:`fwexp.eval.metrics.episode_summary`): what each
value is, and the one place that spells its key in the flat, JSON-ready summary."""
from __future__ import annotations

from dataclasses import astuple, dataclass, fields
from typing import Mapping


@dataclass(frozen=True)
class ChannelRow:
    """One channel's part of an episode summary. The flat summary (JSON-ready, one key per
    value) names each field ``<field>_<channel>`` (``rmse_roll``): :meth:`key` is the one
    place that spells it, :meth:`of` the one reader."""

    success: bool
    success_strict: bool
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    overshoot: float  # in the channel's unit
    transient_segments: int  # the segments the four above are means over
    rmse: float

    @staticmethod
    def key(field: str, channel: str) -> str:
        return f"{field}_{channel}"

    @classmethod
    def of(cls, summary: Mapping, channel: str) -> ChannelRow:
        return cls(*(summary[cls.key(f.name, channel)] for f in fields(cls)))

    def items(self, channel: str):
        """``(key, value)`` of each field, in the summary's order."""
        return zip((self.key(f.name, channel) for f in fields(self)), astuple(self))
