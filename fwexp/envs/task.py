"""What an episode asks of the aircraft: where it starts, the setpoints it flies, and when and at
what cost it ends early. :class:`fwexp.envs.attitude.AttitudeEnv` *has* a :class:`Task`, as
gym-jsbsim's envs have theirs; the env flies, the task draws and judges.

Bad values raise ``ValueError`` with a message that starts with the argument's name.
"""
from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from fwexp import resources
from fwexp.envs import setpoints
from fwexp.sim.aircraft import AircraftSpec
from fwexp.sim.envelope import Envelope, envelope_for_roll
from fwexp.sim.properties import STATE_INDEX
from fwexp.sim.simulation import InitialState

# The task an env flies where it is not told otherwise: its values live in that option's YAML only.
DEFAULT_TASK = "attitude"  # conf/task/attitude.yaml: the paper's (Zhen et al. 2020, Table I)
INITIAL_KEYS = ("roll_deg", "pitch_deg", "airspeed_mps", "p_dps", "q_dps", "r_dps")  # ranges of the start
SETPOINT_RANGE_KEYS = ("roll_deg", "pitch_deg", "airspeed_mps")  # ranges of the setpoints
SETPOINT_OPTION_KEYS = ("envelope", "margin_deg", "changes", "min_hold_s")  # the rest of ``setpoint``
# How the random setpoint draw treats the flight envelope (fwexp.sim.envelope); conf/task/attitude.yaml says why.
ENVELOPE_MODES = ("ignore", "resample", "clamp")
# What an early end does: end (no more), penalty (what flying on would have earned at the least),
# none (the paper's: only the ground or a non-finite state end a flight, with that penalty).
TERMINATION_MODES = ("end", "penalty", "none")
MAX_SETPOINT_DRAWS = 1000  # resample gives up after this many draws (the ranges were checked at construction)
GROUND_M = 0.0             # altitude above ground that ends any flight
# Columns of the state row (fwexp.sim.properties.STATE) that the limits judge.
_PITCH, _ALTITUDE = STATE_INDEX["pitch_deg"], STATE_INDEX["altitude_m"]
_P, _Q, _R = STATE_INDEX["p_dps"], STATE_INDEX["q_dps"], STATE_INDEX["r_dps"]


@functools.cache
def _default_task() -> dict:
    return resources.load_option("task", DEFAULT_TASK)


def task_defaults() -> dict:
    """The values of ``conf/task/attitude.yaml`` (a fresh copy): what an env is not given, it takes
    from there, as Hydra would compose it (``task: attitude``)."""
    return copy.deepcopy(_default_task())


def task_arguments(given: Mapping) -> dict:
    """Every task keyword of :class:`fwexp.envs.attitude.AttitudeEnv`: ``given``, the rest from
    :func:`task_defaults`; an unknown keyword is refused as Python refuses one."""
    defaults = task_defaults()
    unknown = [k for k in given if k not in defaults]
    if unknown:
        raise TypeError(f"AttitudeEnv() got an unexpected keyword argument {unknown[0]!r} "
                        f"(task keys: {', '.join(defaults)})")
    return {**defaults, **given}


@dataclass(frozen=True)
class Limits:
    """Table I's constraints: beyond them an episode ends early (unless termination is ``none``)."""

    max_pitch_deg: float
    max_rate_dps: float
    altitude_floor_m: float


class Task:
    """Start and setpoint draws, early ends and their cost.

    :param aircraft: the aircraft flown (its airspeed range bounds the draws).
    :param episode_s: the episode's length, s.
    :param initial: uniform ranges of the start (INITIAL_KEYS), the rest :func:`task_defaults`'.
    :param setpoint: uniform ranges of the setpoints (SETPOINT_RANGE_KEYS) and SETPOINT_OPTION_KEYS,
        the rest :func:`task_defaults`'.
    :param termination: one of TERMINATION_MODES.
    :param limits: where an episode ends early.
    """

    def __init__(self, aircraft: AircraftSpec, episode_s: float, initial: Mapping | None, setpoint: Mapping | None,
                 termination: str, limits: Limits):
        if termination not in TERMINATION_MODES:
            raise ValueError(f"termination: unknown {termination!r} (allowed: {', '.join(TERMINATION_MODES)})")
        self.aircraft, self.episode_s, self.termination, self.limits = aircraft, float(episode_s), termination, limits
        defaults = _default_task()
        self.initial_ranges = _ranges(aircraft, defaults["initial"], initial, "initial")
        given = setpoints.mapping(setpoint or {}, "setpoint", (*SETPOINT_RANGE_KEYS, *SETPOINT_OPTION_KEYS))
        setpoint = {**defaults["setpoint"], **given}
        self.envelope_mode, self.margin_deg = _envelope_options(setpoint)
        self.changes, self.min_hold_s = _change_options(setpoint, self.episode_s)
        self.setpoint_ranges = _ranges(aircraft, {k: defaults["setpoint"][k] for k in SETPOINT_RANGE_KEYS}, setpoint,
                                       "setpoint")
        check_airspeed(aircraft, self.initial_ranges["airspeed_mps"], "initial.airspeed_mps")
        self.full_ranges = (self.initial_ranges, self.setpoint_ranges)  # set_level narrows the draws
        self.envelope: Envelope | None = None

    def attach_envelope(self, altitude_m: float, sim_hz: int) -> None:
        """The pairs holdable at every roll of the setpoint range (computed once, cached on disk);
        for ``resample``, a grid over the ranges must hit it, or no draw ever would."""
        if self.envelope_mode == "ignore":
            return
        roll_max_deg = max(abs(x) for x in self.setpoint_ranges["roll_deg"])
        env = envelope_for_roll(self.aircraft, altitude_m, sim_hz, roll_max_deg)
        if self.envelope_mode == "resample":
            pitches, speeds = (np.linspace(*self.setpoint_ranges[k], 41) for k in ("pitch_deg", "airspeed_mps"))
            if not any(env.holds(p, v, self.margin_deg) for p in pitches for v in speeds):
                raise ValueError(f"setpoint: no pitch {list(self.setpoint_ranges['pitch_deg'])} and airspeed "
                                 f"{list(self.setpoint_ranges['airspeed_mps'])} pair lies inside the {self.aircraft.name} "
                                 f"envelope with margin_deg {self.margin_deg}")
        self.envelope = env

    def set_level(self, level: float) -> None:
        """Draw from ``level`` (0..1] of each range's width about its midpoint; 1: the full ranges."""
        level = setpoints.finite(level, "level")
        if not 0.0 < level <= 1.0:
            raise ValueError(f"level must be in (0, 1] (got {level:g})")
        self.initial_ranges = {k: _about_mid(r, level) for k, r in self.full_ranges[0].items()}
        self.setpoint_ranges = {k: _about_mid(r, level) for k, r in self.full_ranges[1].items()}

    # --- draws --------------------------------------------------------------------------
    def initial_state(self, rng: np.random.Generator, given: Mapping | None, altitude_m: float) -> InitialState:
        """The start: ``given`` (checked reset options; the rest trimmed level flight at mid
        airspeed), else drawn from the initial ranges."""
        if given is not None:
            lo, hi = self.aircraft.airspeed_mps
            return InitialState(altitude_m=altitude_m, **{"airspeed_mps": (lo + hi) / 2, **dict(given)})
        draw = {k: float(rng.uniform(*r)) for k, r in self.initial_ranges.items()}
        return InitialState(altitude_m=altitude_m, **draw)

    def schedule(self, rng: np.random.Generator, options: Mapping, init: InitialState, steps: int,
                 dt_s: float) -> setpoints.Schedule:
        """The setpoint at each of ``steps`` control steps: the options' commands, else drawn."""
        start = (0.0, init.pitch_deg, init.airspeed_mps)
        if "setpoints" in options:
            return setpoints.piecewise(options["setpoints"], steps, dt_s, start)
        if "sines" in options:
            return setpoints.sines(options["sines"], steps, dt_s, start)
        first = self._draw_setpoint(rng)
        if self.changes == (0, 0):  # one setpoint: no draw spent on changes, as before they existed
            return setpoints.constant(first, steps)
        points = [{"t_s": 0.0, **dict(zip(setpoints.SETPOINT_KEYS, first))}]
        for t_s in self._change_times(rng):
            points.append({"t_s": t_s, **dict(zip(setpoints.SETPOINT_KEYS, self._draw_setpoint(rng)))})
        return setpoints.piecewise(points, steps, dt_s, start)

    def _change_times(self, rng: np.random.Generator) -> list[float]:
        """Times of an episode's setpoint changes: each setpoint held ``min_hold_s`` at least,
        the spare time spread uniformly (sorted uniform draws over it)."""
        count = int(rng.integers(self.changes[0], self.changes[1] + 1))
        spare_s = self.episode_s - (count + 1) * self.min_hold_s
        offsets_s = np.sort(rng.uniform(0.0, spare_s, count))
        return [round(float((j + 1) * self.min_hold_s + u), 2) for j, u in enumerate(offsets_s)]

    def _draw_setpoint(self, rng: np.random.Generator) -> list:
        """One random [roll, pitch, airspeed] from the ranges, treated as ``envelope_mode`` says."""
        def draw():
            return [float(rng.uniform(*self.setpoint_ranges[k])) for k in setpoints.SETPOINT_KEYS]

        target = draw()
        if self.envelope_mode == "resample":
            for _ in range(MAX_SETPOINT_DRAWS - 1):
                if self.envelope.holds(target[1], target[2], self.margin_deg):
                    return target
                target = draw()
            if not self.envelope.holds(target[1], target[2], self.margin_deg):
                raise ValueError(f"setpoint: no draw of {MAX_SETPOINT_DRAWS} lay inside the envelope "
                                 f"(margin_deg {self.margin_deg}); widen the ranges or lower the margin")
        elif self.envelope_mode == "clamp":
            target[2] = self.envelope.clamp_airspeed(target[1], target[2], self.margin_deg)
        return target

    # --- early ends ---------------------------------------------------------------------
    def end_reason(self, ran: bool, s: list) -> str | None:
        """Why the flight ends now (state ``s`` in STATE order), or None."""
        if not ran or not math.isfinite(sum(s)):
            return "non_finite"
        if self.termination == "none":  # the paper's: the flight goes on through any attitude
            return "ground" if s[_ALTITUDE] <= GROUND_M else None
        lim = self.limits
        if abs(s[_PITCH]) > lim.max_pitch_deg:
            return "pitch_limit"
        if max(abs(s[_P]), abs(s[_Q]), abs(s[_R])) > lim.max_rate_dps:
            return "rate_limit"
        if s[_ALTITUDE] < lim.altitude_floor_m:
            return "altitude_floor"
        return None

    def early_end_cost(self, steps_left: int, worst_step: float, alive: float) -> float:
        """Added to the step that ends a flight early: flying on would have earned at least
        ``worst_step + alive`` a step, so with ``penalty`` or ``none`` ending early never pays."""
        if self.termination == "end":
            return 0.0
        return max(steps_left, 0) * min(worst_step + alive, 0.0)


def check_airspeed(aircraft: AircraftSpec, airspeed_mps: Sequence[float], key: str) -> None:
    """Starts outside the trimmed range are refused: the trim table ends there, and JSBSim
    would start a wing at any speed (-5 m/s gives alpha = -176 deg)."""
    lo, hi = aircraft.airspeed_mps
    if min(airspeed_mps) < lo or max(airspeed_mps) > hi:
        got = airspeed_mps[0] if len(airspeed_mps) == 1 else list(airspeed_mps)
        raise ValueError(f"{key} must lie in {aircraft.name}'s airspeed range [{lo:g}, {hi:g}] m/s (got {got})")


def _ranges(aircraft: AircraftSpec, defaults: Mapping, given: Mapping | None, key: str) -> dict:
    """``[min, max]`` per name; null (airspeed only) means the aircraft's airspeed range."""
    ranges = {**defaults, **setpoints.mapping(given or {}, key, tuple(defaults))}
    out = {}
    for name, value in ranges.items():
        where = f"{key}.{name}"
        if value is None and name == "airspeed_mps":
            out[name] = tuple(aircraft.airspeed_mps)
            continue
        if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or len(value) != 2:
            raise ValueError(f"{where} must be [min, max] (got {value!r})")
        lo, hi = (setpoints.finite(v, where) for v in value)
        if lo > hi:
            raise ValueError(f"{where}: min {lo} > max {hi}")
        out[name] = (lo, hi)
    return out


def _envelope_options(setpoint: dict) -> tuple[str, float]:
    """Pops ``envelope`` and ``margin_deg`` from the setpoint mapping; the rest are ranges."""
    mode = setpoint.pop("envelope")
    margin_deg = float(setpoint.pop("margin_deg"))
    if mode not in ENVELOPE_MODES:
        raise ValueError(f"setpoint.envelope: unknown '{mode}' (allowed: {', '.join(ENVELOPE_MODES)})")
    if not margin_deg >= 0.0:
        raise ValueError(f"setpoint.margin_deg must be >= 0 (got {margin_deg})")
    return mode, margin_deg


def _change_options(setpoint: dict, episode_s: float) -> tuple[tuple[int, int], float]:
    """Pops ``changes`` ([min, max] setpoint changes per drawn episode) and ``min_hold_s``."""
    changes = setpoint.pop("changes")
    min_hold_s = setpoints.finite(setpoint.pop("min_hold_s"), "setpoint.min_hold_s")
    if isinstance(changes, (str, bytes)) or not isinstance(changes, (Sequence, np.ndarray)) or len(changes) != 2 \
            or not all(isinstance(c, (int, np.integer)) and not isinstance(c, bool) for c in changes) \
            or not 0 <= changes[0] <= changes[1]:
        raise ValueError(f"setpoint.changes must be [min, max], integers 0 <= min <= max (got {changes!r})")
    if min_hold_s <= 0:
        raise ValueError(f"setpoint.min_hold_s must be > 0 (got {min_hold_s:g})")
    if changes[1] and (changes[1] + 1) * min_hold_s > episode_s:  # one setpoint fits any episode
        raise ValueError(f"setpoint.changes: {changes[1] + 1} setpoints held {min_hold_s:g} s each "
                         f"(setpoint.min_hold_s) do not fit in episode_s {episode_s:g}")
    return (int(changes[0]), int(changes[1])), min_hold_s


def _about_mid(lo_hi: tuple[float, float], level: float) -> tuple[float, float]:
    mid, half = (lo_hi[0] + lo_hi[1]) / 2, (lo_hi[1] - lo_hi[0]) / 2
    return mid - level * half, mid + level * half
