"""PyFly (PyPI ``pyfly-fixed-wing`` 0.1.2, Bøhn et al. 2019) as :mod:`fwexp.validation.pyfly_compare`
flies it: built with its X8 parameters and no wind, trimmed by solving its force model, and its
state derivative; with the trim record and the state kinematics both simulators share.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import fsolve

PYFLY_DT_S = 0.01  # PyFly's step (pyfly_config.json)
PYFLY_RHO = 1.225  # kg/m³, PyFly's constant density
PYFLY_G = 9.81  # m/s², PyFly's constant gravity

# The linearisation's state x = (V, alpha, beta, p, q, r, phi, theta): SI and rad.
STATE_NAMES = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta")


@dataclass(frozen=True)
class Trim:
    """Level, wings-level trim; surfaces are the virtual ones of the coefficients (+ = TE down / right roll)."""

    airspeed_mps: float
    alpha_deg: float
    elevator_deg: float
    aileron_deg: float
    throttle: float


def state_derivative(uvw, uvw_dot, pqr, pqr_dot, phi, theta) -> np.ndarray:
    """dx/dt of STATE_NAMES from body velocities and their rates (m/s, m/s²), body rates and theirs."""
    (u, v, w), (ud, vd, wd), (p, q, r) = uvw, uvw_dot, pqr
    V = math.sqrt(u * u + v * v + w * w)
    Vd = (u * ud + v * vd + w * wd) / V
    alpha_d = (u * wd - w * ud) / (u * u + w * w)
    beta_d = (vd * V - v * Vd) / (V * math.sqrt(u * u + w * w))
    phi_d = p + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(theta)
    theta_d = q * math.cos(phi) - r * math.sin(phi)
    return np.array([Vd, alpha_d, beta_d, *pqr_dot, phi_d, theta_d])


# ---------------------------------------------------------------------------------- PyFly
def _pyfly_class(standard_wind_axes: bool):
    try:
        from pyfly.pyfly import PyFly
    except ImportError as exc:  # dev extra: pip install pyfly-fixed-wing==0.1.2
        raise ImportError("the PyFly comparison needs `pyfly-fixed-wing` (the project's dev extra)") from exc
    if not standard_wind_axes:
        return PyFly

    class StandardAxesPyFly(PyFly):
        """PyFly with lift/drag/side force rotated by the standard wind-to-body matrix.

        PyFly rotates (-D, Y, -L) with ``_rot_b_v((0, alpha, beta))``, an Euler rotation whose
        sideslip enters with the opposite sign to the standard wind axes (body side force
        Y cos(beta) + D sin(beta) instead of Y cos(beta) - D sin(beta)). Negating beta there gives
        the standard matrix. The same Euler branch rotates the steady wind, which is zero here.
        """

        def _rot_b_v(self, attitude):
            if len(attitude) == 3:
                phi, theta, psi = attitude
                return super()._rot_b_v(np.array([phi, theta, -psi]))
            return super()._rot_b_v(attitude)

    return StandardAxesPyFly


def make_pyfly(standard_wind_axes: bool = False, params: dict | None = None):
    """A PyFly with its X8 parameters (``params`` overrides some), no wind or turbulence,
    dt = 0.01 s, reset to straight flight."""
    pf = _pyfly_class(standard_wind_axes)(config_kw={
        "dt": PYFLY_DT_S, "rho": PYFLY_RHO, "g": PYFLY_G, "turbulence": False,
        "wind_magnitude_min": 0.0, "wind_magnitude_max": 0.0})
    pf.params.update(params or {})
    pf.seed(0)
    pf.reset(state=pyfly_state(20.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    return pf


def pyfly_state(V, alpha, theta, elevator, aileron, throttle) -> dict:
    """PyFly reset dict: wings level at airspeed V, alpha, pitch theta; elevons from virtual surfaces (rad)."""
    return {"roll": 0.0, "pitch": theta, "yaw": 0.0, "omega_p": 0.0, "omega_q": 0.0, "omega_r": 0.0,
            "position_n": 0.0, "position_e": 0.0, "position_d": -1000.0,
            "velocity_u": V * math.cos(alpha), "velocity_v": 0.0, "velocity_w": V * math.sin(alpha),
            "elevon_right": elevator - aileron, "elevon_left": elevator + aileron, "throttle": throttle,
            "wind_n": 0.0, "wind_e": 0.0, "wind_d": 0.0}


def _quaternion(phi, theta, psi=0.0):
    from pyfly.pyfly import AttitudeQuaternion

    q = AttitudeQuaternion()
    q._from_euler_angles((phi, theta, psi))
    return np.array(q.quaternion)


def pyfly_derivatives(x: np.ndarray, controls, pf) -> np.ndarray:
    """dx/dt at state x (see STATE_NAMES) from PyFly's own force model and equations of motion.

    ``controls`` = (elevator, aileron, throttle) in rad, rad, 0..1 (surface positions, not commands).
    """
    V, alpha, beta, p, q, r, phi, theta = x
    uvw = np.array([V * math.cos(alpha) * math.cos(beta), V * math.sin(beta), V * math.sin(alpha) * math.cos(beta)])
    omega = np.array([p, q, r])
    elevator, aileron, throttle = controls
    f, tau = pf._forces(_quaternion(phi, theta), omega, uvw, [elevator, aileron, 0.0, throttle])
    pqr_dot = pf._f_omega_dot(0.0, omega, tau)
    uvw_dot = pf._f_v_dot(0.0, uvw, omega, f)
    return state_derivative(uvw, uvw_dot, omega, pqr_dot, phi, theta)


def pyfly_trim(airspeed_mps: float, pf=None) -> Trim:
    """Level, wings-level trim of PyFly's force model: udot = wdot = qdot = pdot = 0.

    Unknowns alpha (= pitch), elevator, throttle and aileron, as JSBSim's longitudinal trim plus
    fwexp's roll step (``Simulation.trim``). Like the JSBSim trim it leaves the small yaw
    acceleration of the aileron's adverse yaw and the propeller torque (a flying wing has no rudder).
    """
    pf = pf or make_pyfly()
    V = float(airspeed_mps)

    def residual(z):
        alpha, elevator, throttle, aileron = z
        uvw = np.array([V * math.cos(alpha), 0.0, V * math.sin(alpha)])
        f, tau = pf._forces(_quaternion(0.0, alpha), np.zeros(3), uvw, [elevator, aileron, 0.0, throttle])
        pqr_dot = pf._f_omega_dot(0.0, np.zeros(3), tau)
        m = pf.params["mass"]
        return [f[0] / m, f[2] / m, pqr_dot[1], pqr_dot[0]]

    z, info, ok, msg = fsolve(residual, [0.03, 0.0, 0.3, 0.0], full_output=True, xtol=1e-12)
    if ok != 1 or max(abs(np.array(info["fvec"]))) > 1e-8:
        raise RuntimeError(f"PyFly trim failed at {V} m/s: {msg}")
    alpha, elevator, throttle, aileron = z
    if not 0.0 < throttle < 1.0:
        raise RuntimeError(f"PyFly trim at {V} m/s needs throttle {throttle:.3f}, outside 0..1")
    return Trim(V, math.degrees(alpha), math.degrees(elevator), math.degrees(aileron), float(throttle))
