"""Physics checks of the aircraft as fwexp flies them in JSBSim (X8 and the stock c172p).

Each test compares against a physical expectation (equilibrium, sign conventions, stability,
the rigid-body equations, published actuator dynamics), not against numbers copied from the
model files, and each can fail. The comparison with PyFly is in test_pyfly_reference.py.

Every test runs on ``Simulation`` (or the env) exactly as the environment uses it. Several
guard the wrapper problems found and fixed earlier (docs/X8_MODEL.md, "Fixed problems"): the
trim keeping its state (trim alpha, equilibrium, hold), ``set_dt`` before ``load_model``
(actuator dynamics), actuators starting at their commands, the c172p's engine after a reset.
"""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import fwexp
from fwexp.resources import group_options
from fwexp.envs.factory import build_aircraft as load_aircraft
from fwexp.sim.simulation import InitialState, Simulation
from fwexp.validation.pyfly_compare import jsbsim_modes

HZ = 500  # fwexp's default JSBSim rate
ALT_M = 1000.0
X8_SPEEDS = (15.0, 18.0, 20.0, 22.0, 25.0)
N_M_PER_LBF_FT = 1.3558179483314
FT = 0.3048

# Reference inertia of the X8 (Gryte et al. 2018 / PyFly x8_param.mat, x8.md), kg m^2.
JX, JZ, JXZ = 1.229, 0.8808, 0.9343


# ------------------------------------------------------------------------------ helpers
@pytest.fixture(scope="module")
def x8():
    return load_aircraft("x8")


@pytest.fixture(scope="module")
def c172p():
    return load_aircraft("c172p")


def start_at_trim(sim: Simulation, v: float, trim=None, **overrides) -> object:
    trim = trim or sim.trim(v, ALT_M)
    sim.reset(InitialState(airspeed_mps=v, alpha_deg=trim.alpha_deg, pitch_deg=trim.alpha_deg, altitude_m=ALT_M),
              {**trim.commands, **overrides})
    return trim


def step_response(sim, v, prop, delta, seconds, read, trim=None, sample_hz=100):
    """Response to a step of ``prop`` by ``delta`` at t = 0 from trim, minus the response without it.

    Differencing against the unperturbed run from the same start removes whatever the start
    itself does (an imperfect trim, the lateral drift of the X8) from the measured effect.
    """
    trim = trim or sim.trim(v, ALT_M)
    out = []
    for d in (0.0, delta):
        start_at_trim(sim, v, trim)
        sim[prop] = sim[prop] + d
        rows = []
        for _ in range(int(seconds * sample_hz)):
            sim.run(sim.sim_hz // sample_hz)
            rows.append([sim[p] for p in read])
        out.append(np.array(rows))
    return out[1] - out[0]


# ---------------------------------------------------------------------------------- trim
def test_x8_trims_across_the_airspeed_range(x8):
    sim = Simulation(x8, HZ)
    trims = [sim.trim(v, ALT_M) for v in X8_SPEEDS]
    throttle = np.array([t.commands["throttle"] for t in trims])
    elevator = np.array([t.commands["elevator"] for t in trims])
    aileron = np.array([t.commands["aileron"] for t in trims])
    assert np.all((throttle > 0) & (throttle < 1)), throttle
    # Drag (parasitic, growing as V^2) dominates above the minimum-power speed: more throttle.
    assert np.all(np.diff(throttle[1:]) > 0) and throttle[-1] == throttle.max(), throttle
    # Speed stability (C_m_alpha < 0, C_m_de < 0): lower alpha at higher speed needs more
    # trailing-edge-down elevator, i.e. a larger elevator command.
    assert np.all(np.diff(elevator) > 0), elevator
    # The aileron only balances the propeller torque (< 1 N m): a fraction of a degree.
    assert np.all(np.abs(aileron) < 1.0 / 30.0), aileron


def test_x8_trim_alpha_is_plausible_and_falls_with_airspeed(x8):
    sim = Simulation(x8, HZ)
    alpha = np.array([sim.trim(v, ALT_M).alpha_deg for v in X8_SPEEDS])
    assert np.all((alpha > -5) & (alpha < 12)), alpha
    # Lift = weight: C_L falls as 1/V^2, so alpha falls with airspeed.
    assert np.all(np.diff(alpha) < 0), alpha


def test_x8_trim_point_is_an_equilibrium(x8):
    """Started at the trim point, the translational and pitch/roll accelerations are ~0.

    Not yaw: a flying wing without rudder cannot zero the yaw acceleration of the aileron's
    adverse yaw and of the propeller torque's inertia coupling at zero sideslip (|r_dot| < 0.01 rad/s^2).
    """
    sim = Simulation(x8, HZ)
    for v in X8_SPEEDS:
        start_at_trim(sim, v)
        acc = {a: sim[f"accelerations/{a}"] for a in ("udot-ft_sec2", "wdot-ft_sec2", "qdot-rad_sec2", "pdot-rad_sec2")}
        assert abs(acc["udot-ft_sec2"] * FT) < 0.01 and abs(acc["wdot-ft_sec2"] * FT) < 0.01, (v, acc)
        assert abs(acc["qdot-rad_sec2"]) < 0.01 and abs(acc["pdot-rad_sec2"]) < 0.01, (v, acc)


def test_x8_holds_trim_for_10_s_with_fixed_controls(x8):
    """Altitude within 0.5 m, pitch within 0.5 deg, roll within 5 deg over 10 s at every airspeed.

    A trimmed aircraft in calm air stays in equilibrium; altitude and pitch hold to centimetres
    and hundredths of a degree. The roll bound is looser: the X8's Dutch roll is mildly unstable
    (x8.md) and grows from the trim's residual yaw acceleration (1.3 deg after 10 s at 25 m/s; 3.2
    deg if C_Dp were the polar's 0.0197, through the larger propeller torque to balance).
    """
    sim = Simulation(x8, HZ)
    for v in X8_SPEEDS:
        start_at_trim(sim, v)
        h0, theta0 = sim["position/h-sl-ft"] * FT, sim["attitude/theta-deg"]
        h, theta, phi = [], [], []
        for _ in range(100):
            sim.run(HZ // 10)
            h.append(sim["position/h-sl-ft"] * FT - h0)
            theta.append(sim["attitude/theta-deg"] - theta0)
            phi.append(sim["attitude/phi-deg"])
        assert np.max(np.abs(h)) < 0.5, (v, "altitude", np.max(np.abs(h)))
        assert np.max(np.abs(theta)) < 0.5, (v, "pitch", np.max(np.abs(theta)))
        assert np.max(np.abs(phi)) < 5.0, (v, "roll", np.max(np.abs(phi)))


# ------------------------------------------------------------------------------ actuators
def test_x8_actuators_have_the_published_dynamics(x8):
    """Throttle: first-order lag, tau = 0.2 s -> 1 - 1/e = 63 % of a step after 0.2 s.
    Elevons: rate limit 200 deg/s (PyFly's dot_max 3.4907 rad/s) on a full-scale step."""
    sim = Simulation(x8, HZ)
    trim = sim.trim(20.0, ALT_M)
    start_at_trim(sim, 20.0, trim, elevator=0.0)
    thr0 = sim["fcs/throttle-pos-norm"]
    sim["fcs/throttle-cmd-norm"] = thr0 + 0.4
    sim["fcs/elevator-cmd-norm"] = 1.0  # 0 -> 30 deg on both elevons
    prev, rate = sim["fcs/elevon-left-pos-rad"], []
    for _ in range(int(0.2 * HZ)):
        sim.run(1)
        x = sim["fcs/elevon-left-pos-rad"]
        rate.append((x - prev) * HZ)
        prev = x
    frac = (sim["fcs/throttle-pos-norm"] - thr0) / 0.4
    assert frac == pytest.approx(1 - math.exp(-1), abs=0.02), frac
    assert math.degrees(max(rate)) < 200.0 * 1.01, math.degrees(max(rate))
    assert math.degrees(max(rate)) > 200.0 * 0.95  # the limit is reached: the lag alone would be faster


def test_x8_actuators_start_at_their_commands(x8):
    """After ``start`` every lag (both elevon stages, the throttle) sits at its command and
    stays there: an episode begins with the surfaces where the commands put them, not on the
    way there from zero."""
    sim = Simulation(x8, HZ)
    de, da, thr = 0.2, -0.1, 0.7  # left elevon = (de + da) 30 deg = 3 deg, right = (de - da) 30 deg = 9 deg
    start_at_trim(sim, 20.0, sim.trim(20.0, ALT_M), elevator=de, aileron=da, throttle=thr)
    want = {"left": math.radians(30.0 * (de + da)), "right": math.radians(30.0 * (de - da))}
    for _ in range(2):  # at t = 0, and 0.1 s later with the commands unchanged
        for side, rad in want.items():
            cmd = sim[f"fcs/elevon-{side}-cmd-rad"]
            assert cmd == pytest.approx(rad, abs=1e-6), (side, cmd, rad)  # the mixing, 30 deg full scale
            for stage in ("fast", "pos"):
                assert sim[f"fcs/elevon-{side}-{stage}-rad"] == pytest.approx(cmd, abs=1e-12), (side, stage)
        assert sim["fcs/throttle-pos-norm"] == pytest.approx(thr, abs=1e-9)
        sim.run(HZ // 10)


# ---------------------------------------------------------------------------------- signs
def test_x8_control_signs(x8):
    """+aileron (left elevon down) rolls right, -elevator (trailing edges up) pitches up, throttle speeds up."""
    sim = Simulation(x8, HZ)
    trim = sim.trim(20.0, ALT_M)
    rates = ("velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec", "velocities/vt-fps")
    d = step_response(sim, 20.0, "fcs/aileron-cmd-norm", +0.1, 0.2, rates, trim)
    assert math.degrees(d[-1, 0]) > 2.0, d[-1]
    d = step_response(sim, 20.0, "fcs/elevator-cmd-norm", -0.1, 0.2, rates, trim)
    assert math.degrees(d[-1, 1]) > 2.0, d[-1]
    d = step_response(sim, 20.0, "fcs/throttle-cmd-norm", +0.3, 3.0, rates, trim)
    assert d[-1, 3] * FT > 0.3, d[-1]


C172_RATES = ("velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec", "velocities/vt-fps")


@pytest.mark.parametrize("prop, delta, axis, sign", [
    ("fcs/aileron-cmd-norm", +0.2, 0, +1),   # JSBSim c172p: +aileron rolls right (p > 0), as the X8
    ("fcs/elevator-cmd-norm", -0.1, 1, +1),  # -elevator (stick back) pitches up (q > 0), as the X8
    ("fcs/rudder-cmd-norm", +0.2, 2, -1),    # +rudder yaws the nose LEFT (r < 0)
])
def test_c172p_control_signs(c172p, prop, delta, axis, sign):
    """The stock c172p's own conventions, measured 0.5 s after a step from trim at 40 m/s.

    Same signs as the X8 for aileron and elevator, so one policy convention fits both; the
    rudder's positive direction is nose left in JSBSim's c172p.
    """
    sim = Simulation(c172p, HZ)
    d = step_response(sim, 40.0, prop, delta, 0.5, C172_RATES)
    assert sign * math.degrees(d[-1, axis]) > 1.0, d[-1]
    others = [math.degrees(abs(d[-1, i])) for i in range(3) if i != axis]
    assert max(others) < math.degrees(abs(d[-1, axis])), d[-1]  # mostly the intended axis


def test_c172p_more_throttle_more_airspeed(c172p):
    sim = Simulation(c172p, HZ)
    d = step_response(sim, 40.0, "fcs/throttle-cmd-norm", +0.3, 3.0, C172_RATES)
    assert d[-1, 3] * FT > 0.5, d[-1]


def test_c172p_engine_runs_after_reset(c172p):
    """A reset c172p starts with its engine running at the rpm of its throttle: thrust from t = 0,
    and no spin-up or spin-down transient over the first seconds (rpm within 1 %)."""
    sim = Simulation(c172p, HZ)
    start_at_trim(sim, 40.0)
    rpm0 = sim["propulsion/engine/engine-rpm"]
    assert sim["propulsion/engine/thrust-lbs"] > 50.0
    sim.run(3 * HZ)
    assert sim["propulsion/engine/thrust-lbs"] > 50.0
    rpm = sim["propulsion/engine/engine-rpm"]
    assert rpm == pytest.approx(rpm0, rel=0.01), (rpm0, rpm)


# --------------------------------------------------------------------------- short period
def test_x8_short_period_settles_after_an_elevator_doublet(x8):
    """+-2 deg for 0.25 s each from t = 0.1 s: q (relative to the undisturbed flight) is back
    within 5 % of its peak 1 s after the doublet ends, and stays there to t = 3 s."""
    sim = Simulation(x8, HZ)
    trim = sim.trim(20.0, ALT_M)
    runs = []
    for amp in (0.0, 2.0 / 30.0):
        start_at_trim(sim, 20.0, trim)
        q = []
        for k in range(300):
            t = k * 0.01
            sim["fcs/elevator-cmd-norm"] = trim.commands["elevator"] + (
                amp if 0.1 <= t < 0.35 else -amp if 0.35 <= t < 0.6 else 0.0)
            sim.run(HZ // 100)
            q.append(math.degrees(sim["velocities/q-rad_sec"]))
        runs.append(np.array(q))
    dq, t = runs[1] - runs[0], (np.arange(300) + 1) * 0.01
    peak = np.max(np.abs(dq))
    assert peak > 2.0, peak
    assert np.max(np.abs(dq[t >= 1.6])) < 0.05 * peak, np.max(np.abs(dq[t >= 1.6]))


@pytest.mark.parametrize("v", [15.0, 20.0, 25.0])
def test_x8_short_period_is_damped(v):
    """Numerical linearisation (central differences of JSBSim's accelerations at trim): the short
    period is a stable, well-damped oscillation and faster than the phugoid."""
    modes = jsbsim_modes(v)
    sp, ph = modes["short_period"], modes["phugoid"]
    assert sp.zeta > 0.3, sp
    assert sp.omega_n > 5 * ph.omega_n, (sp, ph)
    assert modes["roll"].eigenvalue.real < 0


# ------------------------------------------------------------------------ inertia coupling
def _accelerations_at_trim(sim, trim, *, throttle=None, thrust_y_in=0.0):
    """pdot, qdot, rdot and total moments (N m) at the trim state; ``start`` puts the actuators at
    their commands, and one step with the integrators off lets the forces see the moved thrust."""
    start_at_trim(sim, 20.0, trim, **({} if throttle is None else {"throttle": throttle}))
    sim["external_reactions/thrust/location-y-in"] = thrust_y_in
    sim.run_frozen(1.0 / HZ)
    acc = np.array([sim[f"accelerations/{a}dot-rad_sec2"] for a in "pqr"])
    mom = np.array([sim[f"moments/{a}-total-lbsft"] for a in "lmn"]) * N_M_PER_LBF_FT
    return acc, mom


def test_x8_pure_roll_moment_couples_into_yaw_by_jxz_over_jz(x8):
    """A pure roll moment gives r_dot / p_dot = Jxz / Jz = +1.06 (x8.md: the Ixz sign check).

    The clean pure roll moment is the model's own propeller torque: with the state frozen at
    trim (p = q = r = 0, so no gyroscopic terms) and the aerodynamics unchanged, going from
    throttle 0 to 1 changes only the roll moment (thrust acts along x through the CG). The
    difference of the accelerations is then J^-1 (dL, 0, 0).
    """
    sim = Simulation(x8, HZ)
    trim = sim.trim(20.0, ALT_M)
    a0, m0 = _accelerations_at_trim(sim, trim, throttle=0.0)
    a1, m1 = _accelerations_at_trim(sim, trim, throttle=1.0)
    da, dm = a1 - a0, m1 - m0
    assert dm[0] < -0.5 and abs(dm[1]) < 1e-9 and abs(dm[2]) < 1e-9, dm  # pure roll moment
    gamma = JX * JZ - JXZ ** 2
    assert da[2] / da[0] == pytest.approx(JXZ / JZ, rel=1e-3), da
    assert da[0] == pytest.approx(JZ / gamma * dm[0], rel=1e-3), da
    assert abs(da[1]) < 1e-9


def test_x8_pure_yaw_moment_couples_into_roll_by_jxz_over_jx(x8):
    """A pure yaw moment gives p_dot / r_dot = Jxz / Jx = +0.76.

    Injected by moving the thrust (along x) 12 in to the right of the CG at the trim throttle,
    state frozen: the change is a pure yaw moment -y T (nose left).
    """
    sim = Simulation(x8, HZ)
    trim = sim.trim(20.0, ALT_M)
    a0, m0 = _accelerations_at_trim(sim, trim, thrust_y_in=0.0)
    a1, m1 = _accelerations_at_trim(sim, trim, thrust_y_in=12.0)
    da, dm = a1 - a0, m1 - m0
    thrust_n = sim["propulsion/x8/thrust-lbs"] * 4.4482216
    assert dm[2] == pytest.approx(-FT * thrust_n, rel=1e-6) and abs(dm[0]) < 1e-9 and abs(dm[1]) < 1e-9, dm
    gamma = JX * JZ - JXZ ** 2
    assert da[0] / da[2] == pytest.approx(JXZ / JX, rel=1e-3), da
    assert da[2] == pytest.approx(JX / gamma * dm[2], rel=1e-3), da


# ------------------------------------------------------------------------------ the env
WINDS = group_options("wind")


def test_wind_options_cover_the_published_set():
    assert {"calm", "constant", "light", "moderate", "severe", "gusty"} <= set(WINDS)


def _fly_env(wind, steps=200, seed=3):
    env = gym.make(fwexp.ENV_ID, wind=wind)
    try:
        obs, _ = env.reset(seed=seed, options={"initial": {"airspeed_mps": 20.0}})  # trimmed level flight
        u = env.unwrapped
        hold = u.action.copy()  # the trim commands, normalised
        states, reasons = [u.state.copy()], []
        for _ in range(steps):
            obs, reward, terminated, truncated, info = env.step(hold)
            assert np.all(np.isfinite(obs)) and np.isfinite(reward), (wind, obs, reward)
            states.append(u.state.copy())
            reasons.append(info["termination"])
            if terminated or truncated:
                break
        return np.array(states), reasons
    finally:
        env.close()


@pytest.mark.parametrize("wind", WINDS)
def test_env_flies_the_x8_in_every_wind(wind):
    states, reasons = _fly_env(wind)
    assert np.all(np.isfinite(states)), wind
    assert len(states) == 201 and not any(reasons), (wind, [r for r in reasons if r])


def test_env_steady_wind_leaves_the_air_relative_flight_unchanged():
    """A uniform steady wind only carries the aircraft along: attitude, rates, airspeed, alpha and
    beta stay those of calm air (to JSBSim's Earth-rotation terms), while turbulence does change them."""
    calm, _ = _fly_env("calm")
    steady, _ = _fly_env("constant")
    moderate, _ = _fly_env("moderate")
    air = slice(0, 8)  # roll, pitch, airspeed, p, q, r, alpha, beta
    assert np.max(np.abs(steady[:, air] - calm[:, air])) < 0.1
    assert np.max(np.abs(moderate[:, air] - calm[:, air])) > 0.1


@pytest.mark.parametrize("wind", ["moderate", "severe"])
def test_env_starts_relative_to_the_turbulent_air(wind):
    """After the turbulence warm-up, the episode's initial airspeed, alpha and sideslip are
    relative to the local air, turbulence included (``Simulation.start``): at t = 0 they equal
    those of the calm-air start, whatever the gust at that instant."""
    calm, _ = _fly_env("calm", steps=0)
    turbulent, _ = _fly_env(wind, steps=0)
    air = [2, 6, 7]  # airspeed, alpha, beta
    assert np.max(np.abs(turbulent[0, air] - calm[0, air])) < 0.01, (turbulent[0, air], calm[0, air])
