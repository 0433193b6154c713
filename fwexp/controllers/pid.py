"""A cascaded PID autopilot in the style of PX4's (and ArduPlane's) fixed-wing attitude control.

Structure, per control step (see docs/PID.md):

1. **Angle loops** (P): roll and pitch errors -> Euler-rate setpoints ``error / tc_s``,
   limited to ``rate_max_dps``. The coordinated-turn yaw rate ``g tan(phi) cos(theta) / V``
   is the third Euler rate (PX4's yaw controller).
2. **Euler -> body rates** (PX4): ``p = phi_dot - sin(theta) psi_dot``,
   ``q = cos(phi) theta_dot + sin(phi) cos(theta) psi_dot`` (the turn compensation),
   ``r = -sin(phi) theta_dot + cos(phi) cos(theta) psi_dot``.
3. **Rate loops** (P + I + FF): ``u = s^2 (P e + I int e) + s FF rate_sp`` with the airspeed
   scaler ``s = V_ref / V``: a surface's moment grows with dynamic pressure (V^2) while the
   steady rate a deflection holds grows with V, hence s^2 on the loop and s on the FF (PX4).
   Integrators are clamped to ``i_max`` and frozen while the output is saturated in the
   direction the error pushes (anti-windup).
4. **Airspeed -> throttle** (PI) around the trimmed throttle at the airspeed setpoint, plus
   ``climb_ff * sin(gamma_sp)`` with ``gamma_sp = pitch_sp - alpha_trim``: the weight
   component a climb adds to the drag (the feed-forward of PX4's TECS).
5. **Trim feed-forward**: elevator and aileron start from their trimmed values at the
   measured airspeed (PX4's airspeed-dependent trim), so integrators only carry the rest.

Loop outputs are normalised actions in "moment sense" (positive = positive roll, pitch, yaw
moment); ``signs`` maps them onto each surface's convention (+elevator = nose down).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Mapping

import numpy as np

from fwexp.envs.factory import deep_merge
from fwexp.sim.aircraft import AircraftSpec
from fwexp.sim.simulation import TrimTable, trim_table

G_MPS2 = 9.80665
KNOWN_CHANNELS = ("aileron", "elevator", "throttle", "rudder")
YAW_MODES = ("off", "damper", "coordinated")
CONFIG_KEYS = ("type", "trim_feedforward", "gains")  # of conf/controller/pid.yaml


# --------------------------------------------------------------------------- gains (plain data)
@dataclass(frozen=True)
class LoopGains:
    """One P + I + feed-forward loop; output in normalised action units at ``V_ref``."""

    p: float = 0.0      # per unit of error (rad/s for rate loops, m/s for airspeed)
    i: float = 0.0      # per unit of error x second
    ff: float = 0.0     # per unit of setpoint (rate loops: per rad/s of body-rate setpoint)
    i_max: float = 0.3  # limit of |integrator output|, normalised action units


@dataclass(frozen=True)
class AxisGains:
    """Angle error -> Euler-rate setpoint (P = 1 / tc_s), then the body-rate loop."""

    tc_s: float = 0.5            # angle-loop time constant, s
    rate_max_dps: float = 60.0   # limit of the body-rate setpoint, deg/s
    rate: LoopGains = field(default_factory=LoopGains)


@dataclass(frozen=True)
class YawGains:
    """Rudder: off, a yaw damper (r -> 0) or turn coordination (r -> g tan(phi) cos(theta) / V)."""

    mode: str = "off"
    beta_gain: float = 0.0       # rad/s of yaw-rate setpoint per rad of sideslip (drives beta -> 0)
    rate_max_dps: float = 60.0   # limit of the yaw-rate setpoint, deg/s
    rate: LoopGains = field(default_factory=LoopGains)


@dataclass(frozen=True)
class PIDGains:
    roll: AxisGains = field(default_factory=AxisGains)
    pitch: AxisGains = field(default_factory=AxisGains)
    yaw: YawGains = field(default_factory=YawGains)
    airspeed: LoopGains = field(default_factory=LoopGains)   # m/s error -> normalised throttle
    airspeed_filter_s: float = 0.0       # low-pass time constant on the measured airspeed (turbulence), s
    climb_ff: float = 0.0                # throttle per unit sin(commanded flight-path angle): climbs need thrust
    turn_compensation: bool = True       # add the coordinated-turn yaw rate to the p, q setpoints
    turn_roll_max_deg: float = 60.0      # |roll| used in the turn terms is clipped here (tan blows up)
    airspeed_ref_mps: float | None = None     # V_ref of the scaler; None: middle of the aircraft's range
    scaler_airspeed_mps: tuple | None = None  # [min, max] V used by the scaler; None: aircraft range
    signs: Mapping[str, float] = field(
        default_factory=lambda: {"aileron": 1.0, "elevator": -1.0, "rudder": -1.0})

    def __post_init__(self):
        if self.yaw.mode not in YAW_MODES:
            raise ValueError(f"controller gains yaw.mode: '{self.yaw.mode}' (allowed: {', '.join(YAW_MODES)})")
        for name in ("roll", "pitch"):
            if getattr(self, name).tc_s <= 0:
                raise ValueError(f"controller gains {name}.tc_s must be > 0 (got {getattr(self, name).tc_s})")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "PIDGains":
        return _build(cls, d, "controller.gains")


def _build(cls, d: Mapping[str, Any], key: str):
    """A (nested) gains dataclass from a mapping; unknown keys fail naming their path."""
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(d) - set(known))
    if unknown:
        raise ValueError(f"{key}: unknown {unknown} (allowed: {', '.join(known)})")
    defaults = cls()
    kwargs = {}
    for name, value in d.items():
        sub = getattr(defaults, name)
        if is_dataclass(sub) and isinstance(value, Mapping):
            value = _build(type(sub), value, f"{key}.{name}")
        elif name == "signs":
            value = {**defaults.signs, **value}
        kwargs[name] = value
    return cls(**kwargs)


def merge_gains(sections: Mapping[str, Any], aircraft: str) -> dict:
    """``default`` deep-merged with the aircraft's own section (either may be missing)."""
    return deep_merge(dict(sections.get("default") or {}), dict(sections.get(aircraft) or {}))


# --------------------------------------------------------------------------- one loop
class PILoop:
    """P + I + FF with a clamped, conditionally frozen integrator (the anti-windup)."""

    def __init__(self, gains: LoopGains, dt_s: float):
        self.gains, self.dt_s = gains, float(dt_s)
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0      # integrator output at V_ref, normalised action units
        self._saturated = 0.0    # sign of the last saturation (0: none)

    def __call__(self, setpoint: float, measured: float, scaler: float = 1.0, bias: float = 0.0) -> float:
        g = self.gains
        error = setpoint - measured
        if self._saturated * error <= 0.0:  # freeze while the error would drive further into the limit
            self.integral = clamp(self.integral + g.i * error * self.dt_s, -g.i_max, g.i_max)
        raw = bias + scaler * scaler * (g.p * error + self.integral) + scaler * g.ff * setpoint
        self._saturated = (1.0 if raw > 0 else -1.0) if abs(raw) > 1.0 else 0.0
        return clamp(raw, -1.0, 1.0)


# --------------------------------------------------------------------------- kinematics
def euler_to_body_rates(phi_dot: float, theta_dot: float, psi_dot: float, phi: float, theta: float):
    """Body rates (p, q, r) from Euler-angle rates, all rad and rad/s."""
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    return phi_dot - st * psi_dot, cp * theta_dot + sp * ct * psi_dot, -sp * theta_dot + cp * ct * psi_dot


def coordinated_yaw_rate(phi: float, theta: float, airspeed_mps: float, roll_max_rad: float) -> float:
    """Yaw rate of a turn without side force, rad/s (PX4's yaw controller)."""
    return G_MPS2 * math.tan(clamp(phi, -roll_max_rad, roll_max_rad)) * math.cos(theta) / airspeed_mps


def clamp(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` for one number (NaN passes), without numpy's per-call cost:
    the PID clips a dozen scalars a step."""
    x = float(x)
    return lo if x < lo else hi if x > hi else x


def _wrap_deg(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


# --------------------------------------------------------------------------- the controller
class PIDController:
    """Cascaded attitude + airspeed autopilot; see the module docstring.

    :param aircraft: the aircraft spec (channels and airspeed range).
    :param dt_s: control step, s.
    :param gains: :class:`PIDGains`.
    :param trim: trim table for the feed-forward (``fwexp.sim.simulation.trim_table``);
        None: no feed-forward (trim, climb), the integrators carry it.
    """

    def __init__(self, aircraft: AircraftSpec, dt_s: float, gains: PIDGains, trim: TrimTable | None = None):
        unknown = [c for c in aircraft.channel_names if c not in KNOWN_CHANNELS]
        if unknown:
            raise ValueError(f"PIDController cannot drive channel(s) {unknown} of {aircraft.name} "
                             f"(knows {', '.join(KNOWN_CHANNELS)})")
        self.aircraft, self.dt_s, self.gains, self.trim = aircraft, float(dt_s), gains, trim
        lo, hi = aircraft.airspeed_mps
        self.airspeed_ref_mps = float(gains.airspeed_ref_mps or (lo + hi) / 2)
        self.scaler_airspeed_mps = tuple(gains.scaler_airspeed_mps or (lo, hi))
        self._cmd_lo = {c.name: c.min for c in aircraft.channels}
        self._cmd_span = {c.name: c.max - c.min for c in aircraft.channels}
        self.loops = {"aileron": PILoop(gains.roll.rate, dt_s), "elevator": PILoop(gains.pitch.rate, dt_s),
                      "rudder": PILoop(gains.yaw.rate, dt_s), "throttle": PILoop(gains.airspeed, dt_s)}
        self.names = aircraft.channel_names
        self._surfaces = [c for c in self.names if c != "throttle"]  # trimmed at the measured airspeed
        if trim is not None:  # the table's columns act() reads, looked up once
            self._surface_columns = trim.columns(*self._surfaces)
            self._target_columns = trim.columns("alpha_deg", "throttle")
        self.reset()

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any], env) -> "PIDController":
        """From ``conf/controller/pid.yaml`` (a plain mapping) and the env it will fly."""
        unknown = sorted(set(cfg) - set(CONFIG_KEYS))
        if unknown:
            raise ValueError(f"controller: unknown {unknown} (allowed: {', '.join(CONFIG_KEYS)})")
        env = getattr(env, "unwrapped", env)
        gains = PIDGains.from_dict(merge_gains(cfg.get("gains") or {}, env.aircraft.name))
        trim = trim_table(env.aircraft, env.sim_hz, env.altitude_m) if cfg.get("trim_feedforward", True) else None
        return cls(env.aircraft, env.dt_s, gains, trim)

    def reset(self) -> None:
        for loop in self.loops.values():
            loop.reset()
        self._airspeed_lp_mps = None  # low-passed measured airspeed; None until the first act()

    def _filter_airspeed(self, measured_mps: float) -> float:
        """First-order low-pass: gusts should not reach the throttle and the gains at 100 Hz."""
        if self._airspeed_lp_mps is None:
            self._airspeed_lp_mps = float(measured_mps)
        else:
            k = self.dt_s / (self.gains.airspeed_filter_s + self.dt_s)
            self._airspeed_lp_mps += k * (measured_mps - self._airspeed_lp_mps)
        return self._airspeed_lp_mps

    def airspeed_scaler(self, airspeed_mps: float) -> float:
        """V_ref / V with V clipped to ``scaler_airspeed_mps`` (no runaway gains near stall)."""
        return self.airspeed_ref_mps / clamp(airspeed_mps, *self.scaler_airspeed_mps)

    def body_rate_setpoints(self, state: Mapping[str, float], setpoint: Mapping[str, float]):
        """(p, q, r) setpoints in rad/s from the attitude errors (steps 1-2 of the module doc)."""
        g = self.gains
        phi, theta = math.radians(state["roll_deg"]), math.radians(state["pitch_deg"])
        phi_dot = math.radians(_wrap_deg(setpoint["roll_deg"] - state["roll_deg"])) / g.roll.tc_s
        theta_dot = math.radians(setpoint["pitch_deg"] - state["pitch_deg"]) / g.pitch.tc_s
        phi_dot = _clip_dps(phi_dot, g.roll.rate_max_dps)
        theta_dot = _clip_dps(theta_dot, g.pitch.rate_max_dps)
        v = clamp(state["airspeed_mps"], *self.scaler_airspeed_mps)
        psi_dot = coordinated_yaw_rate(phi, theta, v, math.radians(g.turn_roll_max_deg))
        p, q, _ = euler_to_body_rates(phi_dot, theta_dot, psi_dot if g.turn_compensation else 0.0, phi, theta)
        r = 0.0  # damper: hold r at 0 (and unused without a rudder)
        if g.yaw.mode == "coordinated":
            r = euler_to_body_rates(phi_dot, theta_dot, psi_dot, phi, theta)[2]
            r += g.yaw.beta_gain * math.radians(state["beta_deg"])
        return (_clip_dps(p, g.roll.rate_max_dps), _clip_dps(q, g.pitch.rate_max_dps),
                _clip_dps(r, g.yaw.rate_max_dps))

    def act(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        return np.array(self.act_values(info), dtype=np.float32)

    def act_values(self, info: Mapping[str, Any]) -> list[float]:
        """:meth:`act`'s action as Python floats, before the float32 it is returned in."""
        state, setpoint = dict(info["state"]), info["setpoint"]
        state["airspeed_mps"] = self._filter_airspeed(state["airspeed_mps"])
        scaler = self.airspeed_scaler(state["airspeed_mps"])
        trim = self._feedforward(state["airspeed_mps"], setpoint)
        p_sp, q_sp, r_sp = self.body_rate_setpoints(state, setpoint)
        loops, signs, yaw_off = self.loops, self.gains.signs, self.gains.yaw.mode == "off"
        out = []
        for name in self.names:
            if name == "throttle":
                out.append(loops[name](setpoint["airspeed_mps"], state["airspeed_mps"], 1.0, trim[name]))
            elif name == "rudder" and yaw_off:
                out.append(trim[name])
            else:
                rate_sp, rate_dps = ((p_sp, state["p_dps"]) if name == "aileron" else
                                     (q_sp, state["q_dps"]) if name == "elevator" else (r_sp, state["r_dps"]))
                sign = float(signs[name])
                out.append(sign * loops[name](rate_sp, math.radians(rate_dps), scaler, sign * trim[name]))
        return out

    def _feedforward(self, airspeed_mps: float, setpoint: Mapping[str, float]) -> dict[str, float]:
        """Normalised actions before feedback: the trimmed surfaces at the measured airspeed,
        the trimmed throttle at the airspeed setpoint plus the climb's weight component."""
        if self.trim is None:
            return {c: 0.0 for c in self.names}
        lo, hi = self.aircraft.airspeed_mps
        surfaces = self.trim.values_at(clamp(airspeed_mps, lo, hi), self._surface_columns)
        alpha_deg, throttle = self.trim.values_at(clamp(setpoint["airspeed_mps"], lo, hi), self._target_columns)
        cmds = dict(zip(self._surfaces, surfaces), throttle=throttle)
        out = {c: 2.0 * (cmds[c] - self._cmd_lo[c]) / self._cmd_span[c] - 1.0 for c in self.names}
        out["throttle"] += self.gains.climb_ff * math.sin(math.radians(setpoint["pitch_deg"] - alpha_deg))
        return out


def _clip_dps(rate_rad_s: float, limit_dps: float) -> float:
    limit = math.radians(limit_dps)
    return clamp(rate_rad_s, -limit, limit)
