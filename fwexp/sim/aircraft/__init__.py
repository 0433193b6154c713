"""Aircraft descriptions: which JSBSim model, which control channels, which airspeeds.

One YAML file in ``conf/aircraft/`` describes an aircraft (``fwexp.envs.factory`` reads it);
its JSBSim model lives either here (``fwexp/sim/aircraft/<model>/``) or in the jsbsim
package's own collection.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from pathlib import Path

from fwexp.sim.perturb import Perturbation

ROOTS = ("fwexp", "jsbsim")
JSBSIM_ROOT_DIR = Path(__file__).resolve().parent.parent  # holds aircraft/<model>/<model>.xml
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
    perturb: Perturbation = field(default_factory=Perturbation)  # how the flown aircraft differs from the model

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
        if not isinstance(d.get("perturb"), Perturbation):
            d["perturb"] = Perturbation.from_dict(d.get("perturb"))
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown aircraft key(s) {sorted(unknown)} (allowed: {sorted(known)})")
        return cls(**d)


def aircraft_spec(aircraft: "str | Mapping | AircraftSpec") -> AircraftSpec:
    """An AircraftSpec from an option name of the bundled ``conf/aircraft/`` (the package's
    own copy in a wheel), a mapping as such a YAML holds it, or itself."""
    from fwexp import resources

    if isinstance(aircraft, AircraftSpec):
        return aircraft
    if isinstance(aircraft, str):
        aircraft = resources.load_option("aircraft", aircraft)
    return AircraftSpec.from_dict(dict(resources.plain_config(aircraft)))
