"""A thin wrapper around one in-process JSBSim instance (``jsbsim.FGFDMExec``)."""
from __future__ import annotations

import bisect
import contextlib
import os
import sys
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from fwexp.sim import perturb, properties
from fwexp.sim.aircraft import AircraftSpec
from fwexp.sim.units import FT_PER_M, M_PER_FT

os.environ.setdefault("JSBSIM_DEBUG", "0")  # must be set before the first FGFDMExec
import jsbsim  # noqa: E402

_INTEGRATORS = tuple(
    f"simulation/integrator/{kind}/{axis}"
    for kind in ("rate", "position")
    for axis in ("rotational", "translational")
)
_TRIM_CMD = {"elevator": "fcs/pitch-trim-cmd-norm", "aileron": "fcs/roll-trim-cmd-norm"}


_NED = ("north", "east", "down")
ENGINE_SETTLE_S = 5.0  # a piston engine's rpm settles to its throttle within a few seconds
# Longest step of the frozen warm-up. The Dryden filters and engines integrate with the live
# step; actuators keep their load-time coefficients but hold constant commands, so a coarse
# step only saves time, as long as it stays below the shortest Dryden time constant.
WARMUP_DT_S = 0.05


def ned_to_body(roll_deg: float, pitch_deg: float, heading_deg: float) -> np.ndarray:
    """Rotation matrix taking a NED vector into body axes (3-2-1 Euler angles)."""
    (cf, sf), (ct, st), (cp, sp) = ((np.cos(a), np.sin(a)) for a in np.radians([roll_deg, pitch_deg, heading_deg]))
    return np.array([
        [ct * cp, ct * sp, -st],
        [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct],
        [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct],
    ])


class TrimError(RuntimeError):
    pass


@contextlib.contextmanager
def quiet_stdout():
    """Silence C stdout: JSBSim's trim prints each failure there, and some fail on purpose
    (the envelope's boundaries, a perturbed aircraft near its stall)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@dataclass(frozen=True)
class InitialState:
    """Where an episode starts; angles in degrees, rates in deg/s."""

    roll_deg: float = 0.0
    pitch_deg: float = 0.0
    airspeed_mps: float = 20.0
    p_dps: float = 0.0
    q_dps: float = 0.0
    r_dps: float = 0.0
    alpha_deg: float = 0.0
    heading_deg: float = 0.0
    altitude_m: float = 1000.0


@dataclass(frozen=True)
class TrimPoint:
    airspeed_mps: float
    alpha_deg: float
    commands: dict  # channel name -> property value (property units, e.g. throttle 0..1)
    gamma_deg: float = 0.0  # flight-path angle; wings level, pitch = alpha + gamma


class Simulation:
    """One JSBSim instance at ``sim_hz``; ``sim[prop]`` reads and writes properties.

    Every load applies ``perturbation`` (at first the aircraft's fixed perturbation; the env sets
    a random draw before a reload): trims, envelopes and flights all see the perturbed model.
    """

    def __init__(self, aircraft: AircraftSpec, sim_hz: int, outputs: tuple = ()):
        self.aircraft = aircraft
        self.sim_hz = int(sim_hz)
        self.outputs = tuple(str(f) for f in outputs)  # JSBSim output directive files, applied at every load
        self.perturbation = aircraft.perturb.fixed()
        self._load()
        self._default_integrators = [self.fdm[p] for p in _INTEGRATORS]

    def _load(self) -> None:
        fdm = jsbsim.FGFDMExec(self.aircraft.jsbsim_root)
        fdm.set_debug_level(0)
        fdm.disable_output()  # stock models carry <output> blocks that would write files
        fdm.set_dt(1.0 / self.sim_hz)  # before loading: filters fix their coefficients at load time
        for directive in self.outputs:  # before loading, as JSBSim asks (fwexp.eval.flightgear)
            if not fdm.set_output_directive(directive):
                raise ValueError(f"JSBSim could not read the output directive file {directive}")
        if not fdm.load_model(self.aircraft.model):
            raise ValueError(f"JSBSim could not load aircraft model '{self.aircraft.model}' from {self.aircraft.jsbsim_root}")
        if self.outputs:
            fdm.enable_output()
        perturb.apply(fdm, self.perturbation, self.aircraft.name)
        if self.aircraft.perturb.is_random:
            perturb.check_random(fdm, self.aircraft.perturb, self.aircraft.name)
        self.fdm = fdm
        self._pm = fdm.get_property_manager()

    def __getitem__(self, prop: str) -> float:
        return self.fdm[prop]

    def __setitem__(self, prop: str, value: float) -> None:
        self.fdm[prop] = value

    def getter(self, prop: str):
        """A fast bound reader of one property (skips the name lookup on the hot path)."""
        return self._pm.get_node(prop, True).get_double_value

    def setter(self, prop: str):
        return self._pm.get_node(prop, True).set_double_value

    def run(self, steps: int) -> bool:
        run = self.fdm.run
        for _ in range(steps):
            if not run():
                return False
        return True

    def reload(self) -> None:
        """A fresh FGFDMExec (about 2 ms) before each episode.

        JSBSim's initial-condition setters and models keep round-off and filter states from
        the previous flight; the same seed must replay the same flight bit for bit. Getters
        and setters taken before a reload are stale after it.
        """
        self._load()

    def reset(self, state: InitialState, commands: dict) -> None:
        """``reload`` then ``start`` in calm air."""
        self.reload()
        self.start(state, commands)

    def start(self, state: InitialState, commands: dict, warmup_s: float = 0.0) -> None:
        """Put the aircraft at ``state`` with actuators settled at ``commands`` (channel->value).

        The airspeed, alpha and sideslip in ``state`` are relative to the air around the
        aircraft at t = 0, mean wind and turbulence included: an aircraft that has been flying
        moves with the slow part of the turbulence, it is not struck by all of it at once.
        ``warmup_s`` runs the wind (and any engine) with the state frozen before that.
        """
        mean_ned_fps = self._wind_ned_fps("wind")  # set by the wind model before start()
        self._hold(commands)
        self._start_at(state, mean_ned_fps, mean_ned_fps)
        settle_s = max(warmup_s, ENGINE_SETTLE_S if self.aircraft.start_engines else 0.0)
        if settle_s > 0:
            self.run_frozen(settle_s, self._warmup_dt_s())
            self._start_at(state, self._wind_ned_fps("total-wind"), mean_ned_fps)

    def _warmup_dt_s(self) -> float:
        """At most the yaw-gust time constant 3b/(pi V) of JSBSim's Dryden model at the top
        airspeed: its discrete filter (1 - dt/tau) stays in [0, 1) for any aircraft."""
        span_ft, v_fps = self[properties.WINGSPAN], self.aircraft.airspeed_mps[1] * FT_PER_M
        return min(WARMUP_DT_S, 3.0 * span_ft / (np.pi * v_fps))

    def _start_at(self, state: InitialState, air_ned_fps, mean_ned_fps) -> None:
        self._set_ic(state, air_ned_fps)
        self._run_ic_settled()
        for axis, value in zip(_NED, mean_ned_fps):  # run_ic replaces the mean wind by the IC's (none)
            self[f"atmosphere/wind-{axis}-fps"] = value
        # One pass of every model at dt = 0 (as run_ic does inside): air data see the wind,
        # nothing advances, turbulence filters included.
        self.fdm.suspend_integration()
        self.fdm.run()
        self.fdm.resume_integration()

    def _wind_ned_fps(self, kind: str) -> list:
        return [self[f"atmosphere/{kind}-{axis}-fps"] for axis in _NED]

    def _run_ic_settled(self) -> None:
        """run_ic with every actuator at its command: in trim mode JSBSim's actuators pass
        their input through and restart their lags from it (the X8's lags are all actuators)."""
        self.fdm.set_trim_status(True)
        self.fdm.run_ic()
        self.fdm.set_trim_status(False)

    def trim(self, airspeed_mps: float, altitude_m: float = 1000.0) -> TrimPoint:
        """Wings-level steady flight: JSBSim's longitudinal trim, then aileron for zero roll acceleration.

        JSBSim's full trim also needs a rudder, which a flying wing lacks; the aileron step
        balances the propeller torque so the trimmed aircraft does not roll off.
        """
        self.trim_longitudinal(airspeed_mps, altitude_m)
        self._trim_roll()
        return self._trim_point(airspeed_mps, 0.0)

    def trim_longitudinal(self, airspeed_mps: float, altitude_m: float = 1000.0, gamma_deg: float = 0.0) -> TrimPoint:
        """JSBSim's longitudinal trim (alpha, throttle, pitch trim) wings level at flight-path angle ``gamma_deg``.

        JSBSim keeps the flight-path angle of the initial condition while it moves alpha, and
        keeps its controls within their limits (throttle 0..1, pitch trim -1..1): a flight
        that needs more fails with :class:`TrimError`.

        :param airspeed_mps: true airspeed.
        :param altitude_m: altitude above sea level.
        :param gamma_deg: flight-path angle, + climbing.
        """
        self._set_ic(InitialState(airspeed_mps=airspeed_mps, altitude_m=altitude_m, alpha_deg=2.0,
                                  pitch_deg=2.0 + gamma_deg))
        for c in self.aircraft.channels:
            self[c.property] = 0.0
        for prop in _TRIM_CMD.values():
            self[prop] = 0.0
        self.fdm.run_ic()
        if self.aircraft.start_engines:
            self[properties.ENGINES_RUNNING] = -1
        try:
            self[properties.TRIM] = 0
        except Exception as exc:  # JSBSim raises a bare RuntimeError subclass
            raise TrimError(f"JSBSim trim failed for {self.aircraft.name} at {airspeed_mps} m/s, "
                            f"gamma {gamma_deg} deg: {exc}") from exc
        return self._trim_point(airspeed_mps, gamma_deg)

    def _trim_point(self, airspeed_mps: float, gamma_deg: float) -> TrimPoint:
        commands = {c.name: self[c.property] for c in self.aircraft.channels}
        for name, prop in _TRIM_CMD.items():
            commands[name] += self[prop]
        return TrimPoint(airspeed_mps, self[properties.ALPHA.path], commands, gamma_deg)

    def accelerations(self, state: InitialState, commands: dict) -> tuple[float, float, float]:
        """Body accelerations (u-dot, w-dot in m/s^2, q-dot in rad/s^2) at ``state`` in calm air,
        with ``commands`` (channel -> value) held, actuators at their commands and engines at
        steady state; nothing is integrated. A steady flight has all three zero.
        """
        self._hold(commands)
        self._set_ic(state)
        self._run_ic_settled()
        if self.aircraft.start_engines:  # the thrust of a piston engine depends on its rpm
            self.fdm.get_propulsion().get_steady_state()
            self.fdm.suspend_integration()
            self.fdm.run()
            self.fdm.resume_integration()
        return (self["accelerations/udot-ft_sec2"] * M_PER_FT, self["accelerations/wdot-ft_sec2"] * M_PER_FT,
                self["accelerations/qdot-rad_sec2"])

    def _trim_roll(self, iterations: int = 8) -> None:
        # Each evaluation re-runs the initial condition, so it must hold the trimmed state.
        for ic, prop in (("vt-fps", properties.AIRSPEED.path), ("alpha-deg", properties.ALPHA.path),
                         ("theta-deg", properties.PITCH.path)):
            self[f"ic/{ic}"] = self[prop]

        def pdot(trim_cmd):
            self[_TRIM_CMD["aileron"]] = trim_cmd
            self._run_ic_settled()
            return self[properties.PDOT]

        a0, a1 = 0.0, 0.01
        f0, f1 = pdot(a0), pdot(a1)
        for _ in range(iterations):
            if abs(f1) < 1e-4 or f1 == f0:
                break
            a0, a1, f0 = a1, a1 - f1 * (a1 - a0) / (f1 - f0), f1
            f1 = pdot(a1)

    def _set_ic(self, s: InitialState, wind_ned_fps=(0.0, 0.0, 0.0)) -> None:
        fdm = self.fdm
        fdm["ic/h-sl-ft"] = s.altitude_m * FT_PER_M
        fdm["ic/phi-deg"] = s.roll_deg
        fdm["ic/theta-deg"] = s.pitch_deg
        fdm["ic/psi-true-deg"] = s.heading_deg
        v_fps, alpha_rad = s.airspeed_mps * FT_PER_M, np.radians(s.alpha_deg)
        air_body_fps = np.array([v_fps * np.cos(alpha_rad), 0.0, v_fps * np.sin(alpha_rad)])
        ground_body_fps = air_body_fps + ned_to_body(s.roll_deg, s.pitch_deg, s.heading_deg) @ np.asarray(wind_ned_fps)
        for axis, value in zip("uvw", ground_body_fps):
            fdm[f"ic/{axis}-fps"] = value
        fdm["ic/p-rad_sec"] = np.radians(s.p_dps)
        fdm["ic/q-rad_sec"] = np.radians(s.q_dps)
        fdm["ic/r-rad_sec"] = np.radians(s.r_dps)

    def run_frozen(self, seconds: float, dt_s: float | None = None) -> None:
        """Run every model but the integrators for ``seconds``: the aircraft state stays put.

        JSBSim's integrator type 0 (eNone) computes derivatives without integrating them,
        so actuators settle and turbulence filters build up around a fixed initial state.
        """
        if seconds <= 0:
            return
        dt_s = dt_s or 1.0 / self.sim_hz
        for p in _INTEGRATORS:
            self.fdm[p] = 0
        self.fdm.set_dt(dt_s)
        self.run(int(round(seconds / dt_s)))
        self.fdm.set_dt(1.0 / self.sim_hz)
        for p, v in zip(_INTEGRATORS, self._default_integrators):
            self.fdm[p] = v

    def _hold(self, commands: dict) -> None:
        """Set each channel's command (trim offsets zero) and start any engine."""
        for name, value in commands.items():
            self[self._channel_property(name)] = value
        for prop in _TRIM_CMD.values():
            self[prop] = 0.0
        if self.aircraft.start_engines:
            self[properties.ENGINES_RUNNING] = -1

    def _channel_property(self, name: str) -> str:
        for c in self.aircraft.channels:
            if c.name == name:
                return c.property
        raise KeyError(f"aircraft {self.aircraft.name} has no channel '{name}'")


@dataclass(frozen=True)
class TrimTable:
    """Trim points across an airspeed range, linearly interpolated."""

    airspeed_mps: np.ndarray
    alpha_deg: np.ndarray
    commands: dict  # channel -> array over airspeed

    def at(self, airspeed_mps: float) -> TrimPoint:
        v = float(airspeed_mps)
        alpha_deg, *commands = interp_columns(v, self._lists[0], self._lists[1:])
        return TrimPoint(v, alpha_deg, dict(zip(self.commands, commands)))

    def values_at(self, airspeed_mps: float, columns: list) -> list[float]:
        """``at(airspeed_mps)``'s values of ``columns`` (from :meth:`columns`), bit for bit, with
        one search of the table: a controller reads a few of them every step."""
        return interp_columns(float(airspeed_mps), self._lists[0], columns)

    def columns(self, *names: str) -> list:
        """The table's columns by name (``alpha_deg`` or a channel), for :meth:`values_at`."""
        by_name = dict(zip(("alpha_deg", *self.commands), self._lists[1:]))
        return [by_name[n] for n in names]

    @cached_property
    def _lists(self) -> list:
        """The table as lists of floats, made once: a controller reads it every step."""
        return [list(map(float, a)) for a in (self.airspeed_mps, self.alpha_deg, *self.commands.values())]


def interp_columns(x: float, xs: list, columns) -> list[float]:
    """``np.interp(x, xs, ys)`` for one float in each ``ys`` of ``columns`` (lists over ``xs``), bit
    for bit (its ends held outside ``xs``), searching ``xs`` once: a tenth of numpy's cost on a scalar."""
    if x >= xs[-1]:
        return [ys[-1] for ys in columns]
    if not x >= xs[0]:  # below, or NaN: np.interp gives ys[0] below and NaN for NaN
        return [ys[0] if x < xs[0] else x for ys in columns]
    j = bisect.bisect_right(xs, x) - 1
    if xs[j] == x:
        return [ys[j] for ys in columns]
    dx, k = xs[j + 1] - xs[j], x - xs[j]
    return [(ys[j + 1] - ys[j]) / dx * k + ys[j] for ys in columns]


@lru_cache(maxsize=32)
def trim_table(aircraft: AircraftSpec, sim_hz: int, altitude_m: float, points: int = 11) -> TrimTable:
    """Trim once per process for each aircraft, rate and altitude; every env reuses it.

    Airspeeds where the aircraft does not trim (a perturbed one near its stall) are left out, the
    table then holds its end values beyond them; TrimError only when none trims.
    """
    sim = Simulation(aircraft, sim_hz)
    lo, hi = aircraft.airspeed_mps
    trims, errors = [], []
    with quiet_stdout():
        for v in (np.linspace(lo, hi, points) if hi > lo else [lo]):
            try:
                trims.append(sim.trim(float(v), altitude_m))
            except TrimError as exc:
                errors.append(exc)
    if not trims:
        raise errors[0]
    speeds = np.array([t.airspeed_mps for t in trims])
    return TrimTable(
        airspeed_mps=speeds,
        alpha_deg=np.array([t.alpha_deg for t in trims]),
        commands={c: np.array([t.commands[c] for t in trims]) for c in aircraft.channel_names},
    )


__all__ = ["Simulation", "InitialState", "TrimPoint", "TrimTable", "TrimError", "trim_table"]
