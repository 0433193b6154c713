"""``python -m fwexp export RUN_DIR`` on real run dirs (a shrunk real ``train``), flying JSBSim.

The parity test is the command's own: 1000 observations recorded in the env, the exported
ONNX (onnxruntime) and TorchScript (torch.jit.load) actions against the SB3 policy's. The
layout test rebuilds every observation from JSBSim's properties by following only
``obs_layout.json``.
"""
import json
from collections import deque

import numpy as np
import pytest

from fwexp.commands import export
from fwexp.rl import exporting
from fwexp.cli import main


# a rollout of 256 samples, short episodes, tiny networks, a one-flight final evaluation
TINY = ["train.timesteps=256", "algo.n_envs=1", "algo.ppo.n_steps=256", "algo.ppo.batch_size=64", "algo.ppo.n_epochs=1",
        "task.episode_s=2", "train.eval.every_steps=0", "train.final_eval.episodes=1", "train.final_eval.compare=[]",
        "train.final_eval.plots=0", "train.final_eval.workers=1", "train.progress=false"]
RUNS = {  # the MLP on the flat history, with a low-pass; the CNN on (m, N) with VecNormalize folded in, the tanh mean
        # and the default's residual on the PID
    "mlp": ["policy=mlp", "policy.net_arch.pi=[16,16]", "policy.net_arch.vf=[16,16]", "policy.lowpass_s={throttle: 0.1}",
            "policy.residual=null"],
    "cnn_mlp": ["policy=cnn_mlp", "policy.squash=tanh_mean", "algo.normalize.obs=true",
                "policy.extractor.conv_channels=[8,8]", "policy.extractor.linear=[16,16]"],
}
QUICK = ["export.latency_steps=20", "export.latency_repeats=1"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    out = {}
    for name, overrides in RUNS.items():
        out[name] = root / name
        assert main(["train", *overrides, *TINY, f"hydra.run.dir={out[name]}"]) == 0
    return out


@pytest.fixture(scope="module")
def exported(runs, tmp_path_factory):
    """Each run exported by the command, both formats, 1000 parity observations (the default)."""
    reports = {}
    for name, run in runs.items():
        hydra_dir = tmp_path_factory.mktemp(f"export_{name}")
        assert main(["export", str(run), *QUICK, f"hydra.run.dir={hydra_dir}"]) == 0
        reports[name] = json.loads((run / "export" / "final" / "export.json").read_text())
        assert reports[name] == json.loads((hydra_dir / "export.json").read_text())
    return reports


@pytest.mark.parametrize("name", list(RUNS))
def test_exported_actions_match_the_sb3_policy_on_1000_flown_observations(name, runs, exported):
    report = exported[name]
    parity = report["parity"]
    assert parity["observations"] == 1000 and parity["flights"] >= 2
    assert parity["onnx_max_abs_diff"] <= 1e-5 and parity["torchscript_max_abs_diff"] <= 1e-5
    files = {p.name for p in (runs[name] / "export" / "final").iterdir()}
    assert files == {"policy.onnx", "policy.pt", "obs_layout.json", "export.json", "policy.yaml"}  # policy.yaml: evaluate flies the ONNX
    assert set(report["latency_us"]) == {"sb3", "onnx", "torchscript"}


@pytest.mark.parametrize("name", list(RUNS))
def test_the_exported_files_take_any_batch_and_stay_in_bounds(name, runs, exported):
    final = runs[name] / "export" / "final"
    shape = json.loads((final / "obs_layout.json").read_text())["model"]["input_shape"][1:]
    obs = np.random.default_rng(0).uniform(-3, 3, (7, *shape)).astype(np.float32)
    onnx_actions = exporting.load_runtime("onnx", final / "policy.onnx")(obs)
    script_actions = exporting.load_runtime("torchscript", final / "policy.pt")(obs)
    assert onnx_actions.shape == script_actions.shape == (7, 3)
    assert np.max(np.abs(onnx_actions - script_actions)) <= 1e-5
    assert np.all(np.abs(onnx_actions) <= 1.0)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torch.jit.load: TorchScript is what libtorch reads
def test_each_model_file_carries_its_layout(runs, exported):
    import onnx
    import torch as th

    final = runs["cnn_mlp"] / "export" / "final"
    layout = (final / "obs_layout.json").read_text()
    meta = {p.key: p.value for p in onnx.load(str(final / "policy.onnx")).metadata_props}
    extra = {"obs_layout.json": ""}
    th.jit.load(str(final / "policy.pt"), _extra_files=extra)
    assert meta[exporting.LAYOUT_KEY] == layout == extra["obs_layout.json"].decode()
    # the exported actor gives the action before the policy's low-pass: the layout names it for a deployment
    assert json.loads((runs["mlp"] / "export" / "final" / "obs_layout.json").read_text())["trained_with"]["lowpass_s"] == \
        {"throttle": 0.1}


def test_parity_would_catch_a_missing_normalisation(runs):
    """The check can fail: the CNN's actor without its VecNormalize statistics is far off."""
    from fwexp.controllers import PolicyController
    from fwexp.envs import make_env
    from fwexp.nets.actor import DeterministicActor
    import torch as th

    source = export.resolve_source(str(runs["cnn_mlp"]), None)
    env = make_env(source.env_kwargs())
    policy = PolicyController(source.model_dir / "model.zip", env, normalizer=source.normalizer)
    env.close()
    observations, _ = exporting.record_observations(source.env_kwargs(), [policy], 200, seed=1)
    reference = policy.policy_action  # the actor, before the residual on the PID
    for normalizer, low, high in ((policy.normalizer, 0.0, 1e-5), (None, 1e-3, np.inf)):
        actor = DeterministicActor(policy.policy, normalizer)
        with th.no_grad():
            diff = exporting.max_abs_difference(reference, lambda o: actor(th.from_numpy(o)).numpy(), observations)
        assert low <= diff <= high


def test_a_failed_parity_exits_1_and_leaves_the_run_dir_alone(runs, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(exporting, "PARITY_TOL", -1.0)  # no difference passes
    with pytest.raises(SystemExit) as stop:
        main(["export", str(runs["mlp"]), "export.format=onnx", "export.parity_obs=20", *QUICK,
              f"export.out={tmp_path / 'never'}", f"hydra.run.dir={tmp_path / 'hydra'}"])
    assert stop.value.code == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("fwexp: error: export: parity: onnx differs") and "\n" not in err
    assert not (tmp_path / "never").exists() and (tmp_path / "hydra" / "staging" / "policy.onnx").is_file()


@pytest.mark.parametrize("overrides, message", [
    ([], "export.run: missing"),
    (["{run}", "export.format=tflite"], "export.format: unknown 'tflite'"),
    (["{run}", "export.checkpoint=best"], "export.checkpoint: "),
    (["{run}", "export.checkpoint=step_9"], "export.checkpoint: no checkpoint 'step_9'"),
    (["{run}", "export.parity_obs=0"], "export.parity_obs must be >= 1"),
    (["{run}"], "export.out: "),  # the fixture's export is there already: never overwritten
    (["/no/such/run"], "export.run: /no/such/run is not a train run dir"),
])
def test_bad_export_input_is_one_line(overrides, message, runs, exported, capsys):
    args = [o.format(run=runs["mlp"]) for o in overrides]
    assert main(["export", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"fwexp: error: export: {message}") and "\n" not in err


# --------------------------------------------------------------------------- the layout


def rebuild_row(layout: dict, fdm, setpoint: dict, previous_action: np.ndarray) -> list:
    """One observation row from JSBSim's properties and the setpoint, following only the JSON."""
    measured = {}
    for f in layout["observation"]["features"]:
        src = f["source"]
        if src["kind"] == "state":
            measured[f["name"]] = fdm[src["jsbsim_property"]] * src["factor"]
    channels = [c["name"] for c in layout["action"]["channels"]]
    row = []
    for f in layout["observation"]["features"]:
        src = f["source"]
        if src["kind"] == "state":
            raw = measured[f["name"]]
        elif src["kind"] == "error":
            raw = setpoint[src["of"]] - fdm[src["jsbsim_property"]] * src["factor"]
            if "wrap_deg" in src:
                lo, hi = src["wrap_deg"]
                raw = (raw - lo) % (hi - lo) + lo
        else:
            raw = float(previous_action[channels.index(src["channel"])])
        lo, hi = f["clip"]
        row.append((min(max(raw, lo), hi) - f["center"]) * (1.0 / f["scale"]))
    return row


def as_observation(layout: dict, rows: deque) -> np.ndarray:
    matrix = np.array(rows, dtype=np.float32)  # oldest first, as row_order says
    return matrix.reshape(-1) if layout["observation"]["flatten"] else matrix


@pytest.mark.parametrize("name", list(RUNS))
def test_the_layout_rebuilds_every_observation_and_command_from_jsbsim(name, runs, exported):
    from fwexp.envs import make_env

    layout = json.loads((runs[name] / "export" / "final" / "obs_layout.json").read_text())
    env = make_env(export.resolve_source(str(runs[name]), None).env_kwargs())
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=3)
    fdm = env.unwrapped.sim.fdm  # a reset loads a fresh FGFDMExec
    rows = deque([rebuild_row(layout, fdm, info["setpoint"], env.unwrapped.action)] * layout["observation"]["history"],
                 maxlen=layout["observation"]["history"])
    np.testing.assert_allclose(as_observation(layout, rows), obs, atol=1e-6)
    for _ in range(60):
        sent = rng.uniform(-1.5, 1.5, 3)  # beyond the bounds: the clip is part of the layout
        obs, _, terminated, truncated, info = env.step(sent)
        applied = np.clip(sent, *layout["action"]["range"])
        for i, c in enumerate(layout["action"]["channels"]):
            assert fdm[c["jsbsim_property"]] == pytest.approx(c["min"] + (c["max"] - c["min"]) * (applied[i] + 1) / 2)
        rows.append(rebuild_row(layout, fdm, info["setpoint"], applied))
        np.testing.assert_allclose(as_observation(layout, rows), obs, atol=1e-6)
        if terminated or truncated:
            break
    env.close()
    assert layout["timing"]["control_hz"] == env.unwrapped.control_hz


@pytest.mark.parametrize("policy, squash", [("mlp", "clip"), ("mlp", "sde"), ("cnn_mlp", "clip"), ("cnn_mlp", "tanh_mean")])
def test_every_squash_is_exported_as_predict_flies_it(policy, squash):
    """Each ``policy.squash`` of fwexp/nets/policies.py, with weights that drive the mean past the
    bounds: SB3's clip, the tanh mean, and gSDE's tanh-squashed Gaussian (observations from the space)."""
    import torch as th

    from fwexp.cli import compose_config
    from fwexp.nets.actor import DeterministicActor
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    one_std = ["policy.log_std_init=-1.0", "algo.caps.temporal=0"] if squash == "sde" else []  # gSDE: one std, no CAPS
    cfg = compose_config("train", [f"policy={policy}", f"policy.squash={squash}", "algo.n_envs=1", *one_std])
    venv, _ = make_venv(cfg, 0)
    model = build_model(cfg, venv)
    venv.close()
    linear = [m for m in model.policy.action_net.modules() if isinstance(m, th.nn.Linear)][0]
    with th.no_grad():  # a wide mean: the squash and the clip matter
        linear.weight.mul_(1000.0)
    actor = DeterministicActor(model.policy)
    obs = np.stack([model.observation_space.sample() for _ in range(64)])
    expected, _ = model.predict(obs, deterministic=True)
    with th.no_grad():
        got = actor(th.from_numpy(obs)).numpy()
    assert np.max(np.abs(got - expected)) <= 1e-5
    assert np.mean(np.abs(expected) > 0.9) > 0.1 and np.mean(np.abs(expected) < 0.9) > 0.05  # both regimes


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torch.jit.load: TorchScript is what libtorch reads
def test_an_export_matches_sb3_far_outside_the_training_statistics(tmp_path):
    """VecNormalize clips after normalising: an observation 50 standard deviations off the training
    mean reaches the network as clip_obs = 10, in the exported files as in SB3."""
    import torch as th

    from fwexp.cli import compose_config
    from fwexp.nets.actor import DeterministicActor
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    cfg = compose_config("train", ["policy=mlp", "algo.n_envs=1", "algo.normalize.obs=true"])
    venv, normalizer = make_venv(cfg, 0)
    model = build_model(cfg, venv)
    venv.close()
    shape = model.observation_space.shape
    rng = np.random.default_rng(0)
    # statistics of a training whose features barely moved: mean in ±0.1, std 0.01
    normalizer.obs_rms.mean = rng.uniform(-0.1, 0.1, shape)
    normalizer.obs_rms.var = np.full(shape, 1e-4)
    assert normalizer.clip_obs == 10.0
    obs = rng.uniform(-1.0, 1.0, (32, *shape)).astype(np.float32)  # inside the env's bounds, far from the mean
    normalised = normalizer.normalize_obs(obs)
    assert np.mean(np.abs(normalised) == 10.0) > 0.9  # (|obs - mean| / 0.01 up to 110): almost all clipped
    expected = np.clip(model.predict(normalised, deterministic=True)[0], -1.0, 1.0)
    actor = DeterministicActor(model.policy, normalizer)
    unclipped = model.predict((obs - normalizer.obs_rms.mean) / 0.01, deterministic=True)[0]
    assert np.max(np.abs(np.clip(unclipped, -1, 1) - expected)) > 1e-3  # the clip changes these actions
    for fmt in ("onnx", "torchscript"):
        path = tmp_path / exporting.MODEL_FILES[fmt]
        exporting.WRITERS[fmt](actor, shape, path, "{}")
        got = exporting.load_runtime(fmt, path)(obs)
        assert np.max(np.abs(got - expected)) <= exporting.PARITY_TOL, fmt


def test_the_layout_carries_the_roll_error_wrap(tmp_path):
    """Roll 170 deg, setpoint -170 deg: the roll error is +20 deg (across ±180), column 20 / 60, and
    the layout alone rebuilds it, wrap included."""
    from fwexp.envs import AttitudeEnv

    (tmp_path / "policy.yaml").write_text("trained_with: {}\n")
    env = AttitudeEnv(aircraft="x8", wind="calm", episode_s=1.0)
    layout = exporting.observation_layout(env, export.Source(tmp_path, tmp_path, "final"), None)
    column = {f["name"]: f for f in layout["observation"]["features"]}["roll_err_deg"]
    assert column["source"]["wrap_deg"] == [-180.0, 180.0] and column["index"] == 8
    obs, info = env.reset(seed=0, options={"initial": {"roll_deg": 170.0},
                                           "setpoints": [{"t_s": 0.0, "roll_deg": -170.0}]})
    fdm = env.sim.fdm
    row = rebuild_row(layout, fdm, info["setpoint"], env.action)
    assert row[8] == pytest.approx(20.0 / 60.0, abs=1e-6) and obs[-1][8] == pytest.approx(20.0 / 60.0, abs=1e-6)
    np.testing.assert_allclose(row, obs[-1], atol=1e-6)
    for _ in range(20):  # rolling right, on towards ±180: every row still rebuilt
        obs, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0]))
        np.testing.assert_allclose(rebuild_row(layout, fdm, info["setpoint"], env.action), obs[-1], atol=1e-6)
    env.close()


def test_a_run_dir_whose_model_does_not_load_is_one_line_before_any_run_dir(runs, tmp_path, capsys):
    import shutil

    run = tmp_path / "broken"
    shutil.copytree(runs["mlp"] / ".hydra", run / ".hydra")
    shutil.copy(runs["mlp"] / "policy.yaml", run / "policy.yaml")
    (run / "model.zip").write_text("not a zip")
    assert main(["export", str(run), f"hydra.run.dir={tmp_path / 'hydra'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fwexp: error: export: export.run: ") and "is not a zip file" in err and "\n" not in err
    assert not (tmp_path / "hydra").exists() and not (run / "export").exists()


def test_a_checkpoint_exports_beside_the_final_model(runs, tmp_path):
    run = runs["mlp"]
    step = sorted((run / "checkpoints").glob("step_*"))[-1].name
    assert main(["export", str(run), f"export.checkpoint={step}", "export.format=torchscript", "export.parity_obs=50",
                 *QUICK, f"hydra.run.dir={tmp_path / 'hydra'}"]) == 0
    out = run / "export" / step
    assert {p.name for p in out.iterdir()} == {"policy.pt", "obs_layout.json", "export.json"}
    layout = json.loads((out / "obs_layout.json").read_text())
    assert layout["model"]["checkpoint"] == step and layout["model"]["source"].endswith(f"{step}/model.zip")


@pytest.mark.parametrize("name", list(RUNS))
def test_evaluate_flies_the_export_as_it_flies_the_run(name, runs, exported, tmp_path):
    """``controller.file`` at an export's ``export.json`` flies policy.onnx in ONNX Runtime, with the
    run's filters (the mlp's low-pass) and VecNormalize folded in (the cnn's): the same metrics."""
    metrics = {}
    for label, file in (("run", runs[name] / "policy.yaml"), ("export", runs[name] / "export" / "final" / "export.json")):
        out = tmp_path / label
        assert main(["evaluate", f"controller.file={file}", "scenarios=steps", "eval.episodes=4", "eval.plots=0",
                     "eval.workers=1", "eval.progress=false", f"hydra.run.dir={out}"]) == 0
        metrics[label] = json.loads((out / "metrics.json").read_text())
    run, onnx = metrics["run"], metrics["export"]
    assert run["success"] == onnx["success"] and run["success_strict"] == onnx["success_strict"]
    for key, value in run["rmse"].items():
        assert abs(onnx["rmse"][key] - value) <= 1e-6, key
    assert abs(onnx["control_variation"] - run["control_variation"]) <= 1e-6


def test_a_crafted_zip_exports_and_its_pickle_never_runs(runs, tmp_path):
    """A run dir whose model.zip carries a pickle in its data (the policy's class, as SB3 stores it):
    export rebuilds the network from the signature and never decodes it."""
    import base64
    import pickle
    import shutil
    import zipfile

    marker = tmp_path / "ran"

    class Plant:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    run = tmp_path / "crafted"
    shutil.copytree(runs["mlp"], run, ignore=shutil.ignore_patterns("export"))
    with zipfile.ZipFile(runs["mlp"] / "model.zip") as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    data = json.loads(entries["data"])
    data["policy_class"] = {":type:": "<class 'type'>", ":serialized:": base64.b64encode(pickle.dumps(Plant())).decode()}
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(run / "model.zip", "w") as z:
        for filename, content in entries.items():
            z.writestr(filename, content)
    assert main(["export", str(run), "export.format=onnx", "export.parity_obs=50", *QUICK,
                 f"hydra.run.dir={tmp_path / 'hydra'}"]) == 0
    assert (run / "export" / "final" / "policy.onnx").is_file() and not marker.exists()


def test_every_feature_of_the_catalogue_has_a_unit_and_its_own_source():
    """The layout names what each feature is: a mean, an integral or the envelope position is not
    a previous action (before the integrals, the means fell through to one)."""
    from fwexp.envs.observation import AVG_KEYS, ENVELOPE_KEY, INT_KEYS, feature_catalogue
    from fwexp.sim.aircraft import aircraft_spec

    for name in feature_catalogue(aircraft_spec("x8"), error_avg_s=2.0):
        source, unit = exporting._feature_source(name), exporting._unit(name)
        assert unit, name
        expected = ("error_mean" if name in AVG_KEYS else "error_integral" if name in INT_KEYS
                    else "setpoint_in_envelope" if name == ENVELOPE_KEY
                    else "previous_action" if name.startswith("action_") else ("state", "error"))
        assert source["kind"] in (expected if isinstance(expected, tuple) else (expected,)), (name, source)
    assert exporting._unit("airspeed_err_int_m") == "m" and exporting._unit("roll_err_int_degs") == "deg s"
