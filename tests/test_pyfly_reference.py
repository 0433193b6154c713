"""fwexp's JSBSim X8 (x8.xml) against PyFly, an independent implementation of the same model.

Both fly at rho = 1.225 kg/m^3 and g = 9.81 m/s^2. JSBSim is the environment's own
``Simulation`` (trim, start, stepping), flown by ``SeaLevelSimulation`` at sea level over
lowered terrain at latitude 49.1 deg: a comparison set-up, nothing is corrected.

Tolerances and why:

* trim: the two solve the same equations with the same constants, so they agree to 1e-4 deg
  and 1e-5 throttle; the bounds (0.01 deg, 0.001) are ~100x that and still catch a 1 % error in
  lift (0.05 deg) or a 1 % density mismatch, let alone JSBSim's 1000 m atmosphere (see
  test_trim_would_differ_at_jsbsim_1000_m, which guards the tolerance's power);
* doublets over 1 s: the differences are JSBSim's discretisation at 500 Hz (actuator filters
  and integrator one step behind PyFly's RK45 ODE); they halve when JSBSim's rate doubles
  (tested), and are 0.7 deg/s in p and r for a 36 deg/s response, 0.2 deg/s in q for 6 deg/s.
  Bounds are about twice the measured values;
* modes: the linearisations agree to 0.1 % for every mode but the Dutch roll, whose real part
  differs by 12 % because PyFly rotates its aerodynamic forces with the opposite sideslip sign
  to the standard wind axes; with that rotation corrected (``standard_wind_axes``) it agrees to
  0.1 % too. Bounds 1 %.
"""
from __future__ import annotations


import numpy as np
import pytest

from fwexp.validation import pyfly_compare as pc

pytest.importorskip("pyfly")

AILERON, ELEVATOR = pc.DEFAULT_DOUBLETS  # +-3 deg x 0.5 s and +-2 deg x 0.25 s, from t = 0.1 s
V = 20.0

# Largest |JSBSim - PyFly| allowed over the first second (deg, deg, deg/s, deg/s, deg/s, m/s).
TOL_1S = {
    "aileron": {"roll_deg": 0.3, "pitch_deg": 0.1, "p_dps": 1.5, "q_dps": 0.3, "r_dps": 1.5, "airspeed_mps": 0.15},
    "elevator": {"roll_deg": 0.05, "pitch_deg": 0.05, "p_dps": 0.05, "q_dps": 0.5, "r_dps": 0.05,
                 "airspeed_mps": 0.02},
}


@pytest.fixture(scope="module")
def trims():
    return {r["airspeed_mps"]: r for r in pc.compare_trim((15.0, 18.0, 20.0, 22.0, 25.0))}


@pytest.fixture(scope="module")
def doublets():
    return {(d.channel, std): pc.compare_doublet(d, V, windows_s=(1.0, 3.0), standard_wind_axes=std)
            for d in (AILERON, ELEVATOR) for std in (False, True)}


@pytest.fixture(scope="module")
def modes():
    return pc.compare_modes(V)


# ---------------------------------------------------------------------------------- trim
@pytest.mark.parametrize("v", [15.0, 18.0, 20.0, 22.0, 25.0])
def test_trim_matches_pyfly(trims, v):
    r = trims[v]
    assert abs(r["d_alpha_deg"]) < 0.01, r
    assert abs(r["d_elevator_deg"]) < 0.01, r
    assert abs(r["d_throttle"]) < 0.001, r
    assert abs(r["d_aileron_deg"]) < 0.005, r  # balances the same propeller torque


def test_trim_would_differ_at_jsbsim_1000_m():
    """The trim tolerance can tell the atmospheres apart: at 1000 m (1.112 kg/m^3) alpha is
    0.28 deg higher than PyFly's sea-level trim at 20 m/s, 28x the bound above."""
    sim = pc.make_jsbsim()
    t = sim.trim(V, altitude_m=1000.0)
    assert t.alpha_deg - pc.pyfly_trim(V).alpha_deg > 0.2


# ------------------------------------------------------------------------------ doublets
@pytest.mark.parametrize("channel", ["aileron", "elevator"])
@pytest.mark.parametrize("std", [False, True], ids=["pyfly", "pyfly_std_axes"])
def test_doublet_response_matches_pyfly_over_1_s(doublets, channel, std):
    res = doublets[(channel, std)]["windows"][1.0]
    too_far = {s: (round(res[s]["max_abs_diff"], 3), tol) for s, tol in TOL_1S[channel].items()
               if res[s]["max_abs_diff"] > tol}
    assert not too_far, too_far
    # ... and the responses are not trivially small: the compared motion is the doublet's.
    main = {"aileron": ("p_dps", 20.0), "elevator": ("q_dps", 4.0)}[channel]
    assert res[main[0]]["pyfly_excursion"] > main[1]
    assert res[main[0]]["jsbsim_excursion"] == pytest.approx(res[main[0]]["pyfly_excursion"], rel=0.05)


def test_doublet_difference_is_jsbsim_discretisation():
    """Doubling JSBSim's rate halves the difference to PyFly (first-order in the step)."""
    diff = {hz: pc.compare_doublet(AILERON, V, windows_s=(1.0,), standard_wind_axes=True, sim_hz=hz)
            ["windows"][1.0]["p_dps"]["max_abs_diff"] for hz in (500, 1000)}
    assert 0.35 < diff[1000] / diff[500] < 0.65, diff


def test_pyfly_sideslip_rotation_explains_the_later_lateral_divergence(doublets):
    """Over 3 s the aileron doublet's Dutch roll builds up and PyFly drifts away in r; PyFly with
    the standard wind-to-body rotation stays with JSBSim, so the cause is PyFly's beta sign."""
    orig = doublets[("aileron", False)]["windows"][3.0]
    std = doublets[("aileron", True)]["windows"][3.0]
    for s in ("r_dps", "p_dps", "roll_deg"):
        assert std[s]["max_abs_diff"] < 0.3 * orig[s]["max_abs_diff"], (s, std[s], orig[s])
    assert std["r_dps"]["max_abs_diff"] < 3.0
    assert std["airspeed_mps"]["max_abs_diff"] < 0.1 < orig["airspeed_mps"]["max_abs_diff"]


# --------------------------------------------------------------------------------- modes
@pytest.mark.parametrize("mode", ["short_period", "phugoid", "roll", "spiral"])
def test_modes_match_pyfly(modes, mode):
    j, p = modes["jsbsim"][mode].eigenvalue, modes["pyfly"][mode].eigenvalue
    assert abs(j - p) < 0.01 * abs(p), (mode, j, p)


def test_short_period_uses_the_span_in_pitch_damping(modes):
    """C_mq scaled by b/(2V) (PyFly, x8.md), not c/(2V): PyFly with the chord convention (C_mq
    times c/b) has a short period of zeta 0.66, wn 11.7 rad/s instead of 0.96, 19.4 rad/s."""
    j = modes["jsbsim"]["short_period"]
    pf = pc.make_pyfly()
    chord = pc.pyfly_modes(V, params={"C_m_q": pf.params["C_m_q"] * pf.params["c"] / pf.params["b"]})["short_period"]
    assert j.zeta == pytest.approx(modes["pyfly"]["short_period"].zeta, abs=0.01)
    assert abs(j.zeta - chord.zeta) > 0.2 and abs(j.omega_n - chord.omega_n) > 5.0, (j, chord)


def test_dutch_roll_matches_pyfly_with_standard_wind_axes(modes):
    j = modes["jsbsim"]["dutch_roll"]
    p, s = modes["pyfly"]["dutch_roll"], modes["pyfly_std_axes"]["dutch_roll"]
    assert abs(j.eigenvalue - s.eigenvalue) < 0.01 * abs(s.eigenvalue), (j, s)
    assert abs(j.eigenvalue - p.eigenvalue) < 0.05 * abs(p.eigenvalue), (j, p)  # close, but
    assert abs(j.eigenvalue - s.eigenvalue) < 0.2 * abs(j.eigenvalue - p.eigenvalue)  # the beta sign is the gap
    # x8.md: the Dutch roll of this model is mildly unstable, in both simulators.
    assert -0.2 < j.zeta < 0 and -0.2 < p.zeta < 0, (j, p)


def test_roll_yaw_inertia_coupling_matches_pyfly():
    """JSBSim's response to a pure roll moment (the propeller torque, state frozen) equals
    PyFly's rigid-body equations for the same moment: the Ixz sign and the inertia agree."""
    sim = pc.make_jsbsim()
    trim = pc.jsbsim_trim(V, sim)
    acc = []
    for thr in (0.0, 1.0):
        sim.reset(pc.InitialState(airspeed_mps=V, alpha_deg=trim.alpha_deg, pitch_deg=trim.alpha_deg, altitude_m=0.0),
                  {**pc._jsbsim_commands(trim), "throttle": thr})
        acc.append([sim[f"accelerations/{a}dot-rad_sec2"] for a in "pqr"])
        dl = sim["moments/l-total-lbsft"] * 1.3558179483314
        if thr == 0.0:
            l0 = dl
    d_jsb = np.subtract(acc[1], acc[0])
    pf = pc.make_pyfly()
    d_pyfly = pf._f_omega_dot(0.0, np.zeros(3), np.array([dl - l0, 0.0, 0.0]))
    assert d_jsb == pytest.approx(d_pyfly, rel=1e-3, abs=1e-9)
    assert d_jsb[2] / d_jsb[0] == pytest.approx(1.0607, abs=1e-3)
