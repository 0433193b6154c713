"""The training callbacks on real envs: μ reaches every sub-env, checkpoints, divergence."""
import functools
import json
import math
import zipfile

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from fwexp.rl.training_env import make_training_env as _make_env
from fwexp.controllers.policy import PolicyController
from fwexp.controllers.trained import TASK_ATTR, task_signature
from fwexp.envs import AttitudeEnv
from fwexp.rl import callbacks as cb
from fwexp.rl.curriculum import build_curriculum
from fwexp.rundir import Checkpoints
from signing import sign

REWARD = {"mu": {"roll": 50.0, "pitch": 25.0, "airspeed": 40.0}, "lam": {"roll": 0.5, "pitch": 0.25, "airspeed": 0.25},
          "schedule": {"name": "linear", "end_mu": {"roll": 10.0, "pitch": 5.0, "airspeed": 4.0}, "span": [0.0, 1.0]}}
# the trainer's own env factory (a 50-step time limit, Monitor; importable in SubprocVecEnv workers)
ENV_CFG = {"aircraft": "x8", "wind": "calm", "reward": {}, "control_hz": 100, "episode_s": 0.5, "flatten": True}
make = functools.partial(_make_env, ENV_CFG, False)
make_in_worker = functools.partial(_make_env, ENV_CFG, True)


def tiny_ppo(venv, n_steps=32):
    return PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=32, n_epochs=1, seed=0, device="cpu",
               policy_kwargs={"net_arch": [8]})


@pytest.mark.parametrize("vec_cls", [DummyVecEnv, SubprocVecEnv])
def test_curriculum_reaches_every_sub_env(vec_cls):
    thunk = make_in_worker if vec_cls is SubprocVecEnv else make
    venv = vec_cls([thunk, thunk])
    try:
        curriculum = build_curriculum(REWARD, total_timesteps=192)
        callback = cb.CurriculumCallback(curriculum)
        model = tiny_ppo(venv)
        model.learn(192, callback=[callback, cb.RolloutStatsCallback()])  # rollouts start at 0, 64, 128
        expected = curriculum.params(128)
        assert expected["mu"]["roll"] == pytest.approx(50.0 - 40.0 * 128 / 192)
        for params in venv.env_method("set_reward_params"):  # no argument: read the values back
            assert params["mu"] == pytest.approx(expected["mu"]) and params["lam"] == expected["lam"]
    finally:
        venv.close()


def test_rollout_stats_and_curriculum_are_logged(tmp_path):
    from stable_baselines3.common.logger import configure
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    venv = DummyVecEnv([make, make])
    model = tiny_ppo(venv)
    model.set_logger(configure(str(tmp_path), ["tensorboard"]))
    model.learn(128, callback=[cb.CurriculumCallback(build_curriculum(REWARD, 128)), cb.RolloutStatsCallback()])
    model.logger.close()
    ea = EventAccumulator(str(tmp_path))
    ea.Reload()
    tags = set(ea.Tags()["scalars"])
    assert {"curriculum/mu_roll", "curriculum/lam_airspeed", "reward/roll", "reward/smoothness",
            "tracking/abs_err_pitch_deg", "termination/time_limit", "termination/episodes"} <= tags
    ends = [e.value for e in ea.Scalars("termination/time_limit")]
    assert ends == [0, 2]  # 32 steps per env per rollout, 50-step episodes: both envs end in the second


def test_guard_stops_on_request_and_on_non_finite_parameters():
    import torch
    from stable_baselines3.common.logger import Logger

    venv = DummyVecEnv([make])
    model = tiny_ppo(venv)
    model.set_logger(Logger(folder=None, output_formats=[]))
    stop = cb.StopRequest()
    guard = cb.GuardCallback(stop)
    guard.init_callback(model)
    assert guard.on_step()
    stop.signum = 2
    assert not guard.on_step()
    guard.on_rollout_start()  # finite: nothing happens
    model.logger.record("train/loss", math.inf)
    with pytest.raises(cb.TrainingDiverged, match=r"non-finite loss \(inf\)"):
        guard.on_rollout_start()
    model.logger.record("train/loss", 0.1)
    with torch.no_grad():
        next(model.policy.parameters()).fill_(math.nan)
    with pytest.raises(cb.TrainingDiverged, match="non-finite policy parameters"):
        guard.on_rollout_start()


def test_checkpoints_are_atomic_keep_the_last_and_the_best(tmp_path):
    venv = DummyVecEnv([make])
    model = tiny_ppo(venv)
    curriculum = build_curriculum(REWARD, 1000)
    store = Checkpoints(tmp_path / "checkpoints", keep_last=2)
    (store.root / ".step_000000099.tmp123").mkdir(parents=True)  # a save that died half-way is never a checkpoint
    first = store.save(model, curriculum, 100, evaluation={"success_all": 0.5})
    store.mark_best(first)
    for steps in (200, 300, 400):
        store.save(model, curriculum, steps)
    names = [p.name for p in store.all()]
    assert names == ["step_000000100", "step_000000300", "step_000000400"]  # last 2 + the best
    assert store.best() == first.resolve() and store.best_evaluation()["success_all"] == 0.5
    assert store.newest().name == "step_000000400"
    assert json.loads((first / "meta.json").read_text())["timesteps"] == 100
    assert json.loads((first / "curriculum.json").read_text()) == curriculum.state_dict()
    assert PPO.load(str(first / "model.zip")).num_timesteps == 100


class _StubEval(cb.EvalCallback):
    """The evaluation callback's schedule, with a fixed metrics row instead of flights."""

    ROW = {"success": {"roll": 1.0, "pitch": 0.5, "airspeed": 0.0, "all": 0.25},
           "rmse": {"roll_deg": 1.5, "pitch_deg": 2.5, "airspeed_mps": 3.5}}

    def evaluate(self):
        self.last = {"timesteps": self.num_timesteps, "row": self.ROW}
        return self.ROW


class _Recorder(_StubEval):
    """The steps at which the schedule evaluates."""

    def evaluate(self):
        self.at.append(self.num_timesteps)
        return super().evaluate()


def test_a_resumed_run_evaluates_on_the_multiples_of_the_period():
    # every 100 steps, resumed at 250, rollouts of 64: they start at 250, 314, 378, 442, 506, 570.
    # Due are 300, 400, 500: evaluated at the first rollout start past each, 314, 442 and 506
    # (a period counted from the resume step, 350 and 450, would give 378 and 506).
    from types import SimpleNamespace

    ev = _Recorder(ENV_CFG, flights=["one"], every_steps=100)
    ev.at = []
    ev.model = SimpleNamespace(num_timesteps=250)
    ev.on_training_start({}, {})
    for start in range(250, 600, 64):
        ev.model.num_timesteps = ev.num_timesteps = start  # what SB3 sets at each step
        ev.on_rollout_start()
    assert ev.at == [314, 442, 506]


def test_a_checkpoint_never_carries_a_stale_evaluation(tmp_path):
    # one env, rollouts of 512: they start at 0, 512, 1024, 1536 (the learn ends at 2048);
    # evaluations every 1024 (at 1024), checkpoints every 512 (at 512, 1024, 1536)
    venv = DummyVecEnv([make])
    model = tiny_ppo(venv, n_steps=512)
    curriculum = build_curriculum(REWARD, 2048)
    store = Checkpoints(tmp_path / "checkpoints", keep_last=3)
    evaluator = _StubEval(ENV_CFG, flights=["one"], every_steps=1024)
    model.learn(2048, callback=[evaluator, cb.CheckpointCallback(store, curriculum, 512, evaluator)])
    assert [p.name for p in store.all()] == ["step_000000512", "step_000001024", "step_000001536"]
    meta = {p.name: json.loads((p / "meta.json").read_text()) for p in store.all()}
    assert meta["step_000000512"] == {"timesteps": 512, "evaluation": None}  # before the first evaluation
    assert meta["step_000001024"]["evaluation"] == {
        "success_all": 0.25, "success_roll": 1.0, "success_pitch": 0.5, "success_airspeed": 0.0,
        "rmse_roll_deg": 1.5, "rmse_pitch_deg": 2.5, "rmse_airspeed_mps": 3.5}
    assert meta["step_000001536"] == {"timesteps": 1536, "evaluation": None}  # 1024's evaluation is not 1536's
    assert store.best().name == "step_000001024" and store.best_evaluation()["success_all"] == 0.25


def test_the_best_checkpoint_is_the_most_successful_then_the_lowest_attitude_rmse():
    def ev(success, roll, pitch=1.0):
        return {"success_all": success, "rmse_roll_deg": roll, "rmse_pitch_deg": pitch}
    assert cb.rank(ev(0.5, 9.0)) > cb.rank(ev(0.25, 1.0))  # success first
    assert cb.rank(ev(1.0, 3.0)) > cb.rank(ev(1.0, 3.5))  # a residual policy's evaluations: all at 100 %
    assert cb.rank(ev(1.0, 3.0, 2.0)) < cb.rank(ev(1.0, 3.5, 1.0))  # roll plus pitch
    assert cb.rank(ev(1.0, None)) < cb.rank(ev(1.0, 50.0)) and cb.rank(ev(1.0, float("nan"))) < cb.rank(ev(1.0, 50.0))
    assert cb.rank(None) < cb.rank(ev(0.0, None))


class _StubEvalSeries(_StubEval):
    """Evaluations at 100 % whose roll RMSE goes 4, 3, 3.5: the second is the best."""

    RMSE = [4.0, 3.0, 3.5]

    def evaluate(self):
        roll = self.RMSE[min(self.num_timesteps // 512 - 1, len(self.RMSE) - 1)]
        row = {"success": {"roll": 1.0, "pitch": 1.0, "airspeed": 1.0, "all": 1.0},
               "rmse": {"roll_deg": roll, "pitch_deg": 2.0, "airspeed_mps": 1.0}}
        self.last = {"timesteps": self.num_timesteps, "row": row}
        return row


def test_among_equally_successful_evaluations_the_best_checkpoint_tracks_best(tmp_path):
    venv = DummyVecEnv([make])
    model = tiny_ppo(venv, n_steps=512)
    store = Checkpoints(tmp_path / "checkpoints", keep_last=1)
    evaluator = _StubEvalSeries(ENV_CFG, flights=["one"], every_steps=512)
    model.learn(2048, callback=[evaluator, cb.CheckpointCallback(store, build_curriculum(REWARD, 2048), 0, evaluator)])
    assert store.best().name == "step_000001024"
    assert store.best_evaluation()["rmse_roll_deg"] == 3.0


# --------------------------------------------------------------------------- the policy controller


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    env = AttitudeEnv(aircraft="x8", wind="calm", episode_s=1.0)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    sign(model, env)
    path = tmp_path_factory.mktemp("policy") / "model.zip"
    model.save(path)
    return model, path


def test_in_memory_and_zip_models_fly_alike(trained):
    model, path = trained
    env = AttitudeEnv(aircraft="x8", wind="calm", episode_s=1.0)
    obs, info = env.reset(seed=1)
    a = PolicyController(model, env).act(obs, info)
    b = PolicyController(path, env).act(obs, info)
    np.testing.assert_allclose(a, b, atol=1e-6)


@pytest.mark.parametrize("env_kwargs,message", [
    ({"history": 3}, "trained with task.history=5, this env has task.history=3"),
    ({"flatten": True}, "trained with task.flatten=false, this env has task.flatten=true"),
    ({"features": ["roll_deg", "pitch_deg"]}, "task.features="),
    ({"aircraft": "c172p"}, "trained with aircraft.name=x8, this env has aircraft.name=c172p"),
])
def test_task_mismatch_is_one_line_naming_it(trained, env_kwargs, message):
    _, path = trained
    env = AttitudeEnv(**{"aircraft": "x8", "wind": "calm", "episode_s": 1.0, **env_kwargs})
    with pytest.raises(ValueError) as err:
        PolicyController(path, env)
    assert message in str(err.value) and "model.zip" in str(err.value) and "\n" not in str(err.value)


def test_checkpoint_that_is_not_an_sb3_zip_is_named(tmp_path):
    env = AttitudeEnv(aircraft="x8", wind="calm", episode_s=1.0)
    text = tmp_path / "notes.zip"
    text.write_text("not a zip")
    with pytest.raises(ValueError, match=r"controller.checkpoint: .*notes.zip is not a zip file"):
        PolicyController(text, env)
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match=r"controller.checkpoint: .*other.zip is not a stable-baselines3 model"):
        PolicyController(other, env)
