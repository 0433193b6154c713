"""The env's argument and reset-option checks: each bad value raises ``ValueError`` with a
message that starts with the argument, e.g. ``options.setpoints[0].t_s must be >= 0 (got -5)``."""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from fwexp.envs import setpoints
from fwexp.envs.task import INITIAL_KEYS, check_airspeed
from fwexp.sim.aircraft import AircraftSpec

RESET_OPTIONS = ("initial", "setpoints", "sines")
INITIAL_LIMITS_DEG = {"roll_deg": 180.0, "pitch_deg": 90.0}  # |angle| of a start JSBSim's Euler angles can hold


def positive_int(value: Any, key: str) -> int:
    """A count or rate: an integer > 0 (an integral float such as 100.0 is taken)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not float(value).is_integer() or value <= 0:
        raise ValueError(f"{key} must be a positive integer (got {value!r})")
    return int(value)


def positive(value: Any, key: str) -> float:
    value = setpoints.finite(value, key)
    if value <= 0:
        raise ValueError(f"{key} must be > 0 (got {value:g})")
    return value


def episode_steps(control_hz: Any, sim_hz: Any, episode_s: Any) -> tuple[int, int, int]:
    """``(control_hz, sim_hz, control steps per episode)``, checked."""
    control_hz, sim_hz = positive_int(control_hz, "control_hz"), positive_int(sim_hz, "sim_hz")
    if sim_hz % control_hz:
        raise ValueError(f"sim_hz ({sim_hz}) must be a multiple of control_hz ({control_hz})")
    episode_s = positive(episode_s, "episode_s")
    if round(episode_s * control_hz) < 1:
        raise ValueError(f"episode_s must hold one control step at least (got {episode_s:g} s at {control_hz} Hz)")
    return control_hz, sim_hz, int(round(episode_s * control_hz))


def check_flags(flatten: Any, render_mode: Any, render_modes: list) -> None:
    if not isinstance(flatten, (bool, np.bool_)):
        raise ValueError(f"flatten must be True or False (got {flatten!r})")
    if render_mode is not None and render_mode not in render_modes:
        raise ValueError(f"render_mode: unsupported {render_mode!r} (allowed: None, {', '.join(render_modes)})")


def reset_options(options: Mapping | None, episode_s: float, aircraft: AircraftSpec) -> dict:
    """The reset options, checked before anything changes; a scheduled flight without
    ``initial`` gets ``initial = {}`` (trimmed level flight)."""
    options = setpoints.mapping({} if options is None else options, "options", RESET_OPTIONS)
    if "setpoints" in options and "sines" in options:
        raise ValueError("options: give 'setpoints' or 'sines', not both")
    if "setpoints" in options:
        options["setpoints"] = setpoints.check_points(options["setpoints"], episode_s, "options.setpoints")
    if "sines" in options:
        options["sines"] = setpoints.check_sines(options["sines"], "options.sines")
    given = options.get("initial")
    if given is None and ("setpoints" in options or "sines" in options):
        given = {}  # as a scenario file's flight: the command starts from trimmed level flight
    options["initial"] = None if given is None else _initial(given, aircraft)
    return options


def _initial(given: Any, aircraft: AircraftSpec) -> dict:
    given = setpoints.mapping(given, "options.initial", INITIAL_KEYS)
    given = {k: setpoints.finite(v, f"options.initial.{k}") for k, v in given.items()}
    for k, limit in INITIAL_LIMITS_DEG.items():
        if abs(given.get(k, 0.0)) > limit:
            raise ValueError(f"options.initial.{k} must lie in [-{limit:g}, {limit:g}] (got {given[k]:g})")
    if "airspeed_mps" in given:
        check_airspeed(aircraft, (given["airspeed_mps"],), "options.initial.airspeed_mps")
    return given


def delay_steps(value, control_hz: int) -> tuple[int, int]:
    """``action_delay_s`` (seconds, or a ``[min, max]`` range of them) as whole control steps."""
    pair = isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2
    lo, hi = value if pair else (value, value)
    if not (_seconds(lo) and _seconds(hi) and lo <= hi):
        raise ValueError(f"action_delay_s must be seconds >= 0 or a range [min, max] of them (got {value!r})")
    return round(lo * control_hz), round(hi * control_hz)


def _seconds(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value >= 0
