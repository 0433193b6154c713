"""The flight envelope against independent numbers: the X8's published coefficients worked by
hand, JSBSim's own trims (longitudinal, and the C172P's turn trim), and the physics of
glides and climbs; then the object's methods and its caches."""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from fwexp.eval.scenarios import generate
from fwexp.sim import envelope as env_mod
from fwexp.envs.factory import build_aircraft as load_aircraft
from fwexp.sim.envelope import Envelope, EnvelopeError, boundary, compute_envelope, equilibrium
from fwexp.sim.simulation import Simulation, TrimError
from fwexp.sim.units import M_PER_FT

HZ, ALT_M = 500, 1000.0
LBF_N = 4.4482216152605
SLUG_FT3_KG_M3 = 515.378818

# X8 coefficients (Gryte et al. 2018 as in PyFly; x8.md), per rad
CL0, CL_A, CL_DE = 0.086736, 4.02033, 0.278074
CDP, OSWALD, CD_DE = 0.0102, 0.9935, 0.063347
S_M2, SPAN_M, MASS_KG = 0.75, 2.1, 3.364
S_PROP_M2, C_PROP, K_MOTOR_MPS = 0.101788, 0.248, 37.42
ELEVATOR_RAD_PER_CMD = math.radians(30.0)  # virtual elevator: command ±1 = ±30 deg


@pytest.fixture(scope="module")
def x8_sim():
    return Simulation(load_aircraft("x8"), HZ)


@pytest.fixture(scope="module")
def x8_level():
    return compute_envelope("x8", ALT_M, HZ)


@pytest.fixture(scope="module")
def c172p_level():
    return compute_envelope("c172p", ALT_M, HZ)


def x8_coefficients(alpha_deg: float, elevator_cmd: float) -> tuple[float, float]:
    """C_L, C_D of the X8 in attached flow (the stall blend is ~1e-5 at these alphas)."""
    a, de = math.radians(alpha_deg), elevator_cmd * ELEVATOR_RAD_PER_CMD
    cl_lin = CL0 + CL_A * a
    aspect = SPAN_M ** 2 / S_M2
    return cl_lin + CL_DE * de, CDP + cl_lin ** 2 / (math.pi * OSWALD * aspect) + CD_DE * de ** 2


def start_trim(sim, v):
    return sim.trim_longitudinal(v, ALT_M, 0.0)


# ------------------------------------------------------------------ independent physics
def test_x8_glide_angle_is_minus_atan_drag_over_lift(x8_sim, x8_level):
    """Throttle zero gives no thrust (PyFly's law), so the glide satisfies tan(-gamma) = D / L."""
    alpha, gamma, commands = boundary(x8_sim, 18.0, 0.0, ALT_M, start_trim(x8_sim, 18.0), "min")
    assert commands["throttle"] == 0.0
    cl, cd = x8_coefficients(alpha, commands["elevator"])
    assert gamma == pytest.approx(-math.degrees(math.atan(cd / cl)), abs=0.01)
    assert x8_level.pitch_range(18.0)[0] == pytest.approx(alpha + gamma, abs=1e-6)


def test_x8_full_throttle_climb_balances_thrust_drag_and_weight(x8_sim):
    """At full throttle the climb is T cos(a) - D = W sin(gamma), with PyFly's thrust law by hand."""
    v = 20.0
    alpha, gamma, commands = boundary(x8_sim, v, 0.0, ALT_M, start_trim(x8_sim, v), "max")
    assert commands["throttle"] == 1.0
    rho = x8_sim["atmosphere/rho-slugs_ft3"] * SLUG_FT3_KG_M3
    weight_n = MASS_KG * x8_sim["accelerations/gravity-ft_sec2"] * M_PER_FT
    thrust_n = 0.5 * rho * S_PROP_M2 * C_PROP * K_MOTOR_MPS * (K_MOTOR_MPS - v)
    cl, cd = x8_coefficients(alpha, commands["elevator"])
    qs = 0.5 * rho * v ** 2 * S_M2
    a = math.radians(alpha)
    along = (thrust_n * math.cos(a) - qs * cd) / weight_n        # = sin(gamma)
    normal = (qs * cl + thrust_n * math.sin(a)) / weight_n        # = cos(gamma)
    # the weight JSBSim balances is gravity less the Earth's centrifugal 0.034 m/s^2 (0.35 %)
    assert math.hypot(along, normal) == pytest.approx(0.9965, abs=1e-3)
    assert gamma == pytest.approx(math.degrees(math.atan2(along, normal)), abs=0.05)


def jsbsim_trim_bisection(sim, v, direction, tol_deg=0.01):
    """The last flight-path angle JSBSim's own trim reaches within the throttle limits."""
    good, bad = 0.0, None
    while bad is None:
        try:
            sim.trim_longitudinal(v, ALT_M, good + direction * 2.0)
            good += direction * 2.0
        except TrimError:
            bad = good + direction * 2.0
    while abs(bad - good) > tol_deg:
        mid = 0.5 * (good + bad)
        try:
            sim.trim_longitudinal(v, ALT_M, mid)
            good = mid
        except TrimError:
            bad = mid
    return sim.trim_longitudinal(v, ALT_M, good)


@pytest.mark.parametrize("v", [15.0, 20.0, 25.0])
def test_x8_boundaries_match_jsbsim_trim_swept_over_gamma(x8_sim, x8_level, v):
    with env_mod._quiet_stdout():
        lo, hi = (jsbsim_trim_bisection(x8_sim, v, d) for d in (-1.0, 1.0))
    assert lo.commands["throttle"] < 0.002 and hi.commands["throttle"] > 0.998
    pitch_lo, pitch_hi = x8_level.pitch_range(v)
    assert pitch_lo == pytest.approx(lo.alpha_deg + lo.gamma_deg, abs=0.02)
    assert pitch_hi == pytest.approx(hi.alpha_deg + hi.gamma_deg, abs=0.02)


def test_envelope_is_monotone_where_physics_says(x8_level, c172p_level):
    """Above the minimum-drag speed a faster aircraft glides steeper and, with thrust falling
    off with speed (both models), climbs shallower: both pitch limits fall with airspeed."""
    for e in (x8_level, c172p_level):
        assert np.all(np.diff(e.pitch_min_deg) < 0), e.aircraft
        assert np.all(np.diff(e.pitch_max_deg) < 0), e.aircraft


def test_x8_numbers_and_nothing_below_minus_5_deg(x8_level):
    lo15, hi15 = x8_level.pitch_range(15.0)
    lo25, hi25 = x8_level.pitch_range(25.0)
    assert (lo15, hi15) == (pytest.approx(1.0, abs=0.3), pytest.approx(21.5, abs=0.5))
    assert (lo25, hi25) == (pytest.approx(-4.8, abs=0.3), pytest.approx(6.6, abs=0.5))
    assert min(x8_level.pitch_min_deg) > -5.0


def test_c172p_envelope_is_sane(c172p_level):
    sim = Simulation(load_aircraft("c172p"), HZ)
    lo, hi = np.array(c172p_level.pitch_min_deg), np.array(c172p_level.pitch_max_deg)
    assert np.all(np.isfinite(lo)) and np.all(hi - lo > 3.0)
    assert c172p_level.airspeed_range_mps == (30.0, 50.0)
    for v in (30.0, 40.0, 50.0):  # level flight (pitch = trim alpha) lies inside
        assert c172p_level.holds(sim.trim_longitudinal(v, ALT_M).alpha_deg, v, margin_deg=1.0)


# ---------------------------------------------------------------------------- banked turns
def test_turn_equilibrium_agrees_with_jsbsim_turn_trim_on_the_c172p():
    """JSBSim's own coordinated-turn trim (mode 5, with rudder) at 30 deg bank, level: holding its
    throttle, the equilibrium flies level too, at its alpha."""
    sim = Simulation(load_aircraft("c172p"), HZ)
    start = start_trim(sim, 40.0)
    sim["ic/phi-deg"], sim["ic/gamma-deg"] = 30.0, 0.0
    sim["simulation/do_simple_trim"] = 5
    alpha_j, throttle_j, gamma_j = sim["aero/alpha-deg"], sim["fcs/throttle-cmd-norm"], sim["flight-path/gamma-deg"]
    x = equilibrium(sim, 40.0, 30.0, ALT_M, {"aileron": 0.0, "rudder": 0.0, "throttle": throttle_j}, "elevator",
                    (start.alpha_deg, 0.0, start.commands["elevator"]))
    assert x is not None
    assert x[0] == pytest.approx(alpha_j, abs=0.05)
    # JSBSim's turn trim flies 0.7 deg of sideslip and rudder, a little more drag: 0.20 deg measured
    assert x[1] == pytest.approx(gamma_j, abs=0.3)


def test_x8_bank_moves_the_pitch_limits_by_little(x8_level):
    """Load factor 1/cos(phi) narrows the flight-path range, but the Euler pitch of a banked
    aircraft is about gamma + alpha cos(phi), and alpha grows: the pitch limits barely move."""
    for bank, tol_deg in ((15.0, 0.1), (30.0, 0.3)):
        banked = compute_envelope("x8", ALT_M, HZ, bank_deg=bank)
        assert np.max(np.abs(np.subtract(banked.pitch_min_deg, x8_level.pitch_min_deg))) < tol_deg
        assert np.max(np.abs(np.subtract(banked.pitch_max_deg, x8_level.pitch_max_deg))) < tol_deg


def test_x8_bank_narrows_the_flight_path_range(x8_sim):
    start = start_trim(x8_sim, 18.0)
    level = [boundary(x8_sim, 18.0, 0.0, ALT_M, start, s)[1] for s in ("min", "max")]
    banked = [boundary(x8_sim, 18.0, 30.0, ALT_M, start, s)[1] for s in ("min", "max")]
    assert banked[0] < level[0] - 0.2 and banked[1] < level[1] - 0.2  # more drag: steeper glide, shallower climb


def test_elevator_limit_binds_before_the_throttle():
    """A C172P whose elevator may only go to -0.2 (it needs -0.4 to glide at 30 m/s): the lower
    limit is then the elevator's, at some throttle above zero, and a higher pitch."""
    spec = load_aircraft("c172p")
    narrow = replace(spec, channels=tuple(replace(c, min=-0.2) if c.name == "elevator" else c for c in spec.channels))
    sim = Simulation(narrow, HZ)
    start = start_trim(sim, 30.0)
    free = boundary(Simulation(spec, HZ), 30.0, 0.0, ALT_M, start, "min")
    bound = boundary(sim, 30.0, 0.0, ALT_M, start, "min")
    assert free[2]["elevator"] < -0.3
    assert bound[2]["elevator"] == -0.2 and 0.0 < bound[2]["throttle"] <= 1.0
    assert bound[0] + bound[1] > free[0] + free[1] + 1.0


# -------------------------------------------------------------------------- the object
SMALL = Envelope((10.0, 20.0), (0.0, -10.0), (20.0, 0.0), 1000.0, "test")


def test_pitch_range_interpolates_and_is_nan_outside():
    assert SMALL.pitch_range(15.0) == (pytest.approx(-5.0), pytest.approx(10.0))
    assert all(math.isnan(x) for x in SMALL.pitch_range(25.0))


def test_holds_with_margin():
    assert SMALL.holds(9.0, 15.0) and SMALL.holds(9.0, 15.0, margin_deg=1.0)
    assert not SMALL.holds(9.5, 15.0, margin_deg=1.0)
    assert not SMALL.holds(-6.0, 15.0) and not SMALL.holds(0.0, 25.0)


def test_clamp_airspeed_moves_to_the_nearest_holdable_speed():
    assert SMALL.clamp_airspeed(5.0, 15.0) == 15.0              # already holdable
    v = SMALL.clamp_airspeed(15.0, 19.0, margin_deg=1.0)        # too slow to hold 15 deg... at 19: hi 2
    assert SMALL.holds(15.0, v, margin_deg=1.0) and v == pytest.approx(12.0, abs=0.02)
    v = SMALL.clamp_airspeed(-8.0, 11.0)                        # too slow to glide that steeply
    assert SMALL.holds(-8.0, v) and v == pytest.approx(18.0, abs=0.02)
    assert SMALL.clamp_airspeed(-30.0, 12.0) == pytest.approx(20.0)  # none holds: the closest


def test_dict_round_trip_keeps_nan():
    e = Envelope((10.0, 20.0), (math.nan, -1.0), (math.nan, 5.0), 500.0, "x", 15.0)
    text = json.dumps(e.to_dict())
    assert "NaN" not in text
    back = Envelope.from_dict(json.loads(text))
    assert back.airspeeds_mps == e.airspeeds_mps and math.isnan(back.pitch_min_deg[0]) and back.bank_deg == 15.0
    with pytest.raises(EnvelopeError, match="unknown keys"):
        Envelope.from_dict({**e.to_dict(), "extra": 1})


def test_intersect_keeps_the_tighter_limits():
    other = Envelope((10.0, 20.0), (1.0, -12.0), (19.0, 1.0), 1000.0, "test", 30.0)
    both = SMALL.intersect(other)
    assert both.pitch_min_deg == (1.0, -10.0) and both.pitch_max_deg == (19.0, 0.0) and both.bank_deg == 30.0


# --------------------------------------------------------------------------------- caching
@pytest.fixture
def counted(monkeypatch):
    calls = []
    real = env_mod.compute_envelope

    def counting(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(env_mod, "compute_envelope", counting)
    return calls


def test_disk_cache_computes_once_and_recomputes_for_a_new_key(tmp_path, counted):
    spec = load_aircraft("x8")
    first = env_mod.load_or_compute(spec, ALT_M, HZ, 0.0, tmp_path)
    second = env_mod.load_or_compute(spec, ALT_M, HZ, 0.0, tmp_path)
    assert len(counted) == 1 and first == second
    files = list(tmp_path.iterdir())
    assert len(files) == 1 and files[0].suffix == ".json"  # no temporary file left behind
    env_mod.load_or_compute(spec, 500.0, HZ, 0.0, tmp_path)
    assert len(counted) == 2


def test_a_corrupt_cache_file_is_recomputed(tmp_path, counted):
    spec = load_aircraft("x8")
    env_mod.load_or_compute(spec, ALT_M, HZ, 0.0, tmp_path)
    path = next(tmp_path.iterdir())
    path.write_text("{not json")
    env_mod.load_or_compute(spec, ALT_M, HZ, 0.0, tmp_path)
    assert len(counted) == 2 and json.loads(path.read_text())["aircraft"] == "x8"


def test_cache_key_follows_the_model_files_and_the_spec(tmp_path, monkeypatch):
    spec = load_aircraft("x8")
    model = tmp_path / "x8.xml"
    model.write_text("<fdm_config/>")
    monkeypatch.setattr(env_mod, "_model_files", lambda s: [model])
    key = env_mod.cache_key(spec, ALT_M, HZ, 0.0)
    model.write_text("<fdm_config> </fdm_config>")
    assert env_mod.cache_key(spec, ALT_M, HZ, 0.0) != key
    assert env_mod.cache_key(replace(spec, airspeed_mps=(16.0, 25.0)), ALT_M, HZ, 0.0) != \
        env_mod.cache_key(spec, ALT_M, HZ, 0.0)
    assert env_mod.cache_key(spec, ALT_M, 1000, 0.0) != env_mod.cache_key(spec, ALT_M, HZ, 0.0)


def test_in_process_cache_and_user_cache_dir(tmp_path, monkeypatch, counted):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert env_mod.cache_dir() == tmp_path / "fwexp"
    first = env_mod.envelope("x8", ALT_M, HZ)
    assert env_mod.envelope("x8", ALT_M, HZ) is first
    assert len(counted) == 1 and len(list((tmp_path / "fwexp").glob("envelope_x8_*.json"))) == 1


def test_bad_arguments_name_themselves():
    with pytest.raises(EnvelopeError, match="bank_deg"):
        compute_envelope("x8", bank_deg=85.0)
    with pytest.raises(EnvelopeError, match="points"):
        compute_envelope("x8", points=0)


# ----------------------------------------------------------------------------- the command
def test_envelope_command_writes_table_and_figure(tmp_path, monkeypatch):
    from fwexp.commands import envelope as command
    from fwexp.cli import compose_config

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    cfg = compose_config("envelope", ["envelope.bank_deg=[30.0]"])
    result = command.run(cfg, tmp_path / "out")
    written = json.loads((tmp_path / "out" / "envelope.json").read_text())
    assert (tmp_path / "out" / "envelope.png").stat().st_size > 10_000
    assert written["outside"] == result["outside"]
    level = Envelope.from_dict(written["envelope"])
    pairs = command.setpoint_pairs(generate({"generator": "random_steps", "count": 3, "seed": 0, "duration_s": 10.0,
                                             "setpoint": {"pitch_deg": [-30.0, -20.0]}}, (15.0, 25.0)))
    assert len(pairs) == 3 and command.outside(level, pairs, 0.0)["fraction"] == 1.0  # no X8 holds -20 deg
    for name in ("steps", "table1"):
        s = result["outside"][name]
        assert s["setpoints"] == 100 and 0.3 < s["fraction"] < 0.9


@pytest.mark.parametrize("argv,expected", [
    (["envelope", "envelope.bank_deg=[90]"], "envelope.bank_deg"),
    (["envelope", "envelope.scenarios=[nope]"], "envelope.scenarios: unknown ['nope']"),
])
def test_envelope_command_checks_are_one_line(argv, expected, capsys, tmp_path, monkeypatch):
    from fwexp import cli

    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err
