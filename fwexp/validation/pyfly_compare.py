"""fwexp's JSBSim X8 against PyFly, an independent implementation of the same published model.

PyFly (PyPI ``pyfly-fixed-wing`` 0.1.2, Bøhn et al. 2019) ships the Gryte et al. 2018 X8
parameters that ``fwexp/sim/aircraft/x8/x8.xml`` was written from, with its own equations of
motion, force model and actuators. Agreement between the two is evidence that the JSBSim model
implements the published model; the differences that remain are explained in docs/X8_MODEL.md.

Three comparisons, all at the same airspeed, air density (1.225 kg/m³) and gravity (9.81 m/s²):

* :func:`compare_trim`: level-flight trim (alpha, elevator, throttle, aileron). PyFly has no trim
  function, so :func:`pyfly_trim` solves its force model with ``scipy.optimize.fsolve``;
* :func:`compare_doublet`: the same aileron or elevator doublet from trim in both simulators,
  stick fixed otherwise; differences of roll, pitch, p, q, r and airspeed over the first seconds;
* :func:`compare_modes`: eigenvalues of numerical linearisations (central differences of JSBSim's
  accelerations and of PyFly's right-hand side), giving short period, phugoid, roll, spiral and
  Dutch roll of both.

``python -m fwexp.validation.pyfly_compare`` prints all three as tables.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from fwexp.envs.factory import build_aircraft as load_aircraft
from fwexp.envs.task import task_defaults
from fwexp.sim.properties import STATE
from fwexp.sim.simulation import InitialState, Simulation
from fwexp.sim.units import M_PER_FT
from fwexp.validation.pyfly_model import (PYFLY_DT_S, PYFLY_G, PYFLY_RHO, STATE_NAMES, Trim, make_pyfly,  # noqa: F401
                                          pyfly_derivatives, pyfly_state, pyfly_trim, state_derivative)

JSBSIM_HZ = task_defaults()["sim_hz"]  # fwexp's default JSBSim rate (conf/task/attitude.yaml)
SURFACE_FULL_SCALE_DEG = 30.0  # x8.xml: virtual aileron/elevator command 1 = 30 deg (gain 0.523599)

# Where JSBSim's atmosphere and gravity equal PyFly's constants: sea level (standard density
# 1.22500 kg/m³) above terrain lowered by 914 m, so that the ground contacts stay clear, at the
# geodetic latitude where WGS84 normal gravity (gravitation minus the centrifugal part) is
# 9.81 m/s² (9.780 at the equator, 9.806 at 45 deg).
TERRAIN_ELEVATION_FT = -3000.0
LATITUDE_DEG = 49.1

SIGNALS = ("roll_deg", "pitch_deg", "p_dps", "q_dps", "r_dps", "airspeed_mps", "alpha_deg", "beta_deg")
_JSB = [next(p for p in STATE if p.name == s) for s in SIGNALS]  # the env's own property and unit of each
_JSB_PROPS = tuple(p.path for p in _JSB)
_JSB_SCALE = np.array([p.scale for p in _JSB])

_LON, _LAT = (0, 1, 4, 7), (2, 3, 5, 6)
_STEP = np.array([0.05, math.radians(0.05), math.radians(0.05), math.radians(0.5), math.radians(0.5),
                  math.radians(0.5), math.radians(0.05), math.radians(0.05)])


# --------------------------------------------------------------------------------- JSBSim
class SeaLevelSimulation(Simulation):
    """The environment's :class:`Simulation`, flown where JSBSim's atmosphere and gravity equal PyFly's.

    A comparison set-up, not a correction: ``altitude_m=0`` is sea level (1.225 kg/m³) over
    terrain lowered by 914 m, at latitude 49.1 deg where the effective gravity is 9.81 m/s².
    ``beta_deg`` is applied to every initial condition (``InitialState`` has no sideslip), for
    the linearisation. Trim, start and stepping are ``Simulation``'s own.
    """

    beta_deg = 0.0

    def _set_ic(self, s: InitialState, *args, **kwargs) -> None:
        self.fdm["ic/terrain-elevation-ft"] = TERRAIN_ELEVATION_FT
        self.fdm["ic/lat-geod-deg"] = LATITUDE_DEG
        super()._set_ic(s, *args, **kwargs)
        if self.beta_deg:
            self.fdm["ic/beta-deg"] = self.beta_deg  # JSBSim keeps airspeed and alpha


def make_jsbsim(sim_hz: int = JSBSIM_HZ) -> SeaLevelSimulation:
    return SeaLevelSimulation(load_aircraft("x8"), sim_hz)


def jsbsim_trim(airspeed_mps: float, sim: SeaLevelSimulation | None = None) -> Trim:
    sim = sim or make_jsbsim()
    t = sim.trim(airspeed_mps, altitude_m=0.0)
    return Trim(airspeed_mps, t.alpha_deg, t.commands["elevator"] * SURFACE_FULL_SCALE_DEG,
                t.commands["aileron"] * SURFACE_FULL_SCALE_DEG, t.commands["throttle"])


def _jsbsim_commands(trim: Trim, d_elevator_deg: float = 0.0, d_aileron_deg: float = 0.0) -> dict:
    return {"elevator": (trim.elevator_deg + d_elevator_deg) / SURFACE_FULL_SCALE_DEG,
            "aileron": (trim.aileron_deg + d_aileron_deg) / SURFACE_FULL_SCALE_DEG,
            "throttle": trim.throttle}


def jsbsim_derivatives(x: np.ndarray, trim: Trim, sim: SeaLevelSimulation) -> np.ndarray:
    """dx/dt at state x (see STATE_NAMES) with the controls at trim, from JSBSim's accelerations.

    The state is put in by ``Simulation.reset`` (fresh FDM, actuators started at their
    commands, one step with the integrators off), so what is read is the model's own
    evaluation at exactly that state.
    """
    V, alpha, beta, p, q, r, phi, theta = x
    sim.beta_deg = math.degrees(beta)
    try:
        sim.reset(InitialState(airspeed_mps=V, alpha_deg=math.degrees(alpha), pitch_deg=math.degrees(theta),
                               roll_deg=math.degrees(phi), p_dps=math.degrees(p), q_dps=math.degrees(q),
                               r_dps=math.degrees(r), altitude_m=0.0), _jsbsim_commands(trim))
    finally:
        sim.beta_deg = 0.0
    uvw = np.array([sim["velocities/u-fps"], sim["velocities/v-fps"], sim["velocities/w-fps"]]) * M_PER_FT
    uvw_dot = np.array([sim["accelerations/udot-ft_sec2"], sim["accelerations/vdot-ft_sec2"],
                        sim["accelerations/wdot-ft_sec2"]]) * M_PER_FT
    pqr_dot = np.array([sim["accelerations/pdot-rad_sec2"], sim["accelerations/qdot-rad_sec2"],
                        sim["accelerations/rdot-rad_sec2"]])
    return state_derivative(uvw, uvw_dot, (p, q, r), pqr_dot, phi, theta)


# ------------------------------------------------------------------------------ doublets
@dataclass(frozen=True)
class Doublet:
    """Surface offset from trim: +amplitude for half_s, then -amplitude for half_s, then 0."""

    channel: str  # "aileron" or "elevator" (virtual surface, deg)
    amplitude_deg: float
    start_s: float = 0.1
    half_s: float = 0.5

    def offsets_deg(self, steps: int, dt: float = PYFLY_DT_S) -> np.ndarray:
        """Offset held over step k, i.e. over [k dt, (k + 1) dt), for k < steps."""
        k = np.arange(steps)
        k0, n = round(self.start_s / dt), round(self.half_s / dt)
        return self.amplitude_deg * (((k >= k0) & (k < k0 + n)).astype(float) - ((k >= k0 + n) & (k < k0 + 2 * n)))


def jsbsim_response(trim: Trim, doublet: Doublet, duration_s: float = 3.0,
                    sim: SeaLevelSimulation | None = None) -> dict:
    """JSBSim from trim with the doublet; SIGNALS sampled every 0.01 s from t = 0 (deg, deg/s, m/s)."""
    sim = sim or make_jsbsim()
    steps = round(duration_s / PYFLY_DT_S)
    sub = round(sim.sim_hz * PYFLY_DT_S)
    if sub * 100 != sim.sim_hz:
        raise ValueError(f"JSBSim's rate ({sim.sim_hz} Hz) must be a multiple of PyFly's 100 Hz")
    sim.reset(InitialState(airspeed_mps=trim.airspeed_mps, alpha_deg=trim.alpha_deg, pitch_deg=trim.alpha_deg,
                           altitude_m=0.0), _jsbsim_commands(trim))
    read = [sim.getter(p) for p in _JSB_PROPS]
    prop = {"aileron": "fcs/aileron-cmd-norm", "elevator": "fcs/elevator-cmd-norm"}[doublet.channel]
    base = {"aileron": trim.aileron_deg, "elevator": trim.elevator_deg}[doublet.channel]
    out = np.empty((steps + 1, len(SIGNALS)))
    out[0] = [g() for g in read]
    for k, off in enumerate(doublet.offsets_deg(steps)):
        sim[prop] = (base + off) / SURFACE_FULL_SCALE_DEG
        sim.run(sub)
        out[k + 1] = [g() for g in read]
    out *= _JSB_SCALE
    return {"t_s": np.arange(steps + 1) * PYFLY_DT_S, **{s: out[:, i] for i, s in enumerate(SIGNALS)}}


def pyfly_response(trim: Trim, doublet: Doublet, duration_s: float = 3.0, standard_wind_axes: bool = False) -> dict:
    """PyFly from its trim with the doublet; same sampling and units as :func:`jsbsim_response`."""
    pf = make_pyfly(standard_wind_axes)
    steps = round(duration_s / PYFLY_DT_S)
    de, da = math.radians(trim.elevator_deg), math.radians(trim.aileron_deg)
    a = math.radians(trim.alpha_deg)
    pf.reset(state=pyfly_state(trim.airspeed_mps, a, a, de, da, trim.throttle))
    names = ("roll", "pitch", "omega_p", "omega_q", "omega_r", "Va", "alpha", "beta")
    scale = np.array([math.degrees(1)] * 5 + [1.0] + [math.degrees(1)] * 2)
    out = np.full((steps + 1, len(SIGNALS)), np.nan)
    out[0] = [pf.state[n].value for n in names]
    for k, off in enumerate(doublet.offsets_deg(steps)):
        e, ail = (de + math.radians(off), da) if doublet.channel == "elevator" else (de, da + math.radians(off))
        ok, info = pf.step([e, ail, trim.throttle])  # PyFly's input order: elevator, aileron, throttle
        if not ok:
            raise RuntimeError(f"PyFly stopped at t = {(k + 1) * PYFLY_DT_S:.2f} s: {info}")
        out[k + 1] = [pf.state[n].value for n in names]
    out *= scale
    return {"t_s": np.arange(steps + 1) * PYFLY_DT_S, **{s: out[:, i] for i, s in enumerate(SIGNALS)}}


# ---------------------------------------------------------------------------- comparisons
def compare_trim(airspeeds_mps=(15.0, 18.0, 20.0, 22.0, 25.0)) -> list[dict]:
    """Per airspeed: JSBSim and PyFly trims and their differences (JSBSim - PyFly)."""
    sim, pf = make_jsbsim(), make_pyfly()
    rows = []
    for v in airspeeds_mps:
        j, p = jsbsim_trim(v, sim), pyfly_trim(v, pf)
        row = {"airspeed_mps": v}
        for k in ("alpha_deg", "elevator_deg", "aileron_deg", "throttle"):
            row[f"jsbsim_{k}"], row[f"pyfly_{k}"] = getattr(j, k), getattr(p, k)
            row[f"d_{k}"] = getattr(j, k) - getattr(p, k)
        rows.append(row)
    return rows


DEFAULT_DOUBLETS = (Doublet("aileron", 3.0, 0.1, 0.5), Doublet("elevator", 2.0, 0.1, 0.25))


def compare_doublet(doublet: Doublet, airspeed_mps: float = 20.0, windows_s=(1.0, 3.0),
                    standard_wind_axes: bool = False, sim_hz: int = JSBSIM_HZ) -> dict:
    """Both simulators from their own trim (same airspeed and density) with the same doublet.

    Returns, per signal and window, the largest |JSBSim - PyFly| (``max_abs_diff``) and the
    largest |PyFly - PyFly at t = 0| (``pyfly_excursion``, the response's own size), plus the
    time histories.
    """
    sim = make_jsbsim(sim_hz)
    j_trim, p_trim = jsbsim_trim(airspeed_mps, sim), pyfly_trim(airspeed_mps)
    duration = max(windows_s)
    j = jsbsim_response(j_trim, doublet, duration, sim)
    p = pyfly_response(p_trim, doublet, duration, standard_wind_axes)
    result = {"doublet": doublet, "airspeed_mps": airspeed_mps, "jsbsim": j, "pyfly": p, "windows": {}}
    for w in windows_s:
        n = round(w / PYFLY_DT_S) + 1
        result["windows"][w] = {
            s: {"max_abs_diff": float(np.max(np.abs(j[s][:n] - p[s][:n]))),
                "pyfly_excursion": float(np.max(np.abs(p[s][:n] - p[s][0]))),
                "jsbsim_excursion": float(np.max(np.abs(j[s][:n] - j[s][0])))}
            for s in SIGNALS}
    return result


def linearise(f, x0: np.ndarray, step: np.ndarray = _STEP) -> np.ndarray:
    """Jacobian of f at x0 by central differences."""
    cols = []
    for i, h in enumerate(step):
        dx = np.zeros_like(x0)
        dx[i] = h
        cols.append((f(x0 + dx) - f(x0 - dx)) / (2 * h))
    return np.array(cols).T


@dataclass(frozen=True)
class Mode:
    name: str
    eigenvalue: complex

    @property
    def omega_n(self) -> float:
        return abs(self.eigenvalue)

    @property
    def zeta(self) -> float:
        return -self.eigenvalue.real / abs(self.eigenvalue) if self.eigenvalue != 0 else float("nan")

    @property
    def time_constant_s(self) -> float:
        return -1.0 / self.eigenvalue.real if self.eigenvalue.real != 0 else float("inf")


def classify_modes(A: np.ndarray) -> dict[str, Mode]:
    """Short period / phugoid from the longitudinal block, roll / spiral / Dutch roll from the lateral one.

    The blocks are taken from the full 8x8 Jacobian; the coupling terms between them at this
    wings-level trim are of the order of the propeller torque's residue and ignored here.
    """
    modes = {}
    lon = np.linalg.eigvals(A[np.ix_(_LON, _LON)])
    cplx = sorted([e for e in lon if e.imag > 0], key=abs)
    if len(cplx) != 2:
        raise ValueError(f"longitudinal eigenvalues {lon} are not two oscillatory pairs")
    modes["phugoid"], modes["short_period"] = Mode("phugoid", cplx[0]), Mode("short_period", cplx[1])
    lat = np.linalg.eigvals(A[np.ix_(_LAT, _LAT)])
    pairs = [e for e in lat if e.imag > 0]
    reals = sorted([e.real for e in lat if abs(e.imag) < 1e-12])
    if len(pairs) != 1 or len(reals) != 2:
        raise ValueError(f"lateral eigenvalues {lat} are not one pair and two real roots")
    modes["dutch_roll"] = Mode("dutch_roll", pairs[0])
    modes["roll"], modes["spiral"] = Mode("roll", complex(reals[0])), Mode("spiral", complex(reals[1]))
    return modes


def jsbsim_modes(airspeed_mps: float = 20.0, sim: SeaLevelSimulation | None = None) -> dict[str, Mode]:
    sim = sim or make_jsbsim()
    trim = jsbsim_trim(airspeed_mps, sim)
    a = math.radians(trim.alpha_deg)
    x0 = np.array([airspeed_mps, a, 0.0, 0.0, 0.0, 0.0, 0.0, a])
    return classify_modes(linearise(lambda x: jsbsim_derivatives(x, trim, sim), x0))


def pyfly_modes(airspeed_mps: float = 20.0, standard_wind_axes: bool = False,
                params: dict | None = None) -> dict[str, Mode]:
    pf = make_pyfly(standard_wind_axes, params)
    trim = pyfly_trim(airspeed_mps, pf)
    a = math.radians(trim.alpha_deg)
    x0 = np.array([airspeed_mps, a, 0.0, 0.0, 0.0, 0.0, 0.0, a])
    u = (math.radians(trim.elevator_deg), math.radians(trim.aileron_deg), trim.throttle)
    return classify_modes(linearise(lambda x: pyfly_derivatives(x, u, pf), x0))


def compare_modes(airspeed_mps: float = 20.0) -> dict[str, dict[str, Mode]]:
    return {"jsbsim": jsbsim_modes(airspeed_mps), "pyfly": pyfly_modes(airspeed_mps),
            "pyfly_std_axes": pyfly_modes(airspeed_mps, standard_wind_axes=True)}


# ---------------------------------------------------------------------------------- main
def _fmt_mode(m: Mode) -> str:
    if m.eigenvalue.imag:
        return f"{m.eigenvalue.real:+8.3f}{m.eigenvalue.imag:+8.3f}j  wn {m.omega_n:6.2f}  zeta {m.zeta:+.3f}"
    return f"{m.eigenvalue.real:+8.3f}          tau {m.time_constant_s:+8.2f} s"


def _print_doublet(res: dict, label: str) -> None:
    d = res["doublet"]
    print(f"\n{d.channel} doublet +{d.amplitude_deg:g}/-{d.amplitude_deg:g} deg, {d.half_s:g} s each from "
          f"t = {d.start_s:g} s, {res['airspeed_mps']:g} m/s: max |{label}| (PyFly's own excursion)")
    print(f"{'window':>7} | " + " | ".join(f"{s:>16}" for s in SIGNALS[:6]))
    for w, sig in res["windows"].items():
        print(f"{w:5.1f} s | " + " | ".join(
            f"{sig[s]['max_abs_diff']:7.3f} ({sig[s]['pyfly_excursion']:6.2f})" for s in SIGNALS[:6]))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--airspeed", type=float, default=20.0, help="airspeed of the doublets and modes, m/s")
    ap.add_argument("--trim-airspeeds", type=float, nargs="+", default=[15.0, 18.0, 20.0, 22.0, 25.0])
    args = ap.parse_args(argv)
    v = args.airspeed

    print(f"Trim, level flight, rho = {PYFLY_RHO} kg/m^3, g = {PYFLY_G} m/s^2 (JSBSim - PyFly)")
    print(f"{'V m/s':>6} | {'alpha deg':>26} | {'elevator deg':>26} | {'throttle':>24} | {'aileron deg':>24}")
    print(f"{'':>6} | {'JSBSim  PyFly      diff':>26} | {'JSBSim  PyFly      diff':>26} | "
          f"{'JSBSim  PyFly    diff':>24} | {'JSBSim  PyFly    diff':>24}")
    for r in compare_trim(args.trim_airspeeds):
        print(f"{r['airspeed_mps']:6.1f} | {r['jsbsim_alpha_deg']:7.4f} {r['pyfly_alpha_deg']:7.4f} {r['d_alpha_deg']:+10.2e}"
              f" | {r['jsbsim_elevator_deg']:7.4f} {r['pyfly_elevator_deg']:7.4f} {r['d_elevator_deg']:+10.2e}"
              f" | {r['jsbsim_throttle']:6.4f} {r['pyfly_throttle']:6.4f} {r['d_throttle']:+9.2e}"
              f" | {r['jsbsim_aileron_deg']:6.4f} {r['pyfly_aileron_deg']:6.4f} {r['d_aileron_deg']:+9.2e}")

    for d in DEFAULT_DOUBLETS:
        _print_doublet(compare_doublet(d, v), "JSBSim - PyFly")
        _print_doublet(compare_doublet(d, v, standard_wind_axes=True), "JSBSim - PyFly with standard wind axes")

    print(f"\nmax |JSBSim - PyFly with standard wind axes| over 1 s against JSBSim's rate ({v:g} m/s)")
    print(f"{'Hz':>5} | {'aileron: p_dps':>14} {'r_dps':>7} | {'elevator: q_dps':>15}")
    for hz in (100, 200, 500, 1000, 2000):
        a = compare_doublet(DEFAULT_DOUBLETS[0], v, (1.0,), True, hz)["windows"][1.0]
        e = compare_doublet(DEFAULT_DOUBLETS[1], v, (1.0,), True, hz)["windows"][1.0]
        print(f"{hz:5d} | {a['p_dps']['max_abs_diff']:14.3f} {a['r_dps']['max_abs_diff']:7.3f} | "
              f"{e['q_dps']['max_abs_diff']:15.3f}")

    alt = make_jsbsim().trim(v, altitude_m=1000.0).alpha_deg
    print(f"\nFor scale: JSBSim trim alpha at {v:g} m/s at 1000 m (standard atmosphere) {alt:.4f} deg, "
          f"PyFly at 1.225 kg/m^3 {pyfly_trim(v).alpha_deg:.4f} deg")

    print(f"\nModes at {v:g} m/s (numerical linearisation, stick fixed)")
    modes = compare_modes(v)
    for name in ("short_period", "phugoid", "roll", "spiral", "dutch_roll"):
        for who, ms in modes.items():
            print(f"{name:>12} {who:>15}: {_fmt_mode(ms[name])}")


if __name__ == "__main__":
    main()
