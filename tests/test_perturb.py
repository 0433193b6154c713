"""Model perturbation (fwexp/sim/perturb.py): the properties JSBSim ends up with, the physics they
change, the nominal model bit for bit, the per-reset random draw, bad input, and evaluate
flying a perturbed aircraft from the command line."""
import dataclasses
import hashlib
import json
import math

import numpy as np
import pytest

from fwexp.cli import main
from fwexp.envs import AttitudeEnv, make_env
from fwexp.resources import group_options
from fwexp.sim.aircraft import aircraft_spec
from fwexp.sim.envelope import compute_envelope
from fwexp.sim.perturb import Perturbation, PerturbError
from fwexp.sim.simulation import InitialState, Simulation
from fwexp.sim.units import FT_PER_M
from signing import sign

X8 = aircraft_spec("x8")
MASS_PROPS = ("inertia/mass-slugs", "inertia/cg-x-in", "inertia/cg-y-in", "inertia/cg-z-in", "inertia/ixx-slugs_ft2",
              "inertia/iyy-slugs_ft2", "inertia/izz-slugs_ft2", "inertia/ixz-slugs_ft2")
IN_PER_M = FT_PER_M * 12.0


def perturbed(**factors):
    return dataclasses.replace(X8, perturb=Perturbation(**factors))


def mass_properties(spec) -> dict:
    sim = Simulation(spec, 500)
    sim.fdm.run_ic()  # the mass-balance model runs with the initial condition
    return {p: sim[p] for p in MASS_PROPS}


@pytest.fixture(scope="module")
def nominal_mass():
    return mass_properties(X8)


# --------------------------------------------------------------------------- read back from JSBSim
@pytest.mark.parametrize("factors,expected", [
    ({"mass": 1.2}, {"inertia/mass-slugs": 1.2}),
    ({"mass": 0.8}, {"inertia/mass-slugs": 0.8}),
    ({"inertia": 0.5}, {p: 0.5 for p in MASS_PROPS[4:]}),
    ({"inertia": 1.5, "mass": 0.9}, {"inertia/mass-slugs": 0.9, **{p: 1.5 for p in MASS_PROPS[4:]}}),
])
def test_mass_and_inertia_factors_read_back(nominal_mass, factors, expected):
    got = mass_properties(perturbed(**factors))
    for prop, nominal in nominal_mass.items():
        assert got[prop] == pytest.approx(nominal * expected.get(prop, 1.0), rel=1e-9, abs=1e-9), prop


@pytest.mark.parametrize("shift_m", [0.01, -0.02])
def test_cg_shift_reads_back_with_mass_and_inertia_unchanged(nominal_mass, shift_m):
    got = mass_properties(perturbed(cg_aft_m=shift_m, mass=1.1))
    assert got["inertia/cg-x-in"] == pytest.approx(nominal_mass["inertia/cg-x-in"] + shift_m * IN_PER_M, abs=1e-9)
    assert got["inertia/mass-slugs"] == pytest.approx(1.1 * nominal_mass["inertia/mass-slugs"], rel=1e-12)
    for prop in MASS_PROPS[2:]:
        assert got[prop] == pytest.approx(nominal_mass[prop], abs=1e-9), prop


@pytest.mark.parametrize("key,prop", [("aileron", "perturb/aileron-effectiveness"),
                                      ("elevator", "perturb/elevator-effectiveness"),
                                      ("thrust", "perturb/thrust-factor")])
def test_scale_properties_are_set_after_every_load(key, prop):
    sim = Simulation(perturbed(**{key: 0.7}), 500)
    assert sim[prop] == 0.7
    sim.reload()
    assert sim[prop] == 0.7
    assert Simulation(X8, 500)[prop] == 1.0


# --------------------------------------------------------------------------- physics
def _state_with(spec, commands, **state):
    """The JSBSim instance at ``state`` in calm air, actuators at ``commands``, nothing integrated."""
    sim = Simulation(spec, 500)
    sim.accelerations(InitialState(**{"airspeed_mps": 18.0, "alpha_deg": 4.0, **state}), commands)
    return sim


COMMANDS = {"aileron": 0.2, "elevator": -0.1, "throttle": 0.6}


def test_elevator_factor_scales_the_pitch_moment_per_unit_elevator():
    nominal, half = (_state_with(s, COMMANDS) for s in (X8, perturbed(elevator=0.5)))
    assert nominal["fcs/virtual-elevator-pos-rad"] == half["fcs/virtual-elevator-pos-rad"] != 0
    assert half["aero/moment/Pitch_de"] == pytest.approx(0.5 * nominal["aero/moment/Pitch_de"], rel=1e-12)
    assert half["aero/moment/Pitch_alpha"] == nominal["aero/moment/Pitch_alpha"]  # nothing else moves


def test_aileron_factor_scales_the_roll_moment_per_unit_aileron():
    zero = dict(COMMANDS, aileron=0.0)
    per_aileron = {}
    for factor in (1.0, 1.5):
        spec = perturbed(aileron=factor)
        per_aileron[factor] = _state_with(spec, COMMANDS)["aero/moment/Roll"] - _state_with(spec, zero)["aero/moment/Roll"]
    assert per_aileron[1.5] == pytest.approx(1.5 * per_aileron[1.0], rel=1e-9)


def test_thrust_factor_scales_thrust_and_lowers_the_full_throttle_climb():
    full = dict(COMMANDS, throttle=1.0)
    nominal, weak = (_state_with(s, full)["propulsion/x8/thrust-lbs"] for s in (X8, perturbed(thrust=0.8)))
    assert weak == pytest.approx(0.8 * nominal, rel=1e-12)
    climbs = [compute_envelope(spec, points=3).pitch_max_deg for spec in (X8, perturbed(thrust=0.8))]
    assert all(w < n - 1.0 for n, w in zip(*climbs)), climbs  # degrees of climb lost at every airspeed


def test_inertia_factor_scales_the_angular_acceleration_inversely():
    qdot = [_state_with(s, COMMANDS)["accelerations/qdot-rad_sec2"] for s in (X8, perturbed(inertia=0.5))]
    assert qdot[0] != 0 and qdot[1] == pytest.approx(2.0 * qdot[0], rel=1e-6)  # the ballast solve rounds


def test_cg_aft_adds_the_lift_times_the_shift_to_the_pitch_moment():
    shift_m = 0.01
    nominal, aft = (_state_with(s, COMMANDS) for s in (X8, perturbed(cg_aft_m=shift_m)))
    lift_lbs = -nominal["forces/fbz-aero-lbs"]  # body z points down
    moment_gain = aft["moments/m-aero-lbsft"] - nominal["moments/m-aero-lbsft"]
    assert moment_gain == pytest.approx(lift_lbs * shift_m * FT_PER_M, rel=1e-6)  # nose up: the lift acts ahead


def test_heavier_aircraft_trims_at_the_nominal_alpha_at_sqrt_mass_times_the_airspeed():
    # Lift = weight: 1.2 x the weight needs 1.2 x the dynamic pressure for the same lift coefficient.
    v_mps = 17.0
    nominal = Simulation(X8, 500).trim(v_mps)
    heavy = Simulation(perturbed(mass=1.2), 500).trim(v_mps * math.sqrt(1.2))
    slow = Simulation(perturbed(mass=1.2), 500).trim(v_mps)
    assert heavy.alpha_deg == pytest.approx(nominal.alpha_deg, abs=0.05)  # thrust's share of lift differs a little
    assert slow.alpha_deg > nominal.alpha_deg + 0.5


# --------------------------------------------------------------------------- nominal = today
# sha256 of the states, actions and setpoints of the first 3 `steps` flights, pid_tuned, moderate
# wind, eval seed 0, computed with fwexp at commit 4ce6274 (before perturbations existed).
NOMINAL_DIGEST = "6cf2825b5b7e724973a46f951cf3159725c7993078c96cff856c743ebda428b2"


def _digest(aircraft) -> str:
    from fwexp import schemas
    from fwexp.controllers import build_controller
    from fwexp.eval import rollout
    from fwexp.eval.scenarios import load_set
    from fwexp.config import compose_option
    from fwexp.resources import load_option

    schemas.register()
    _, flights = load_set(load_option("scenarios", "steps"), (15.0, 25.0), None, 3)
    env = make_env({"aircraft": aircraft, "wind": "moderate"}, episode_s=max(f.duration_s for f in flights))
    controller = build_controller(compose_option("controller", "pid_tuned"), env)
    h = hashlib.sha256()
    for i, f in enumerate(flights):
        r = rollout.fly(env, controller, f, rollout.wind_seed(0, i), i)
        for a in (r.states, r.actions, r.setpoints):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_default_perturbation_flies_bit_for_bit_as_before():
    from fwexp.resources import load_option

    spec = load_option("aircraft", "x8")
    assert spec["perturb"] == Perturbation().as_dict()  # the YAML's defaults are the model's
    assert _digest(spec) == NOMINAL_DIGEST
    assert _digest({k: v for k, v in spec.items() if k != "perturb"}) == NOMINAL_DIGEST


# --------------------------------------------------------------------------- the random draw
def test_random_draw_is_reproducible_per_seed_and_within_its_spread(nominal_mass):
    env = AttitudeEnv(aircraft=perturbed(random_pct=20))
    nominal_env = AttitudeEnv()
    draws = {}
    for seed in range(6):
        env.reset(seed=seed)
        draws[seed] = env.perturbation
        for name in ("mass", "inertia", "aileron", "elevator", "thrust"):
            assert 0.8 <= getattr(env.perturbation, name) <= 1.2
        assert env.sim["inertia/mass-slugs"] == pytest.approx(
            env.perturbation.mass * nominal_mass["inertia/mass-slugs"], rel=1e-9)  # the drawn aircraft flies
        nominal_env.reset(seed=seed)  # the draw has its own stream: start and setpoint as without it
        assert env.setpoint == nominal_env.setpoint
    env.reset(seed=3)
    assert env.perturbation == draws[3]
    assert len({d.mass for d in draws.values()}) == len(draws)
    env.reset()  # no seed: a further draw of the same stream
    assert env.perturbation not in draws.values()


def test_a_draw_is_six_uniforms_in_a_fixed_order():
    # the docstring's rule: u = six U(-1, 1) draws; factor_i = value_i (1 + p u_i), p = random_pct / 100;
    # cg_aft_m = cg_aft_m + random_cg_m u_5
    base = Perturbation(mass=1.2, inertia=0.9, aileron=1.1, elevator=0.8, thrust=1.05, cg_aft_m=0.01,
                        random_pct=10.0, random_cg_m=0.02)
    u = np.random.default_rng(7).uniform(-1.0, 1.0, 6)
    drawn = base.draw(np.random.default_rng(7))
    assert drawn.random_pct == 0.0 and drawn.random_cg_m == 0.0  # a drawn aircraft is fixed
    for i, (name, value) in enumerate([("mass", 1.2), ("inertia", 0.9), ("aileron", 1.1), ("elevator", 0.8),
                                       ("thrust", 1.05)]):
        assert getattr(drawn, name) == pytest.approx(value * (1.0 + 0.1 * u[i]), rel=1e-12), name
    assert drawn.cg_aft_m == pytest.approx(0.01 + 0.02 * u[5], rel=1e-12)
    assert len(set(u)) == 6 and abs(u[5]) > 0.05  # distinct draws: a swapped or dropped index shows


def test_labels_name_the_changes_or_nominal():
    assert Perturbation().label() == "nominal"
    assert Perturbation(mass=1.2, cg_aft_m=0.01).label() == "mass 1.2, cg_aft_m 0.01"


@pytest.mark.parametrize("given, message", [
    ({"random_pct": 0.5}, "aircraft.perturb.random_pct: not supported on c172p (its JSBSim model has no property "
                          "perturb/aileron-effectiveness)"),
    ({"random_cg_m": 0.001}, "aircraft.perturb.random_cg_m: not supported on c172p (its JSBSim model has no "
                             "ballast point masses, perturb/ballast-count)"),
    ({}, None),  # no spread: the C172P loads
])
def test_a_spread_the_model_cannot_draw_is_refused_at_load(given, message):
    spec = dataclasses.replace(aircraft_spec("c172p"), perturb=Perturbation(**given))
    if message is None:
        Simulation(spec, 500)
        return
    with pytest.raises(PerturbError) as err:
        Simulation(spec, 500)
    assert str(err.value) == message


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("given,message", [
    ({"mass": 0}, "aircraft.perturb.mass must be a scale factor > 0 (got 0)"),
    ({"thrust": -1.0}, "aircraft.perturb.thrust must be a scale factor > 0"),
    ({"elevator": float("nan")}, "aircraft.perturb.elevator must be a finite number"),
    ({"inertia": "big"}, "aircraft.perturb.inertia must be a finite number"),
    ({"cg_aft_m": True}, "aircraft.perturb.cg_aft_m must be a finite number"),
    ({"random_pct": 150}, "aircraft.perturb.random_pct must lie in [0, 90]"),
    ({"random_cg_m": -0.1}, "aircraft.perturb.random_cg_m must be >= 0"),
    ({"drag": 1.1}, "aircraft.perturb.drag: unknown key"),
])
def test_bad_perturbations_name_their_key(given, message):
    with pytest.raises(PerturbError, match=None) as err:
        Perturbation.from_dict(given)
    assert str(err.value).startswith(message), str(err.value)


@pytest.mark.parametrize("overrides,message", [
    (["aircraft.perturb.mass=0"], "aircraft.perturb.mass must be a scale factor > 0"),
    (["aircraft.perturb.mass=nan"], "aircraft.perturb.mass must be finite"),
    (["aircraft.perturb.drag=1"], "aircraft.perturb.drag"),
    (["aircraft.perturb.random_pct=100"], "aircraft.perturb.random_pct must lie in [0, 90]"),
    (["aircraft=c172p", "aircraft.perturb.thrust=0.8"], "aircraft.perturb.thrust: not supported on c172p"),
    (["aircraft=c172p", "aircraft.perturb.mass=1.1"], "aircraft.perturb.mass: not supported on c172p"),
    (["aircraft=c172p", "aircraft.perturb.random_pct=10"], "aircraft.perturb.random_pct: not supported on c172p"),
    (["aircraft=c172p", "aircraft.perturb.random_cg_m=0.01"], "aircraft.perturb.random_cg_m: not supported on c172p"),
    (["perturb=heavy"], "unknown perturb 'heavy'"),
])
def test_bad_perturbation_on_the_cli_is_one_line_and_exit_2(overrides, message, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evaluate", *overrides, "eval.episodes=1", f"hydra.run.dir={out}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


# --------------------------------------------------------------------------- end to end
def test_evaluate_flies_a_perturbed_aircraft_and_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evaluate", "aircraft.perturb.mass=1.2", "perturb=elevator_0.5", "wind=moderate", "eval.episodes=2",
                 "eval.workers=1", "eval.plots=0", "eval.progress=false", f"hydra.run.dir={out}"]) == 0
    row = json.loads((out / "metrics.json").read_text())
    assert row["perturb"] == {**Perturbation().as_dict(), "mass": 1.2, "elevator": 0.5}
    assert "pid on x8 (perturbed: mass 1.2, elevator 0.5), wind moderate" in capsys.readouterr().out


def test_report_tables_and_plots_metrics_against_the_perturbation(tmp_path):
    flights = tmp_path / "one.json"
    flights.write_text(json.dumps({"scenarios": [
        {"name": "a", "duration_s": 1.5, "setpoints": [{"t_s": 0.0, "roll_deg": 10, "pitch_deg": 4}]}]}))
    runs = tmp_path / "runs"
    for name, extra in (("nominal", []), ("heavy", ["perturb=mass_1.2"]), ("light", ["aircraft.perturb.mass=0.8"]),
                        ("random", ["perturb=random_10"])):
        assert main(["evaluate", f"eval.scenario_file={flights}", "eval.workers=1", "eval.plots=0",
                     "eval.progress=false", f"hydra.run.dir={runs / name}", *extra]) == 0
    out = tmp_path / "report"
    assert main(["report", f"runs=[{runs}]", f"report.out={out}", f"hydra.run.dir={tmp_path / 'hydra'}"]) == 0
    text = (out / "report.md").read_text()
    section = text.split("## Robustness: scenarios `one`, wind `calm`", 1)[1].split("## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and "**pid**" in ln]
    assert [ln.split(" | ")[0] for ln in rows] == ["| nominal", "| random_pct 10", "| mass 0.8", "| mass 1.2"]
    assert (out / "robustness_one_calm.png").is_file() and "![robustness](robustness_one_calm.png)" in section
    assert "**pid** (mass 1.2)" in text  # the run's row in the scenario-set table says it too


def test_a_policy_file_flies_a_randomly_perturbed_aircraft_of_its_type(tmp_path):
    """The task signature names the aircraft type: a perturbed X8 is still the X8 it was trained on."""
    pytest.importorskip("stable_baselines3")
    import yaml
    from stable_baselines3 import PPO

    from fwexp.controllers.trained import TASK_ATTR, task_signature
    from fwexp.rundir import policy_content as policy_file

    env = make_env({"aircraft": "x8"})
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    sign(model, env)
    model.save(tmp_path / "model.zip")
    policy = tmp_path / "policy.yaml"
    policy.write_text(yaml.safe_dump(policy_file(task_signature(env), tmp_path / "model.zip", None)))
    out = tmp_path / "run"
    assert main(["evaluate", f"controller.file={policy}", "aircraft.perturb.random_pct=20", "eval.episodes=1",
                 "eval.workers=1", "eval.plots=0", "eval.progress=false", f"hydra.run.dir={out}"]) == 0
    assert json.loads((out / "metrics.json").read_text())["perturb"]["random_pct"] == 20.0


def test_trajectories_record_the_aircraft_each_flight_drew(tmp_path):
    out = tmp_path / "run"
    assert main(["evaluate", "aircraft.perturb.random_pct=20", "eval.episodes=3", "eval.workers=1", "eval.plots=0",
                 "eval.progress=false", f"hydra.run.dir={out}"]) == 0
    z = np.load(out / "trajectories.npz")
    names, draws = list(z["perturb_names"]), z["perturb"]
    assert names == list(Perturbation().as_dict()) and draws.shape == (3, len(names))
    masses = draws[:, names.index("mass")]
    assert len(set(masses)) == 3 and np.all((masses >= 0.8) & (masses <= 1.2))
    env = AttitudeEnv(aircraft=perturbed(random_pct=20))  # the same draw for the same eval seed and index
    from fwexp.eval.rollout import wind_seed

    env.reset(seed=wind_seed(0, 1))
    assert env.perturbation.mass == masses[1]


def test_the_envelope_cache_keys_on_the_fixed_perturbation_not_on_the_spread():
    from fwexp.sim import envelope

    key = lambda spec: envelope.cache_key(envelope._spec(spec), 1000.0, 500, 0.0)  # noqa: E731 (as envelope() keys)
    assert key(perturbed(mass=1.2)) != key(X8) != key(perturbed(thrust=0.8))
    assert key(perturbed(random_pct=20)) == key(X8)  # the envelope of the undrawn aircraft
    assert key(perturbed(mass=1.2, random_pct=20)) == key(perturbed(mass=1.2))


@pytest.mark.parametrize("option", group_options("perturb"))
def test_every_perturb_option_composes_into_one_valid_change(option):
    from fwexp import cli

    cfg = cli.compose_config("evaluate", [f"perturb={option}"])
    changes = aircraft_spec(cfg.aircraft).perturb.changes()
    assert len(changes) == (0 if option == "nominal" else 1), changes
    Simulation(aircraft_spec(cfg.aircraft), 500)  # the X8 takes it
