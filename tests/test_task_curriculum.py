"""The task-range curriculum: levels by hand, the env's narrowed draws, the level in every sub-env and in checkpoints."""
import functools

import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from fwexp.envs import AttitudeEnv
from fwexp.rl import callbacks as cb
from fwexp.rl.curriculum import TaskRange, build_curriculum
from fwexp.rl.training_env import make_training_env as _make_env

REWARD = {"mu": {"roll": 50.0, "pitch": 25.0, "airspeed": 40.0}, "lam": {"roll": 0.5, "pitch": 0.25, "airspeed": 0.25}}
ENV_CFG = {"aircraft": "x8", "wind": "calm", "reward": {}, "control_hz": 100, "episode_s": 0.5, "flatten": True}


def test_level_rises_on_passed_evaluations_only():
    task = TaskRange(start=0.3, step=0.25, success=0.8)
    for success, level in ((0.79, 0.3), (0.8, 0.55), (float("nan"), 0.55), (1.0, 0.8), (0.9, 1.0), (1.0, 1.0)):
        task.observe(success)
        assert task.level == pytest.approx(level)


@pytest.mark.parametrize("bad, message", [({"start": 0.0}, "train.task_curriculum.start must be in (0, 1]"),
                                          ({"step": -0.1}, "train.task_curriculum.step must be >= 0"),
                                          ({"success": 1.5}, "train.task_curriculum.success must be in [0, 1]"),
                                          ({"speed": 1}, "train.task_curriculum: unknown ['speed']")])
def test_bad_task_curriculum_is_named(bad, message):
    with pytest.raises(ValueError) as caught:
        build_curriculum(REWARD, 1000, bad)
    assert str(caught.value).startswith(message)


def test_the_env_draws_from_the_level_about_each_midpoint():
    env = AttitudeEnv(wind="calm", initial={"roll_deg": [-60, 60], "pitch_deg": [-10, 30]},
                      setpoint={"roll_deg": [-30, 30], "airspeed_mps": [15, 25]})
    env.set_task_level(0.25)
    assert env.task.initial_ranges["roll_deg"] == pytest.approx((-15.0, 15.0))
    assert env.task.initial_ranges["pitch_deg"] == pytest.approx((5.0, 15.0))  # about the midpoint 10
    assert env.task.setpoint_ranges["airspeed_mps"] == pytest.approx((18.75, 21.25))
    for seed in range(5):
        env.reset(seed=seed)
        assert abs(env._setpoints[0][0]) <= 7.5 and 18.75 <= env._setpoints[0][2] <= 21.25
    env.set_task_level(1.0)
    assert env.task.setpoint_ranges["roll_deg"] == (-30.0, 30.0)
    with pytest.raises(ValueError, match=r"^level must be in \(0, 1\]"):
        env.set_task_level(0.0)


def test_the_level_reaches_every_sub_env_and_is_saved():
    make = functools.partial(_make_env, ENV_CFG, False)
    venv = DummyVecEnv([make, make])
    try:
        curriculum = build_curriculum(REWARD, 128, {"start": 0.5, "step": 0.5, "success": 0.5})
        callback = cb.CurriculumCallback(curriculum)
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu",
                    policy_kwargs={"net_arch": [8]})
        model.learn(64, callback=[callback])
        assert [e.unwrapped.task.setpoint_ranges["roll_deg"] for e in venv.envs] == [pytest.approx((-15.0, 15.0))] * 2
        callback.observe({"rmse": {"roll_deg": 1.0, "pitch_deg": 1.0, "airspeed_mps": 1.0}, "success": {"all": 0.6}})
        model.learn(64, callback=[callback], reset_num_timesteps=False)
        assert [e.unwrapped.task.setpoint_ranges["roll_deg"] for e in venv.envs] == [(-30.0, 30.0)] * 2
        state = curriculum.state_dict()
        resumed = build_curriculum(REWARD, 128, {"start": 0.5, "step": 0.5, "success": 0.5})
        resumed.load_state_dict(state)
        assert resumed.params(0)["task_level"] == 1.0
    finally:
        venv.close()
