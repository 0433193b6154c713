"""Tests for fwexp.sim.wind on the stock JSBSim c172p at 1000 m (3281 ft)."""

import math
import os
import warnings

os.environ["JSBSIM_DEBUG"] = "0"  # before the first FGFDMExec

import jsbsim
import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from fwexp.envs.factory import build_wind
from fwexp.resources import group_options, load_option
from fwexp.sim import wind as W

FT = W.FT_PER_M
CTRL_DT_S = 0.01  # 100 Hz control
SUBSTEPS = 2  # JSBSim at 200 Hz
TOTAL = ("atmosphere/total-wind-north-fps", "atmosphere/total-wind-east-fps",
         "atmosphere/total-wind-down-fps")
TURB = ("atmosphere/turb-north-fps", "atmosphere/turb-east-fps", "atmosphere/turb-down-fps")
MEAN = ("atmosphere/wind-north-fps", "atmosphere/wind-east-fps", "atmosphere/wind-down-fps")


def make_fdm():
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.disable_output()
    fdm.load_model("c172p")
    fdm.set_dt(CTRL_DT_S / SUBSTEPS)
    fdm["ic/h-sl-ft"] = 3281
    fdm["ic/vc-kts"] = 90
    fdm.run_ic()
    return fdm


def read(fdm, props):
    return np.array([fdm[p] for p in props])


def fly(fdm, wind, n_steps, props=TOTAL, t0_s=0.0):
    """Env-like loop: wind.step() then the JSBSim sub-steps; records props."""
    out = np.empty((n_steps, len(props)))
    for i in range(n_steps):
        wind.step(fdm, t0_s + i * CTRL_DT_S)
        for _ in range(SUBSTEPS):
            fdm.run()
        out[i] = read(fdm, props)
    return out


def episode(wind, seed, n_steps=300, fdm=None):
    fdm = fdm or make_fdm()
    wind.reset(fdm, np.random.default_rng(seed))
    return fly(fdm, wind, n_steps)


# ---------------------------------------------------------------- calm / mean


def test_calm_gives_zero_total_wind_even_on_a_dirty_fdm():
    fdm = make_fdm()
    # Leave everything a previous episode could have left behind.
    W.Gusty(W.Turbulence(severity="severe", mean=W.ConstantWind(8, 90)),
            gust_rate_per_min=600, gust_speed_mps=(2.0, 6.0), gust_duration_s=(1.0, 4.0),
            gust_direction="3d").reset(fdm, np.random.default_rng(0))
    fdm["atmosphere/gust-north-fps"] = 10.0
    fly(fdm, W.Calm(), 50)
    calm = W.Calm()
    calm.reset(fdm, np.random.default_rng(1))
    tot = fly(fdm, calm, 100)
    assert np.all(tot == 0.0)
    assert fdm["atmosphere/turb-type"] == 0


def test_constant_wind_direction_is_where_it_blows_from():
    fdm = make_fdm()
    westerly = W.ConstantWind(speed_mps=(5.0, 5.0), direction_deg=(270.0, 270.0))
    westerly.reset(fdm, np.random.default_rng(0))
    tot = fly(fdm, westerly, 20)
    # From the west -> air moves east.
    np.testing.assert_allclose(tot[-1], [0.0, 5.0 * FT, 0.0], atol=1e-9)

    northerly = W.ConstantWind(speed_mps=3.0, direction_deg=0.0)
    northerly.reset(fdm, np.random.default_rng(0))
    np.testing.assert_allclose(fly(fdm, northerly, 5)[-1], [-3.0 * FT, 0.0, 0.0], atol=1e-9)


def test_constant_wind_draws_mean_per_episode():
    fdm = make_fdm()
    w = W.ConstantWind(speed_mps=(2.0, 8.0), direction_deg=(0.0, 360.0))
    draws = []
    for seed in range(5):
        w.reset(fdm, np.random.default_rng(seed))
        assert 2.0 <= w.drawn_speed_mps <= 8.0 and 0.0 <= w.drawn_direction_deg < 360.0
        tot = fly(fdm, w, 5)[-1] / FT
        th = math.radians(w.drawn_direction_deg)
        np.testing.assert_allclose(
            tot, [-w.drawn_speed_mps * math.cos(th), -w.drawn_speed_mps * math.sin(th), 0.0],
            atol=1e-9)
        draws.append((w.drawn_speed_mps, w.drawn_direction_deg))
    assert len(set(draws)) == 5


def test_turbulence_with_mean_wind_sets_mean_and_turbulence_axes():
    fdm = make_fdm()
    w = W.Turbulence(severity="light", mean=W.ConstantWind(6.0, 270.0))
    w.reset(fdm, np.random.default_rng(0))
    np.testing.assert_allclose(read(fdm, MEAN), [0.0, 6.0 * FT, 0.0], atol=1e-9)
    # Dryden u-axis along the mean wind (blowing towards east = 90 deg).
    assert fdm["atmosphere/psiw-rad"] == pytest.approx(math.pi / 2)
    tot = fly(fdm, w, 200)
    assert np.abs(tot - read(fdm, MEAN)).max() > 0.1  # turbulence on top


# ------------------------------------------------------------------- seeding


def test_same_seed_same_turbulence_different_seed_differs():
    a = episode(build_wind("moderate"), seed=42)
    b = episode(build_wind("moderate"), seed=42)
    c = episode(build_wind("moderate"), seed=43)
    assert np.abs(a).max() > 0.5  # turbulence actually present
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.5


def test_interleaved_instances_do_not_disturb_each_other():
    ref = episode(build_wind("moderate"), seed=7)
    seeds, substeps = (7, 8, 7, 8), (2, 3, 2, 2)  # instance 1 does more work per step
    fdms = [make_fdm() for _ in seeds]
    winds = [build_wind("moderate") for _ in seeds]
    for fdm, w, seed in zip(fdms, winds, seeds):
        w.reset(fdm, np.random.default_rng(seed))
    out = np.empty((len(seeds), 300, 3))
    for i in range(300):
        for k, (fdm, w) in enumerate(zip(fdms, winds)):
            w.step(fdm, i * CTRL_DT_S)
            for _ in range(substeps[k]):
                fdm.run()
            out[k, i] = read(fdm, TOTAL)
    np.testing.assert_array_equal(out[0], ref)
    np.testing.assert_array_equal(out[2], ref)
    assert np.abs(out[0] - out[3]).max() > 0.5  # same work, other seed


def test_reproducible_across_episodes_with_reset_to_initial_conditions():
    ref = episode(build_wind("moderate"), seed=5)
    fdm = make_fdm()
    w = build_wind("moderate")
    episode(w, seed=99, fdm=fdm)
    fdm.reset_to_initial_conditions(0)  # clears the Dryden filter states
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = episode(w, seed=5, fdm=fdm)
    np.testing.assert_array_equal(again, ref)


def test_warns_when_run_ic_left_stale_dryden_state():
    fdm = make_fdm()
    w = build_wind("moderate")
    episode(w, seed=99, fdm=fdm)
    fdm.run_ic()  # does not clear FGWinds' filter states
    with pytest.warns(RuntimeWarning, match="reset_to_initial_conditions"):
        w.reset(fdm, np.random.default_rng(5))


# ------------------------------------------------------------ intensity / NaN


def test_turbulence_levels_set_milspec_properties():
    expected = {"light": (3, 15.0), "moderate": (4, 30.0), "severe": (6, 45.0)}
    for name, (index, kt) in expected.items():
        fdm = make_fdm()
        build_wind(name).reset(fdm, np.random.default_rng(0))
        assert fdm["atmosphere/turb-type"] == 3  # Milspec; 1 would do nothing, 4 NaNs in run_ic
        assert fdm["atmosphere/turbulence/milspec/severity"] == index
        assert fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] == pytest.approx(
            kt * 1.6878099, rel=1e-6)


def test_rms_grows_light_moderate_severe_at_1000m():
    rms = {}
    for name in ("light", "moderate", "severe"):
        fdm = make_fdm()
        w = build_wind(name)
        w.reset(fdm, np.random.default_rng(3))  # same noise sequence for all levels
        turb = fly(fdm, w, 2000, props=TURB) / FT  # 20 s
        assert fdm["position/h-sl-ft"] > 2000  # still on the high-altitude table
        rms[name] = np.sqrt((turb**2).mean(axis=0))
    assert np.all(rms["light"] < rms["moderate"]) and np.all(rms["moderate"] < rms["severe"])
    # MIL-F-8785C Fig. 7 at 3281 ft: 7.28 / 10.37 / 21.73 ft/s (1e-2 / 1e-3 / 1e-5).
    np.testing.assert_allclose(rms["moderate"] / rms["light"], 10.37 / 7.28, rtol=0.15)
    np.testing.assert_allclose(rms["severe"] / rms["light"], 21.73 / 7.28, rtol=0.15)
    assert 0.5 < rms["light"].mean() < 4.0  # order of the 2.2 m/s nominal sigma


def test_no_nan_with_turbulence_over_20s_and_next_episode():
    fdm = make_fdm()
    w = build_wind("gusty")
    state = ("velocities/u-fps", "velocities/v-fps", "velocities/w-fps", "velocities/p-rad_sec",
             "velocities/q-rad_sec", "velocities/r-rad_sec", "attitude/phi-rad",
             "attitude/theta-rad", "position/h-sl-ft")
    for seed in (0, 1):  # 2nd episode: turbulence is still on during its run_ic
        w.reset(fdm, np.random.default_rng(seed))
        out = fly(fdm, w, 2000, props=TOTAL + TURB + state)
        assert np.isfinite(out).all()
        assert np.abs(out[:, :3]).max() > 1.0
        fdm.reset_to_initial_conditions(0)


# --------------------------------------------------------------------- gusts


def test_gusty_produces_gusts_with_drawn_magnitude_in_total_wind():
    fdm = make_fdm()
    w = W.Gusty(W.Turbulence(severity="light"), gust_rate_per_min=20,
                gust_speed_mps=(3.0, 5.0), gust_duration_s=(1.0, 1.5), gust_direction="3d")
    w.reset(fdm, np.random.default_rng(11))
    rec = fly(fdm, w, 3000, props=TOTAL + TURB + MEAN)  # 30 s
    gust_fps = rec[:, 0:3] - rec[:, 3:6] - rec[:, 6:9]  # total = mean + gust + turbulence
    t = np.arange(3000) * CTRL_DT_S
    assert len(w.gusts) >= 3
    isolated = [g for g in w.gusts
                if g[0] + g[1] < t[-1]
                and all(h is g or h[0] > g[0] + g[1] or h[0] + h[1] < g[0] for h in w.gusts)]
    assert isolated
    for start_s, dur_s, speed_mps, unit in isolated:
        win = (t >= start_s) & (t <= start_s + dur_s)
        seg = gust_fps[win] / FT
        k = np.argmax(np.linalg.norm(seg, axis=1))
        assert np.linalg.norm(seg[k]) == pytest.approx(speed_mps, rel=0.01)
        np.testing.assert_allclose(seg[k] / np.linalg.norm(seg[k]), unit, atol=1e-6)
    quiet = np.ones_like(t, dtype=bool)
    for start_s, dur_s, _, _ in w.gusts:
        quiet &= ~((t >= start_s - CTRL_DT_S) & (t <= start_s + dur_s + CTRL_DT_S))
    assert quiet.any() and np.abs(gust_fps[quiet]).max() < 1e-9


@pytest.mark.parametrize("direction", ["3d", "vertical"])
def test_gust_directions_are_unit_vectors_of_their_kind(direction):
    fake = {p: 0.0 for p in TURB}  # a dict stands in for the FDM
    w = W.Gusty(W.Turbulence(severity="light"), gust_rate_per_min=60.0, gust_speed_mps=(2.0, 6.0),
                gust_duration_s=(1.0, 4.0), gust_direction=direction)
    w.reset(fake, np.random.default_rng(3))
    for i in range(6000):  # 10 min at 10 Hz: ~600 gusts
        w.step(fake, i * 0.1)
    units = np.array([g[3] for g in w.gusts])
    assert len(units) > 400
    np.testing.assert_allclose(np.linalg.norm(units, axis=1), 1.0, rtol=1e-12)
    up = np.mean(units[:, 2] > 0)
    assert 0.4 < up < 0.6  # up and down alike
    if direction == "vertical":  # straight up or down
        assert np.all(units[:, :2] == 0.0) and set(np.abs(units[:, 2])) == {1.0}
    else:  # uniform on the sphere: every axis takes both signs, |z| averages 1/2
        assert all(0.4 < np.mean(units[:, k] > 0) < 0.6 for k in range(2))
        assert np.mean(np.abs(units[:, 2])) == pytest.approx(0.5, abs=0.05)


def test_constant_wind_ranges_and_bad_speed():
    w = W.ConstantWind(speed_mps=(0.0, 10.0), direction_deg=(0.0, 360.0))
    assert (w.speed_mps, w.direction_deg) == ((0.0, 10.0), (0.0, 360.0))
    assert (w.drawn_speed_mps, w.drawn_direction_deg) == (0.0, 0.0)  # before the first reset: calm
    with pytest.raises(ValueError, match="speed_mps must be >= 0"):
        W.ConstantWind(speed_mps=(-1.0, 2.0), direction_deg=0.0)


def test_gust_arrivals_are_poisson_with_configured_rate_and_direction():
    fake = {p: 0.0 for p in TURB}  # a dict stands in for the FDM (no JSBSim needed)
    w = W.Gusty(W.Turbulence(severity="light"), gust_rate_per_min=6.0,
                gust_speed_mps=(2.0, 6.0), gust_duration_s=(1.0, 4.0),
                gust_direction="horizontal")
    w.reset(fake, np.random.default_rng(0))
    for i in range(36000):  # one hour at 10 Hz
        w.step(fake, 100.0 + i * 0.1)  # episode clock need not start at 0
    n = len(w.gusts)
    assert abs(n - 360) < 4 * math.sqrt(360)
    speeds = np.array([g[2] for g in w.gusts])
    durations = np.array([g[1] for g in w.gusts])
    units = np.array([g[3] for g in w.gusts])
    assert speeds.min() >= 2.0 and speeds.max() <= 6.0 and durations.min() >= 1.0
    assert np.all(units[:, 2] == 0.0)
    np.testing.assert_allclose(np.linalg.norm(units, axis=1), 1.0)
    # Same rng -> same gusts; different rng -> different gusts.
    w2 = W.Gusty(W.Turbulence(severity="light"), gust_rate_per_min=6.0, gust_speed_mps=(2.0, 6.0),
                 gust_duration_s=(1.0, 4.0), gust_direction="3d")
    starts = []
    for seed in (0, 0, 1):
        w2.reset(fake, np.random.default_rng(seed))
        for i in range(6000):
            w2.step(fake, i * 0.1)
        starts.append([g[0] for g in w2.gusts])
    assert starts[0] == starts[1] != starts[2]


# ---------------------------------------------------------------- build_wind


def test_build_wind_by_name_cfg_and_object():
    kinds = {"calm": W.Calm, "constant": W.ConstantWind, "light": W.Turbulence,
             "moderate": W.Turbulence, "severe": W.Turbulence, "gusty": W.Gusty,
             "pyfly_light": W.Turbulence, "pyfly_moderate": W.Turbulence, "pyfly_severe": W.Turbulence}
    assert set(group_options("wind")) == set(kinds)
    for name, cls in kinds.items():
        assert type(build_wind(name)) is cls
        # Each option, its defaults list applied (gusty composes moderate), is instantiable on its own.
        obj = instantiate(OmegaConf.create(load_option("wind", name)))
        assert type(obj) is cls and isinstance(obj, W.Wind)
    gusty = build_wind("gusty")
    assert isinstance(gusty.turbulence, W.Turbulence) and gusty.turbulence.severity_index == 4
    cfg = {"_target_": "fwexp.sim.wind.ConstantWind", "speed_mps": [1, 2], "direction_deg": 90}
    assert build_wind(cfg).speed_mps == (1.0, 2.0)
    assert isinstance(build_wind(OmegaConf.create(cfg)), W.ConstantWind)
    obj = W.Calm()
    assert build_wind(obj) is obj
    assert isinstance(build_wind(None), W.Calm)


def test_build_wind_unknown_name_lists_allowed_names():
    with pytest.raises(ValueError, match="allowed") as err:
        build_wind("hurricane")
    assert "moderate" in str(err.value) and "gusty" in str(err.value)
    with pytest.raises(ValueError):
        W.Turbulence(severity="extreme")


def test_env_warms_turbulence_up_before_the_episode():
    """Dryden filters start at zero; after the warm-up the first step already has the
    nominal intensity (MIL-F-8785C moderate at high altitude: sigma = 3.16 m/s)."""
    from fwexp.envs import AttitudeEnv
    from fwexp.sim.wind import Turbulence

    def rms_at_start(warmup_s):
        env = AttitudeEnv(wind=Turbulence(severity="moderate", warmup_s=warmup_s))
        winds = []
        for seed in range(30):
            env.reset(seed=seed)
            fdm = env.sim.fdm
            winds.append([fdm[f"atmosphere/total-wind-{a}-fps"] for a in ("north", "east", "down")])
        return float(np.sqrt(np.mean(np.square(winds)))) * 0.3048

    warm = rms_at_start(60.0)
    assert 2.2 < warm < 4.5
    assert rms_at_start(0.0) < 0.6 * warm  # only the 2 s of actuator settling ran the filters


def test_pyfly_levels_match_pyfly_intensities():
    """The pyfly_* options carry PyFly's turbulence strength (3-axis RMS of its Dryden model:
    sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 at its h = 100),
    within 15 %, and are weaker than the MIL-F-8785C levels at 1000 m."""
    from fwexp.envs import AttitudeEnv

    def rms_mps(wind):
        env = AttitudeEnv(wind=wind)
        winds = []
        for seed in range(25):
            env.reset(seed=seed, options={"initial": {"airspeed_mps": 20.0}})
            winds.append([env.sim.fdm[f"atmosphere/total-wind-{a}-fps"] for a in ("north", "east", "down")])
        return float(np.sqrt(np.mean(np.square(winds)))) * 0.3048

    for name, w20_kt in (("light", 15.0), ("moderate", 30.0), ("severe", 45.0)):
        sigma_w = 0.1 * w20_kt * 0.514444
        sigma_u = sigma_w / (0.177 + 0.000823 * 100) ** 0.4
        pyfly_rms = np.sqrt((2 * sigma_u**2 + sigma_w**2) / 3)
        ours = rms_mps(f"pyfly_{name}")
        assert abs(ours - pyfly_rms) < 0.15 * pyfly_rms, (name, ours, pyfly_rms)
        assert ours < rms_mps(name)
