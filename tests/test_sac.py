"""``train algo=sac`` on real JSBSim: end to end, flown in evaluate, resumed with its replay buffer,
and what it refuses; the pieces (log-std start, critics' widths, numpy actor, statistics window)."""
import json
import math
import os
import pickle
import shutil

import numpy as np
import pytest
from omegaconf import OmegaConf

from fwexp.cli import compose_config, main

# a few hundred updates of tiny networks, short episodes, one-flight evaluations, no comparison
SMALL = ["algo=sac", "algo.n_envs=2", "algo.sac.buffer_size=4096", "algo.sac.learning_starts=256",
         "algo.sac.batch_size=64", "policy.net_arch.pi=[16,16]", "policy.net_arch.vf=[16,16]", "task.episode_s=2",
         "train.eval.episodes=1", "train.final_eval.episodes=1", "train.final_eval.plots=1", "train.progress=false",
         "train.final_eval.also=[]", "train.final_eval.compare=[]"]
BUDGET = ["train.timesteps=1024", "train.eval.every_steps=512", "train.checkpoint.every_steps=512",
          "train.checkpoint.keep_last=2"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A finished tiny SAC run, launched from a folder outside the repository, as users do."""
    cwd = tmp_path_factory.mktemp("elsewhere")
    here = os.getcwd()
    os.chdir(cwd)
    try:
        assert main(["train", *SMALL, *BUDGET, "hydra.run.dir=run"]) == 0
    finally:
        os.chdir(here)
    return cwd / "run"


def replay_samples(checkpoint) -> int:
    """Transitions held by a checkpoint's replay buffer."""
    with open(checkpoint / "replay_buffer.pkl", "rb") as f:
        buffer = pickle.load(f)
    return (buffer.buffer_size if buffer.full else buffer.pos) * buffer.n_envs


@pytest.mark.slow
def test_a_shrunk_sac_train_writes_its_files_and_replay_buffers(run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["timesteps"] == 1024 and set(summary["final"]) == {"ppo"}
    assert OmegaConf.load(run_dir / "train_config.yaml").algo.name == "sac"
    for name in ("model.zip", "policy.yaml", "metrics.json", "trajectories.npz"):
        assert (run_dir / name).is_file(), name
    assert not (run_dir / "replay_buffer.pkl").exists()  # only a checkpoint resumes
    steps = sorted(p.name for p in (run_dir / "checkpoints").glob("step_*"))
    assert steps == ["step_000000512", "step_000001024"]
    assert [replay_samples(run_dir / "checkpoints" / s) for s in steps] == [512, 1024]
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(run_dir / "tb"))
    ea.Reload()
    scalars = set(ea.Tags()["scalars"])
    assert {"train/critic_loss", "train/actor_loss", "train/ent_coef", "eval/success_all",
            "curriculum/mu_roll", "final/ppo/success_all"} <= scalars, scalars


@pytest.mark.slow
def test_its_policy_yaml_flies_in_evaluate_and_the_numpy_actor_matches_sb3(run_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", f"controller.file={run_dir / 'policy.yaml'}", "eval.episodes=1", "eval.workers=1",
                 "eval.progress=false", "eval.plots=0", "hydra.run.dir=ev"]) == 0
    assert json.loads((tmp_path / "ev" / "metrics.json").read_text())["episodes"] == 1
    from fwexp.controllers.policy import PolicyController, SquashedMeanActor
    from fwexp.envs import make_env

    env = make_env({"aircraft": "x8", "wind": "moderate", "flatten": True})
    try:
        fast, sb3 = (PolicyController(run_dir / "model.zip", env, actor=a) for a in ("numpy", "sb3"))
        assert isinstance(fast.actor, SquashedMeanActor) and sb3.actor is None
        obs, _ = env.reset(seed=3)
        actions = []
        for _ in range(200):
            a, b = fast.policy_action(obs), sb3.policy_action(obs)  # the actors, before the default's residual
            assert np.max(np.abs(a - b)) < 1e-5
            actions.append(a)
            obs, *_ = env.step(env.action_space.sample())
        assert np.ptp(np.array(actions), axis=0).max() > 1e-3  # the actor depends on what it sees
    finally:
        env.close()


@pytest.mark.slow
def test_a_resume_continues_from_the_checkpoints_replay_buffer(run_dir, tmp_path, capsys):
    """Cut the run back to its first checkpoint: the resume trains to the budget, and its last
    checkpoint holds the first one's transitions and the new ones (an empty buffer would hold 512)."""
    cut = tmp_path / "cut"
    shutil.copytree(run_dir, cut, symlinks=True)
    shutil.rmtree(cut / "checkpoints" / "step_000001024")
    (cut / "checkpoints" / "best").unlink()
    for name in ("model.zip", "policy.yaml", "summary.json"):
        (cut / name).unlink()
    assert main(["train", f"resume={cut}", f"hydra.run.dir={tmp_path / 'launch'}"]) == 0
    assert "resuming" in capsys.readouterr().err
    assert json.loads((cut / "summary.json").read_text())["timesteps"] == 1024
    assert replay_samples(cut / "checkpoints" / "step_000001024") == 1024


@pytest.mark.parametrize("overrides,key", [
    (["policy=cnn_mlp"], "policy.extractor: algo=sac trains MLP policies only"),
    (["algo.sac.train_freq=0"], "algo.sac.train_freq must be an integer >= 1"),
    (["policy.squash=sde"], "policy.squash: sde is PPO's"),
    (["algo.name=td3"], "algo.name: unknown 'td3'"),
    (["algo.sac._target_=nosuch.SAC"], "algo.sac._target_: cannot import 'nosuch.SAC'"),  # any learner's, not CAPS' alone
])
def test_what_sac_refuses_is_one_line_exit_2_and_nothing_written(overrides, key, tmp_path, capsys):
    assert main(["train", "algo=sac", *overrides, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err, err
    assert not (tmp_path / "run").exists()


def test_export_refuses_a_sac_run_in_one_line(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    OmegaConf.save(compose_config("train", ["algo=sac"]), run / "train_config.yaml")
    for name in ("model.zip", "policy.yaml"):  # export refuses before it reads them
        (run / name).write_text("")
    assert main(["export", str(run), f"hydra.run.dir={tmp_path / 'ex'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "export.run:" in err and "algo=sac" in err, err
    assert not (tmp_path / "ex").exists() and not (run / "export").exists()


def test_sac_takes_the_policy_configs_widths_and_log_std_per_channel():
    import torch

    from fwexp.rl.learners import build_model
    from fwexp.rl.training_env import make_venv

    cfg = compose_config("train", [*SMALL, "algo.n_envs=1", "policy.net_arch.pi=[16]", "policy.net_arch.vf=[8]"])
    venv, _ = make_venv(cfg, seed=0)
    try:
        model = build_model(cfg, venv)
    finally:
        venv.close()
    assert type(model).__name__ == "SAC"
    assert model.actor.latent_pi[0].out_features == 16 and model.critic.qf0[0].out_features == 8
    assert isinstance(model.actor.latent_pi[1], torch.nn.Tanh)  # policy.activation
    # the mlp option's {default: -1.0, throttle: -0.5} on aileron, elevator, throttle
    assert model.actor.log_std.bias.tolist() == [-1.0, -1.0, -0.5]


@pytest.fixture
def tiny_sac():
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv

    from fwexp.envs import make_env

    venv = DummyVecEnv([lambda: make_env({"aircraft": "x8", "wind": "calm", "episode_s": 0.5, "flatten": True})])
    model = SAC("MlpPolicy", venv, buffer_size=100, policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    model.set_logger(Logger(folder=None, output_formats=[]))
    yield model
    venv.close()


def test_off_policy_rollout_statistics_wait_for_their_window(tiny_sac):
    """SAC's rollouts are a step or a few: the statistics span whole rollouts of at least
    ``min_samples``; with 1 (PPO's) each rollout is logged alone."""
    from fwexp.rl import callbacks as cb

    env = tiny_sac.get_env()
    env.reset()
    infos = [env.step(np.zeros((1, 3), np.float32))[3] for _ in range(3)]
    logged = tiny_sac.logger.name_to_value
    stats = cb.RolloutStatsCallback(min_samples=3)
    stats.init_callback(tiny_sac)
    stats.on_training_start({}, {})
    for i, info in enumerate(infos):
        stats.on_rollout_start()
        stats.update_locals({"infos": info, "dones": np.array([False])})
        stats.on_step()
        stats.on_rollout_end()
        assert ("reward/roll" in logged) == (i == 2), i
    roll = [inf[0]["reward_components"]["roll"] for inf in infos]
    assert logged["reward/roll"] == pytest.approx(sum(roll) / 3) and min(roll) < 0
    every = cb.RolloutStatsCallback()  # PPO's: one rollout
    every.init_callback(tiny_sac)
    every.on_training_start({}, {})
    every.on_rollout_start()
    every.update_locals({"infos": infos[0], "dones": np.array([False])})
    every.on_step()
    every.on_rollout_end()
    assert logged["reward/roll"] == pytest.approx(roll[0])


def test_the_guard_reads_sacs_losses(tiny_sac):
    from fwexp.rl import callbacks as cb

    guard = cb.GuardCallback(cb.StopRequest())
    guard.init_callback(tiny_sac)
    guard.on_rollout_start()  # finite: nothing happens
    tiny_sac.logger.record("train/critic_loss", math.nan)
    with pytest.raises(cb.TrainingDiverged, match=r"non-finite critic loss \(nan\)"):
        guard.on_rollout_start()
