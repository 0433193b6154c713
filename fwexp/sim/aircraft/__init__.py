"""Aircraft descriptions: which JSBSim model, which control channels, which airspeeds.

One YAML file in ``conf/aircraft/`` describes an aircraft; its JSBSim model lives either
here (``fwexp/sim/aircraft/<model>/``) or in the jsbsim package's own collection.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import yaml

from fwexp.resources import JSBSIM_ROOT_DIR, group_file

ROOTS = ("fwexp", "jsbsim")
REQUIRED_CHANNELS = ("aileron", "elevator", "throttle")


@dataclass(frozen=True)
class Channel:
    """One actuator command: normalised action [-1, 1] -> [min, max] of ``property``."""

    name: str
    property: str
    min: float
    max: float


@dataclass(frozen=True)
class AircraftSpec:
    name: str
    model: str
    root: str = "fwexp"
    airspeed_mps: tuple[float, float] = (15.0, 25.0)
    start_engines: bool = False
    channels: tuple[Channel, ...] = field(default_factory=tuple)

    def __post_init__(self):
        if self.root not in ROOTS:
            raise ValueError(f"aircraft.root must be one of {ROOTS} (got '{self.root}')")
        lo, hi = self.airspeed_mps
        if not 0 < lo <= hi:
            raise ValueError(f"aircraft.airspeed_mps must be 0 < min <= max (got {list(self.airspeed_mps)})")
        names = [c.name for c in self.channels]
        missing = [c for c in REQUIRED_CHANNELS if c not in names]
        if missing:
            raise ValueError(f"aircraft.channels lacks {missing} (needs {list(REQUIRED_CHANNELS)})")

    @property
    def channel_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.channels)

    @property
    def jsbsim_root(self) -> str:
        if self.root == "fwexp":
            return str(JSBSIM_ROOT_DIR)
        import jsbsim

        return jsbsim.get_default_root_dir()

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "AircraftSpec":
        d = dict(d)
        d["channels"] = tuple(Channel(**c) for c in d.get("channels", ()))
        d["airspeed_mps"] = tuple(d.get("airspeed_mps", (15.0, 25.0)))
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown aircraft key(s) {sorted(unknown)} (allowed: {sorted(known)})")
        return cls(**d)


def load_aircraft(aircraft: "str | Mapping | AircraftSpec") -> AircraftSpec:
    """An AircraftSpec from a name (``conf/aircraft/NAME.yaml``), a mapping, or itself."""
    if isinstance(aircraft, AircraftSpec):
        return aircraft
    if isinstance(aircraft, str):
        with open(group_file("aircraft", aircraft)) as f:
            aircraft = yaml.safe_load(f)
    return AircraftSpec.from_dict(_plain(aircraft))


def _plain(d):
    """DictConfig -> dict without importing omegaconf when it is not in use."""
    if hasattr(d, "_metadata"):
        from omegaconf import OmegaConf

        return OmegaConf.to_container(d, resolve=True)
    return dict(d)
