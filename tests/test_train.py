"""``python -m fwexp train`` end to end on real JSBSim, shrunk to seconds; SIGINT and resume."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fwexp.cli import main
from fwexp.resources import DATA_DIR as REPO_DIR

# a few rollouts of 512 samples, short episodes, tiny networks, one-flight evaluations
SMALL = ["policy=cnn_mlp", "reward=curriculum", "algo.n_envs=2", "algo.ppo.n_steps=256", "algo.ppo.batch_size=128", "algo.ppo.n_epochs=2",
         "task.episode_s=2", "train.eval.episodes=1", "train.final_eval.episodes=1", "train.final_eval.plots=1",
         "train.progress=false", "policy.extractor.conv_channels=[8,8]", "policy.extractor.linear=[16,16]"]
GATED = ["reward.schedule.name=gated", "reward.schedule.gate.fraction=1000", "reward.schedule.gate.factor=0.9"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("train") / "run"
    assert main(["train", *SMALL, "train.timesteps=2048", "train.eval.every_steps=1024",
                 "train.checkpoint.every_steps=1024", "train.checkpoint.keep_last=1", f"hydra.run.dir={out}"]) == 0
    return out


def test_a_shrunk_train_writes_every_file(run_dir):
    for name in ("model.zip", "policy.yaml", "metrics.json", "episodes.csv", "trajectories.npz", "summary.json",
                 "compare/pid_tuned/metrics.json", ".hydra/config.yaml"):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "plots").glob("*.png")) and list((run_dir / "tb").glob("events.out.tfevents.*"))
    steps = sorted(p.name for p in (run_dir / "checkpoints").glob("step_*"))
    assert steps[-1] == "step_000002048" and (run_dir / "checkpoints" / "best").is_symlink()
    for name in ("model.zip", "curriculum.json", "meta.json", "policy.yaml"):
        assert (run_dir / "checkpoints" / steps[-1] / name).is_file()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["timesteps"] == 2048 and set(summary["final"]) == {"ppo", "pid_tuned"}
    assert summary["final_set"] == "steps" and set(summary["final_also"]["heldout"]) == {"ppo", "pid_tuned"}
    held = json.loads((run_dir / "heldout" / "metrics.json").read_text())
    assert held["scenarios"] == "heldout" and held["controller"] == "ppo"
    assert (run_dir / "heldout" / "compare" / "pid_tuned" / "metrics.json").is_file()
    assert json.loads((run_dir / "metrics.json").read_text())["wind"] == "moderate"  # the training wind
    # train.final_eval.replays (2) of a one-flight set: that flight's replay, the policy and the PID in it
    replays = sorted((run_dir / "replays").iterdir())
    assert [p.suffix for p in replays] == [".acmi", ".html"] and replays[0].stem == replays[1].stem
    assert replays[0].stem.startswith("000_")
    from fwexp.eval import acmi

    assert [o["props"]["Pilot"] for o in acmi.read(replays[0])["objects"].values()] == ["ppo", "pid_tuned"]
    assert summary["replays"][:2] == [str(p) for p in replays]  # the summary names them, heldout's after


def test_tensorboard_holds_the_extra_tags(run_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(run_dir / "tb"), size_guidance={"images": 0, "scalars": 0})
    ea.Reload()
    scalars = set(ea.Tags()["scalars"])
    expected = {"rollout/ep_rew_mean", "train/loss", "reward/roll", "reward/pitch", "reward/airspeed",
                "reward/smoothness", "tracking/abs_err_roll_deg", "tracking/abs_err_airspeed_mps",
                "termination/time_limit", "curriculum/mu_roll", "curriculum/mu_pitch", "curriculum/mu_airspeed",
                "curriculum/lam_roll", "eval/success_all", "eval/success_roll", "eval/rmse_pitch_deg",
                "final/ppo/success_all", "final/pid_tuned/success_all"}
    assert expected <= scalars, expected - scalars
    assert "eval/tracking" in ea.Tags()["images"]
    assert "_hparams_/experiment" in ea.PluginTagToContent("hparams")
    mu = [e.value for e in ea.Scalars("curriculum/mu_roll")]
    assert mu[0] == 50.0 and mu[-1] < mu[0]  # the default schedule shrinks μ


def test_policy_yaml_flies_in_evaluate_and_a_task_mismatch_is_one_line(run_dir, tmp_path, capsys):
    policy = run_dir / "policy.yaml"
    assert main(["evaluate", f"controller.file={policy}", "eval.episodes=1", "eval.workers=1", "eval.progress=false",
                 "eval.plots=0", f"hydra.run.dir={tmp_path / 'ok'}"]) == 0
    assert json.loads((tmp_path / "ok" / "metrics.json").read_text())["episodes"] == 1
    capsys.readouterr()
    assert main(["evaluate", f"controller.file={policy}", "task.history=3", f"hydra.run.dir={tmp_path / 'bad'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "trained with task.history=5, this env has task.history=3" in err, err
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("overrides,message", [
    (["train.timesteps=0"], "train.timesteps must be >= 1"),
    (["algo.vec_env=threads"], "algo.vec_env: unknown 'threads'"),
    (["policy=cnn_mlp", "task.flatten=true"], "task.flatten: policy 'cnn_mlp' convolves"),
    (["train.eval.scenarios=nope"], "train.eval.scenarios: unknown scenarios 'nope'"),
    (["reward=curriculum", "reward.schedule.name=cosine"], "reward.schedule.name: unknown 'cosine'"),
    (["resume=/nonexistent/run"], "resume: /nonexistent/run is not a train run dir"),
])
def test_bad_train_settings_are_one_line(overrides, message, capsys, tmp_path):
    assert main(["train", *overrides, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not (tmp_path / "run").exists()


def test_mlp_option_trains_on_the_flat_observation(tmp_path):
    out = tmp_path / "mlp"
    assert main(["train", "policy=mlp", *SMALL[1:-2], "train.timesteps=512", "train.eval.every_steps=0",
                 "train.final_eval.compare=[]", f"hydra.run.dir={out}"]) == 0
    assert json.loads((out / "summary.json").read_text())["timesteps"] == 512
    assert "flatten: true" in (out / "policy.yaml").read_text()
    # evaluate takes the task it was trained with from policy.yaml: no task.flatten=true needed
    assert main(["evaluate", f"controller.file={out / 'policy.yaml'}", "scenarios=paper_steps", "eval.episodes=1",
                 "eval.plots=0", "eval.workers=1", "eval.progress=false", f"hydra.run.dir={tmp_path / 'eval'}"]) == 0


AVG_FEATURES = "task.features=[roll_err_deg,pitch_err_deg,airspeed_err_mps,action,roll_err_avg_deg,pitch_err_avg_deg," \
               "airspeed_err_avg_mps]"


def test_error_means_train_and_evaluate_flies_them_with_the_trained_time_constant(tmp_path, capsys):
    out = tmp_path / "avg"
    assert main(["train", "policy=mlp", *SMALL[1:-2], AVG_FEATURES, "task.error_avg_s=0.5", "train.timesteps=512",
                 "train.eval.every_steps=0", "train.final_eval.compare=[]", f"hydra.run.dir={out}"]) == 0
    assert "error_avg_s: 0.5" in (out / "policy.yaml").read_text()
    # policy.yaml carries the features and their time constant: evaluate needs neither
    assert main(["evaluate", f"controller.file={out / 'policy.yaml'}", "scenarios=paper_steps", "eval.episodes=1",
                 "eval.plots=0", "eval.workers=1", "eval.progress=false", f"hydra.run.dir={tmp_path / 'eval'}"]) == 0
    capsys.readouterr()
    assert main(["evaluate", f"controller.file={out / 'policy.yaml'}", "task.error_avg_s=3", "eval.episodes=1",
                 f"hydra.run.dir={tmp_path / 'bad'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "trained with task.error_avg_s=0.5, this env has task.error_avg_s=3.0" in err, err
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("key, value, step", [
    ("lowpass_s", 0.5, 2.0 * (1.0 - math.exp(-0.01 / 0.5))),  # the most a filtered throttle moves in one 10 ms step
    ("rate_per_s", 2.0, 0.02),
    ("slew_per_s", 0.5, 0.005),
])
def test_a_filter_trains_and_evaluate_flies_it_for_the_policy_alone(tmp_path, key, value, step):
    import numpy as np

    out = tmp_path / "lp"
    assert main(["train", "policy=mlp", *SMALL[1:-2], f"policy.{key}={{throttle: {value}}}", "policy.residual=null",
                 "train.timesteps=512", "train.eval.every_steps=0", "train.final_eval.compare=[pid_tuned]", f"hydra.run.dir={out}"]) == 0
    assert f"{key}:\n    throttle: {value}" in (out / "policy.yaml").read_text()
    for npz, filtered in ((out / "trajectories.npz", True), (out / "compare" / "pid_tuned" / "trajectories.npz", False)):
        d = np.load(npz)
        moves = np.abs(np.diff(d[[k for k in d.files if k.endswith("/actions")][0]][:, 2]))
        assert (moves.max() <= step + 1e-6) == filtered, npz
    assert main(["evaluate", f"controller.file={out / 'policy.yaml'}", "scenarios=paper_steps", "eval.episodes=1",
                 "eval.plots=0", "eval.workers=1", "eval.progress=false", f"hydra.run.dir={tmp_path / 'eval'}"]) == 0
    d = np.load(tmp_path / "eval" / "trajectories.npz")
    assert np.abs(np.diff(d[[k for k in d.files if k.endswith("/actions")][0]][:, 2])).max() <= step + 1e-6


@pytest.mark.parametrize("overrides, message", [
    (["policy.lowpass_s={rudder: 0.1}"], "policy.lowpass_s.rudder: not a channel"),
    (["policy.slew_per_s={throttle: 1}", "policy.rate_per_s={throttle: 2}"], "policy.rate_per_s.throttle: the channel has a slew"),
    (["policy.rate_per_s={throttle: 2}", "policy.lowpass_s={throttle: 0.1}"], "policy.rate_per_s.throttle: the channel has"),
    (["policy.rate_per_s={throttle: 2}", "task.features=[roll_err_deg,pitch_err_deg,airspeed_err_mps]"],
     "policy.rate_per_s: the policy must observe the action it filters; task.features lacks action_aileron"),
    (["policy.lowpass_s={throttle: 0.1}", "task.features=[roll_err_deg,pitch_err_deg,airspeed_err_mps]"],
     "policy.lowpass_s: the policy must observe the action it filters; task.features lacks action_aileron"),
])
def test_a_bad_low_pass_fails_in_one_line(capsys, tmp_path, overrides, message):
    assert main(["train", *overrides, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not (tmp_path / "run").exists()


def _newest_step(run: Path) -> int:
    steps = [int(p.name.split("_")[1]) for p in (run / "checkpoints").glob("step_*")]
    return max(steps, default=-1)


def test_sigint_saves_a_checkpoint_and_resume_finishes_the_budget(tmp_path, monkeypatch):
    run = tmp_path / "run"
    args = [sys.executable, "-m", "fwexp", "train", *SMALL, *GATED, "train.timesteps=3072",
            "train.eval.every_steps=1024", "train.checkpoint.every_steps=512", "train.final_eval.compare=[]",
            f"hydra.run.dir={run}"]
    env = {**os.environ, "PYTHONPATH": str(REPO_DIR)}
    proc = subprocess.Popen(args, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while _newest_step(run) < 1024 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err and "resume=" in out
    stopped = _newest_step(run)
    assert 1024 <= stopped < 3072 and stopped % 512 == 0  # a rollout boundary: samples after it were not trained on
    state = json.loads((run / "checkpoints" / f"step_{stopped:09d}" / "curriculum.json").read_text())
    assert state["mu"]["mu"]["roll"] == pytest.approx(50.0 * 0.9 ** (stopped // 1024))  # one shrink per evaluation
    assert not (run / "model.zip").exists()

    monkeypatch.chdir(tmp_path)  # the resume's own Hydra run dir lands in outputs/train/ of the cwd
    assert main(["train", f"resume={run}"]) == 0
    final = json.loads((run / "checkpoints" / "step_000003072" / "meta.json").read_text())
    assert final["timesteps"] == 3072 == json.loads((run / "summary.json").read_text())["timesteps"]
    state = json.loads((run / "checkpoints" / "step_000003072" / "curriculum.json").read_text())
    # evaluations at 1024 and 2048, as an uninterrupted run: the state was restored, not replayed or reset
    assert state["mu"]["mu"]["roll"] == pytest.approx(50.0 * 0.9 ** 2)
    from stable_baselines3 import PPO

    assert PPO.load(str(run / "model.zip")).num_timesteps == 3072


def test_same_seed_same_learning_curve():
    """Two learners built from the same config learn the same weights (DummyVecEnv, one thread)."""
    import torch

    from fwexp.cli import compose_config
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    cfg = compose_config("train", SMALL)
    torch.set_num_threads(1)
    weights = []
    for _ in range(2):
        venv, _ = make_venv(cfg, seed=cfg.seed)
        model = build_model(cfg, venv)
        model.learn(1024)
        weights.append(torch.cat([p.detach().flatten() for p in model.policy.parameters()]))
        venv.close()
    assert torch.equal(weights[0], weights[1])


def test_a_moved_run_dir_keeps_its_policy_file_working(run_dir, tmp_path):
    """policy.yaml names its model relative to itself: a run dir copied elsewhere still flies."""
    import shutil

    from fwexp.controllers import load_file

    moved = tmp_path / "moved"
    shutil.copytree(run_dir, moved, symlinks=True)
    for policy in (moved / "policy.yaml", *sorted(moved.glob("checkpoints/step_*/policy.yaml"))):
        data = load_file(policy)
        assert data["checkpoint"] == str(policy.parent / "model.zip") and Path(data["checkpoint"]).is_file()


def test_log_std_init_per_channel_starts_each_channels_exploration():
    """The default policy.log_std_init {default: -1, throttle: -0.5}: the throttle explores wider than the surfaces."""
    from fwexp.cli import compose_config
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    cfg = compose_config("train", ["algo.n_envs=1"])
    venv, _ = make_venv(cfg, 0)
    try:
        model = build_model(cfg, venv)
        assert model.policy.log_std.detach().tolist() == [-1.0, -1.0, -0.5]
        same = build_model(compose_config("train", ["algo.n_envs=1", "policy.log_std_init=-1.0"]), venv)
        assert same.policy.log_std.detach().tolist() == [-1.0, -1.0, -1.0]  # one number: SB3's own
    finally:
        venv.close()


def test_lr_end_frac_anneals_the_learning_rate_over_the_budget():
    from fwexp.cli import compose_config
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    cfg = compose_config("train", ["algo.n_envs=1", "algo.lr_end_frac=0.25"])
    venv, _ = make_venv(cfg, 0)
    try:
        model = build_model(cfg, venv)
        lr = cfg.algo.ppo.learning_rate
        assert [model.lr_schedule(p) for p in (1.0, 0.5, 0.0)] == pytest.approx([lr, 0.625 * lr, 0.25 * lr])
        constant = build_model(compose_config("train", ["algo.n_envs=1"]), venv)
        assert constant.lr_schedule(0.0) == constant.lr_schedule(1.0) == lr
    finally:
        venv.close()


def test_algo_caps_reaches_the_learner():
    from fwexp.cli import compose_config
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    cfg = compose_config("train", ["algo.n_envs=1", "algo.vec_env=dummy", "algo.caps.temporal=0.5", "algo.caps.sigma=0.1"])
    venv, _ = make_venv(cfg, 0)
    try:
        model = build_model(cfg, venv)
        assert (model.caps.temporal, model.caps.spatial, model.caps.sigma) == (0.5, 0.0, 0.1)
        assert model.caps.channels == (0, 1)  # the default: aileron and elevator, not the throttle
        cfg = compose_config("train", ["algo.n_envs=1", "algo.caps.temporal=0.5", "algo.caps.channels=[elevator,aileron]"])
        assert build_model(cfg, venv).caps.channels == (1, 0)
        cfg = compose_config("train", ["algo.n_envs=1", "algo.caps.channels=null"])
        assert build_model(cfg, venv).caps.channels is None
        assert build_model(compose_config("train", ["algo.n_envs=1", "algo.caps.temporal=0"]), venv).caps is None
        assert build_model(cfg, venv).caps.weights is None
        cfg = compose_config("train", ["algo.n_envs=1", "algo.caps.channels=null", "algo.caps.weights={throttle: 0.2}"])
        assert build_model(cfg, venv).caps.weights == (1.0, 1.0, 0.2)  # by name, 1 for the channels not named
    finally:
        venv.close()


@pytest.mark.parametrize("overrides, message", [
    (["algo.caps.spatial=-1"], "algo.caps.spatial must be a number >= 0"),
    (["algo.ppo._target_=stable_baselines3.PPO"], "algo.caps: stable_baselines3.PPO carries no CAPS term"),
    (["algo.caps.channels=[aileron,rudder]"], "algo.caps.channels: 'rudder' is not a channel of this aircraft"),
    (["algo.caps.weights={throttle: 0.2}"], "algo.caps.weights: 'throttle' is not a CAPS channel"),
    (["algo.caps.weights={elevator: -1}"], "algo.caps.weights.elevator must be a number >= 0"),
    (["algo.caps.weights=2"], "algo.caps.weights must be a mapping"),
    (["policy.squash=sde", "policy.log_std_init=-1.0"], "algo.caps: CAPS acts on a Gaussian's mean"),
    (["algo.ppo._target_=nosuch.Learner"], "algo.ppo._target_: cannot import 'nosuch.Learner'")])
def test_bad_caps_fail_in_one_line(capsys, tmp_path, overrides, message):
    assert main(["train", "algo.caps.temporal=1", *overrides, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not (tmp_path / "run").exists()


@pytest.mark.parametrize("overrides, message", [
    (["algo.ppo._target_=stable_baselines3.PPO", "algo.caps.temporal=0"],
     "reward.smoothness.charge=sample: only LeanPPO hands the env its unclipped samples"),
    (["algo=sac"], "reward.smoothness.charge=sample: only LeanPPO"),
])
def test_charging_the_sample_needs_lean_ppo_and_fails_in_one_line(capsys, tmp_path, overrides, message):
    assert main(["train", "reward.smoothness.charge=sample", *overrides, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not (tmp_path / "run").exists()


def test_charging_the_sample_builds_a_learner_that_hands_it_and_envs_that_charge_it():
    from fwexp.cli import compose_config
    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    cfg = compose_config("train", ["algo.n_envs=1", "algo.vec_env=dummy", "reward.smoothness.charge=sample"])
    venv, _ = make_venv(cfg, 0)
    try:
        assert build_model(cfg, venv).hand_samples
        assert venv.get_attr("commands")[0].charge_sample
        assert not build_model(compose_config("train", ["algo.n_envs=1", "algo.vec_env=dummy"]), venv).hand_samples
    finally:
        venv.close()


def test_a_bad_lr_end_frac_fails_in_one_line(capsys, tmp_path):
    assert main(["train", "algo.lr_end_frac=-0.5", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "algo.lr_end_frac must be in [0, 1]" in err[0] and not (tmp_path / "run").exists()


@pytest.mark.parametrize("value, message", [
    ("{default:-1.0,rudder:-0.5}", "policy.log_std_init.rudder"),
    ("{default:-1.0,throttle:-0.5}", "policy.log_std_init: one number per channel needs squash clip or tanh_mean"),
    ("[-1.0,-0.5]", "policy.log_std_init: Cannot merge DictConfig with ListConfig"),
])
def test_bad_per_channel_log_std_fails_in_one_line(value, message, capsys, tmp_path):
    extra = ["policy.squash=sde"] if "squash" in message else []
    assert main(["train", f"policy.log_std_init={value}", *extra, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not (tmp_path / "run").exists()
