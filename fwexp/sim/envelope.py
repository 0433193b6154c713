"""The flight envelope: which (pitch, airspeed) pairs an aircraft can hold in steady flight.

With throttle as its only speed control, an aircraft holds a pitch at an airspeed only if
some flight-path angle gamma balances thrust, drag and weight there with every control
within its limits. Wings level, pitch = alpha + gamma; the lowest pitch is the glide at the
throttle's minimum, the highest the climb at its maximum (unless the elevator meets a limit
first).

:func:`compute_envelope` starts at each airspeed of the aircraft's range from JSBSim's own
longitudinal trim of level flight, then solves the steady equilibrium (u-dot = w-dot = q-dot
= 0 on JSBSim's model) at each throttle limit for alpha, gamma and elevator. Solving at the
limit, rather than bisecting JSBSim's trim over gamma, gives the same X8 boundaries
(tests/test_envelope.py) and also the C172P's, where JSBSim's trim stops converging short of
the limits (docs/ENVELOPE.md). The same equilibrium with the turn rates of a coordinated turn
at bank phi (load factor 1/cos phi) gives the banked envelope; JSBSim's turn trim would need
a rudder, which the X8 lacks.

:func:`envelope` computes once per aircraft, altitude, rate and bank and caches in the process
and on disk (``$XDG_CACHE_HOME/fwexp``, else ``~/.cache/fwexp``), under a hash of everything the
numbers depend on, the model files included.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from fwexp.sim.aircraft import AircraftSpec, aircraft_spec
from fwexp.sim.simulation import InitialState, Simulation, TrimError, TrimPoint, quiet_stdout

METHOD_VERSION = 1        # bump when the computation changes: every disk cache is then stale
POINTS = 21               # airspeeds across the aircraft's range (0.5 m/s apart on the X8)
GAMMA_LIMIT_DEG = 45.0    # flight-path angles beyond are not searched
GAMMA_STEP_DEG = 2.0      # where level flight does not trim, the next start tried is this much steeper
CONTINUATION_STEPS = 4    # the throttle walks from the level trim to its limit in this many solves
MAX_NEWTON_STEP = np.array([2.0, 4.0, 0.1])  # largest Newton step: alpha deg, gamma deg, command
G_MPS2 = 9.80665          # standard gravity, for the turn rate g tan(phi) / V


class EnvelopeError(ValueError):
    """An envelope that cannot be computed or read; the message names the argument."""


def _spec(aircraft) -> AircraftSpec:
    """Names, mappings or specs, as everywhere; a random perturbation's spread is dropped: the
    envelope is the undrawn aircraft's (its fixed factors), one cache entry for every spread."""
    spec = aircraft_spec(aircraft)
    return replace(spec, perturb=spec.perturb.fixed())


@dataclass(frozen=True)
class Envelope:
    """The steady pitch range at each airspeed, linearly interpolated between the trims.

    :param airspeeds_mps: the airspeeds trimmed, increasing.
    :param pitch_min_deg: lowest holdable pitch at each (NaN: none holdable).
    :param pitch_max_deg: highest holdable pitch at each.
    :param altitude_m: altitude above sea level of the trims.
    :param aircraft: the aircraft's name.
    :param bank_deg: roll angle of the steady coordinated turn (0: wings level).
    """

    airspeeds_mps: tuple
    pitch_min_deg: tuple
    pitch_max_deg: tuple
    altitude_m: float
    aircraft: str
    bank_deg: float = 0.0

    def __post_init__(self):
        n = len(self.airspeeds_mps)
        if n < 1 or len(self.pitch_min_deg) != n or len(self.pitch_max_deg) != n:
            raise EnvelopeError("envelope: airspeeds_mps, pitch_min_deg, pitch_max_deg need the same length >= 1")
        if np.any(np.diff(self.airspeeds_mps) <= 0):
            raise EnvelopeError("envelope: airspeeds_mps must increase")

    @property
    def airspeed_range_mps(self) -> tuple[float, float]:
        return float(self.airspeeds_mps[0]), float(self.airspeeds_mps[-1])

    def pitch_range(self, airspeed_mps: float) -> tuple[float, float]:
        """``(lo, hi)`` holdable pitch in deg at ``airspeed_mps``; NaN outside the trimmed airspeeds."""
        v = float(airspeed_mps)
        lo_v, hi_v = self.airspeed_range_mps
        if not lo_v <= v <= hi_v:
            return math.nan, math.nan
        return (float(np.interp(v, self.airspeeds_mps, self.pitch_min_deg)),
                float(np.interp(v, self.airspeeds_mps, self.pitch_max_deg)))

    def holds(self, pitch_deg: float, airspeed_mps: float, margin_deg: float = 0.0) -> bool:
        """True if steady flight at ``pitch_deg`` and ``airspeed_mps`` lies inside the envelope
        by at least ``margin_deg`` (False outside the trimmed airspeeds)."""
        lo, hi = self.pitch_range(airspeed_mps)
        return lo + margin_deg <= pitch_deg <= hi - margin_deg  # NaN compares False

    def clamp_airspeed(self, pitch_deg: float, airspeed_mps: float, margin_deg: float = 0.0,
                       resolution_mps: float = 0.01) -> float:
        """The holdable airspeed nearest to ``airspeed_mps`` for ``pitch_deg`` (itself if it holds).

        When no airspeed holds that pitch, the airspeed that comes closest (the pitch then
        stays outside the envelope by the least possible).

        :param resolution_mps: spacing of the airspeeds searched.
        """
        if self.holds(pitch_deg, airspeed_mps, margin_deg):
            return float(airspeed_mps)
        lo_v, hi_v = self.airspeed_range_mps
        speeds = np.linspace(lo_v, hi_v, max(int(round((hi_v - lo_v) / resolution_mps)) + 1, 1))
        lo = np.interp(speeds, self.airspeeds_mps, self.pitch_min_deg) + margin_deg
        hi = np.interp(speeds, self.airspeeds_mps, self.pitch_max_deg) - margin_deg
        miss_deg = np.nan_to_num(np.maximum.reduce([lo - pitch_deg, pitch_deg - hi, np.zeros_like(lo)]), nan=np.inf)
        candidates = np.flatnonzero(miss_deg <= miss_deg.min())
        return float(speeds[candidates[np.argmin(np.abs(speeds[candidates] - airspeed_mps))]])

    def intersect(self, other: "Envelope") -> "Envelope":
        """The pairs both envelopes hold (same aircraft, altitude and airspeeds); its
        ``bank_deg`` is the larger of the two."""
        if (other.aircraft, other.altitude_m, other.airspeeds_mps) != (self.aircraft, self.altitude_m, self.airspeeds_mps):
            raise EnvelopeError("envelope: intersect needs the same aircraft, altitude_m and airspeeds_mps")
        return Envelope(self.airspeeds_mps, tuple(np.fmax(self.pitch_min_deg, other.pitch_min_deg).tolist()),
                        tuple(np.fmin(self.pitch_max_deg, other.pitch_max_deg).tolist()), self.altitude_m,
                        self.aircraft, max(abs(self.bank_deg), abs(other.bank_deg)))

    def to_dict(self) -> dict:
        """Plain JSON-able form; NaN written as null."""
        out = asdict(self)
        for key in ("airspeeds_mps", "pitch_min_deg", "pitch_max_deg"):
            out[key] = [None if math.isnan(x) else float(x) for x in out[key]]
        return out

    @classmethod
    def from_dict(cls, d: Mapping) -> "Envelope":
        known = set(cls.__dataclass_fields__)
        unknown, missing = set(d) - known, {"airspeeds_mps", "pitch_min_deg", "pitch_max_deg", "altitude_m",
                                            "aircraft"} - set(d)
        if unknown or missing:
            raise EnvelopeError(f"envelope: unknown keys {sorted(unknown)} / missing keys {sorted(missing)}")
        d = dict(d)
        for key in ("airspeeds_mps", "pitch_min_deg", "pitch_max_deg"):
            d[key] = tuple(math.nan if x is None else float(x) for x in d[key])
        return cls(**d)


# ------------------------------------------------------------------------------ the equilibrium
def turn_state(airspeed_mps: float, bank_deg: float, alpha_deg: float, gamma_deg: float,
               altitude_m: float) -> InitialState:
    """Steady flight at flight-path angle gamma in a coordinated turn at bank phi (no sideslip,
    turn rate g tan(phi) / V); phi = 0 is wings level, where pitch = alpha + gamma.

    Pitch solves V sin(gamma) = u sin(theta) - w cos(phi) cos(theta), the climb rate of the
    body velocities (u, 0, w) at alpha; the body rates are the turn rate about the vertical.
    """
    a, phi, g = (math.radians(x) for x in (alpha_deg, bank_deg, gamma_deg))
    c_u, c_w = math.cos(a), math.sin(a) * math.cos(phi)
    theta = math.atan2(c_w, c_u) + math.asin(math.sin(g) / math.hypot(c_u, c_w))
    omega = G_MPS2 * math.tan(phi) / airspeed_mps
    return InitialState(roll_deg=bank_deg, pitch_deg=math.degrees(theta), airspeed_mps=airspeed_mps,
                        alpha_deg=alpha_deg, altitude_m=altitude_m,
                        p_dps=math.degrees(-omega * math.sin(theta)),
                        q_dps=math.degrees(omega * math.sin(phi) * math.cos(theta)),
                        r_dps=math.degrees(omega * math.cos(phi) * math.cos(theta)))


def equilibrium(sim: Simulation, airspeed_mps: float, bank_deg: float, altitude_m: float, held: Mapping,
                free: str, guess: Sequence[float], iterations: int = 20) -> tuple[float, float, float] | None:
    """``(alpha_deg, gamma_deg, value of channel free)`` of steady flight with the other channels
    at ``held``: Newton on JSBSim's (u-dot, w-dot, q-dot) with a finite-difference Jacobian.
    None if it does not converge. The lateral balance is left out (a flying wing has no rudder
    to zero r-dot in a turn); it does not change the longitudinal forces.

    :param held: channel -> command of every channel but ``free``.
    :param free: the channel solved for (elevator, or throttle where the elevator is at a limit).
    :param guess: starting ``(alpha_deg, gamma_deg, value)``.
    """
    def residual(x):
        state = turn_state(airspeed_mps, bank_deg, x[0], x[1], altitude_m)
        return np.array(sim.accelerations(state, {**held, free: x[2]}))

    x = np.array(guess, dtype=float)
    steps = np.array([1e-3, 1e-3, 1e-4])  # deg, deg, command
    for _ in range(iterations):
        f = residual(x)
        if np.max(np.abs(f)) < 1e-7:  # m/s^2 and rad/s^2
            return float(x[0]), float(x[1]), float(x[2])
        jac = np.column_stack([(residual(x + np.eye(3)[j] * steps[j]) - f) / steps[j] for j in range(3)])
        try:
            dx = np.linalg.solve(jac, f)
        except np.linalg.LinAlgError:
            return None
        x = x - dx / max(1.0, float(np.max(np.abs(dx) / MAX_NEWTON_STEP)))  # damped: stay near the model's range
        if not np.all(np.isfinite(x)) or abs(x[1]) > GAMMA_LIMIT_DEG:
            return None
    return None


def _level_start(sim: Simulation, airspeed_mps: float, altitude_m: float) -> TrimPoint | None:
    """JSBSim's own trim nearest to level flight (gamma 0, ±2, ±4, ... deg), within the limits."""
    for k in range(int(GAMMA_LIMIT_DEG / GAMMA_STEP_DEG) + 1):
        for gamma in ((0.0,) if k == 0 else (-k * GAMMA_STEP_DEG, k * GAMMA_STEP_DEG)):
            try:
                trim = sim.trim_longitudinal(airspeed_mps, altitude_m, gamma)
            except TrimError:
                continue
            if _within(sim.aircraft, trim.commands):
                return trim
    return None


def _within(aircraft: AircraftSpec, commands: Mapping) -> bool:
    return all(c.min - 1e-9 <= commands[c.name] <= c.max + 1e-9 for c in aircraft.channels if c.name in commands)


def boundary(sim: Simulation, airspeed_mps: float, bank_deg: float, altitude_m: float, start: TrimPoint,
             side: str) -> tuple[float, float, dict] | None:
    """``(alpha_deg, gamma_deg, commands)`` at the lowest (``side="min"``) or highest (``"max"``)
    steady flight-path angle: the throttle at that limit, unless the elevator reaches one of
    its limits first; then the elevator holds that limit and the throttle is solved.
    The throttle walks from the level trim's to the limit (continuation), each solve starting
    from the last. None if no equilibrium within the limits is found.
    """
    channels = {c.name: c for c in sim.aircraft.channels}
    throttle, elevator = channels["throttle"], channels["elevator"]
    others = {name: 0.0 for name in channels if name not in ("throttle", "elevator")}
    limit = throttle.min if side == "min" else throttle.max
    last = (start.alpha_deg, start.gamma_deg, start.commands["elevator"])
    last_throttle = start.commands["throttle"]
    for value in np.linspace(last_throttle, limit, CONTINUATION_STEPS + 1)[1:]:
        held = {**others, "throttle": float(value)}
        x = equilibrium(sim, airspeed_mps, bank_deg, altitude_m, held, "elevator", last)
        if x is None or not elevator.min <= x[2] <= elevator.max:
            heading_up = (x[2] if x is not None else 2 * last[2] - start.commands["elevator"]) > last[2]
            held = {**others, "elevator": elevator.max if heading_up else elevator.min}
            y = equilibrium(sim, airspeed_mps, bank_deg, altitude_m, held, "throttle", (last[0], last[1], last_throttle))
            if y is None or not throttle.min <= y[2] <= throttle.max:
                return None
            return y[0], y[1], {**held, "throttle": y[2]}
        last, last_throttle = x, float(value)
    return last[0], last[1], {**others, "throttle": limit, "elevator": last[2]}


def _pitch_bounds_deg(sim: Simulation, v: float, bank_deg: float, alt: float) -> tuple[float, float]:
    start = _level_start(sim, v, alt)
    if start is None:
        return math.nan, math.nan
    out = []
    for side in ("min", "max"):
        b = boundary(sim, v, bank_deg, alt, start, side)
        out.append(math.nan if b is None else turn_state(v, bank_deg, b[0], b[1], alt).pitch_deg)
    return out[0], out[1]


# ------------------------------------------------------------------------------------- computing
_quiet_stdout = quiet_stdout  # a sweep fails JSBSim's trim on purpose at every boundary


def compute_envelope(aircraft: "str | Mapping | AircraftSpec", altitude_m: float = 1000.0, sim_hz: int = 500,
                     bank_deg: float = 0.0, points: int = POINTS) -> Envelope:
    """The envelope from the model, without any cache (a fraction of a second).

    :param aircraft: a name of ``conf/aircraft/``, a mapping, or an AircraftSpec.
    :param altitude_m: altitude above sea level.
    :param sim_hz: JSBSim rate (the actuators' discrete filters depend on it).
    :param bank_deg: roll of a steady coordinated turn; 0 is wings level.
    :param points: airspeeds across the aircraft's range.
    """
    spec = _spec(aircraft)
    if points < 1:
        raise EnvelopeError(f"points must be >= 1 (got {points})")
    if not 0.0 <= abs(bank_deg) < 80.0:
        raise EnvelopeError(f"bank_deg must be within ±80 (got {bank_deg})")
    lo, hi = spec.airspeed_mps
    speeds = np.linspace(lo, hi, points) if hi > lo and points > 1 else np.array([lo])
    sim = Simulation(spec, sim_hz)
    with _quiet_stdout():
        bounds = [_pitch_bounds_deg(sim, float(v), float(bank_deg), float(altitude_m)) for v in speeds]
    pitch_lo, pitch_hi = (tuple(b[k] for b in bounds) for k in (0, 1))
    return Envelope(tuple(float(v) for v in speeds), pitch_lo, pitch_hi, float(altitude_m), spec.name,
                    float(bank_deg))


# --------------------------------------------------------------------------------------- caching
def cache_dir() -> Path:
    """``$XDG_CACHE_HOME/fwexp``, else ``~/.cache/fwexp``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "fwexp"


def _model_files(spec: AircraftSpec) -> list[Path]:
    """The files of the aircraft's JSBSim model directory (the XML, its engines, systems)."""
    model_dir = Path(spec.jsbsim_root) / "aircraft" / spec.model
    return sorted(p for p in model_dir.rglob("*") if p.is_file() and "__pycache__" not in p.parts)


def cache_key(spec: AircraftSpec, altitude_m: float, sim_hz: int, bank_deg: float, points: int = POINTS) -> str:
    """A hash of everything the numbers depend on: a model edit changes it."""
    import jsbsim

    h = hashlib.sha256()
    h.update(json.dumps({"method": METHOD_VERSION, "jsbsim": jsbsim.__version__, "spec": asdict(spec),
                         "altitude_m": float(altitude_m), "sim_hz": int(sim_hz), "bank_deg": float(bank_deg),
                         "points": int(points)}, sort_keys=True).encode())
    for path in _model_files(spec):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _write_atomic(path: Path, text: str) -> None:
    """Write to a temporary file beside ``path``, then rename: readers never see half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def load_or_compute(spec: AircraftSpec, altitude_m: float, sim_hz: int, bank_deg: float, directory: Path) -> Envelope:
    """The envelope from ``directory`` if a file with its key is there, else computed and stored."""
    path = Path(directory) / f"envelope_{spec.name}_{cache_key(spec, altitude_m, sim_hz, bank_deg)}.json"
    with contextlib.suppress(OSError, ValueError, KeyError, TypeError):  # unreadable: compute anew
        return Envelope.from_dict(json.loads(path.read_text()))
    env = compute_envelope(spec, altitude_m, sim_hz, bank_deg)
    with contextlib.suppress(OSError):  # a read-only cache only costs the next process a recompute
        _write_atomic(path, json.dumps(env.to_dict(), indent=1))
    return env


@lru_cache(maxsize=64)
def _cached(spec: AircraftSpec, altitude_m: float, sim_hz: int, bank_deg: float, directory: str) -> Envelope:
    return load_or_compute(spec, altitude_m, sim_hz, bank_deg, Path(directory))


def envelope(aircraft: "str | Mapping | AircraftSpec", altitude_m: float = 1000.0, sim_hz: int = 500,
             bank_deg: float = 0.0) -> Envelope:
    """The envelope, computed once per (aircraft, altitude, rate, bank) and cached in the
    process and on disk (:func:`cache_dir`).

    :param aircraft: a name of ``conf/aircraft/``, a mapping, or an AircraftSpec.
    :param altitude_m: altitude above sea level.
    :param sim_hz: JSBSim rate.
    :param bank_deg: roll of a steady coordinated turn; 0 is wings level.
    """
    return _cached(_spec(aircraft), float(altitude_m), int(sim_hz), float(bank_deg), str(cache_dir()))


BANK_STEP_DEG = 15.0  # spacing of the banks a roll range is checked at


def envelope_for_roll(aircraft: "str | Mapping | AircraftSpec", altitude_m: float = 1000.0, sim_hz: int = 500,
                      roll_max_deg: float = 0.0) -> Envelope:
    """The pairs held at every bank from 0 to ``roll_max_deg``: the intersection of the
    envelopes at banks BANK_STEP_DEG apart (the envelope changes smoothly and little with bank,
    docs/ENVELOPE.md), each cached as :func:`envelope`.

    :param roll_max_deg: the largest |roll| of the setpoints checked.
    """
    roll_max_deg = abs(float(roll_max_deg))
    banks = np.linspace(0.0, roll_max_deg, int(math.ceil(roll_max_deg / BANK_STEP_DEG)) + 1)
    out = envelope(aircraft, altitude_m, sim_hz, 0.0)
    for bank in banks[1:]:
        out = out.intersect(envelope(aircraft, altitude_m, sim_hz, round(float(bank), 6)))
    return out


__all__ = ["envelope_for_roll", "Envelope", "EnvelopeError", "compute_envelope", "envelope", "cache_dir", "cache_key",
           "load_or_compute", "boundary", "equilibrium", "turn_state"]
