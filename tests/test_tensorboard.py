"""What a training run shows in TensorBoard: evaluations at their checkpoint's step, a readable
tracking image with its step, the alive bonus among the reward components, HParams that tell a
grid's cells apart."""
import functools
import json

import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from fwexp.rl import eval_callback
from fwexp.rl import hparams as hp
from fwexp.rl.training_env import make_training_env
from fwexp.cli import compose_config, main
from fwexp.eval import plots
from fwexp.rl import callbacks as cb
from test_figures import LABELS, flight

# a few rollouts of 512 samples, short episodes, tiny networks, one-flight evaluations (as tests/test_train.py)
SMALL = ["policy=cnn_mlp", "reward=curriculum", "wind=light", "algo.n_envs=2", "algo.ppo.n_steps=256",
         "algo.ppo.batch_size=128", "algo.ppo.n_epochs=1", "task.episode_s=3", "train.eval.episodes=1",
         "train.final_eval.episodes=1", "train.final_eval.plots=1", "train.final_eval.compare=[]",
         "train.progress=false", "policy.extractor.conv_channels=[8,8]", "policy.extractor.linear=[16,16]"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("tb") / "run"
    # rollouts start at 0, 512, 1024, 1536: one evaluation (at 1024), checkpoints at 1024 and the end
    assert main(["train", *SMALL, "train.timesteps=2048", "train.eval.every_steps=1000",
                 "train.checkpoint.every_steps=1000", "train.checkpoint.keep_last=3", f"hydra.run.dir={out}"]) == 0
    return out


@pytest.fixture(scope="module")
def events(run_dir):
    ea = EventAccumulator(str(run_dir / "tb"), size_guidance={"images": 0, "scalars": 0})
    ea.Reload()
    return ea


def test_an_evaluation_is_logged_at_the_step_of_the_checkpoint_that_holds_it(run_dir, events):
    meta = json.loads((run_dir / "checkpoints" / "step_000001024" / "meta.json").read_text())
    logged = events.Scalars("eval/success_all")
    assert [e.step for e in logged] == [meta["timesteps"]] == [1024]
    assert logged[0].value == pytest.approx(meta["evaluation"]["success_all"])
    assert [e.step for e in events.Scalars("eval/rmse_pitch_deg")] == [1024]
    assert events.Scalars("eval/rmse_pitch_deg")[0].value == pytest.approx(meta["evaluation"]["rmse_pitch_deg"])
    (cost,) = events.Scalars("time/eval_s")
    assert cost.step == 1024 and cost.value > 0
    # the rollout statistics still come once per rollout, at its end
    assert [e.step for e in events.Scalars("reward/roll")] == [512, 1024, 1536, 2048]


def test_the_tracking_image_is_large_and_logged_at_its_evaluation(events):
    (image,) = events.Images("eval/tracking")
    assert image.step == 1024 and (image.width, image.height) == (800, 800)


def test_the_tracking_image_is_titled_with_its_step_and_where_it_flew(monkeypatch):
    titles = []
    draw = plots.tracking_figure
    monkeypatch.setattr(plots, "tracking_figure", lambda series, title, **kw: titles.append((title, kw)) or draw(series, title, **kw))
    pixels = eval_callback.tracking_image(flight(), 57344, LABELS)
    assert pixels.shape == (800, 800, 3)
    # fixed margins: the layout solver would cost more than drawing, at every evaluation
    assert titles == [("ppo at 57,344 timesteps — steps_003 (#3)\nx8 (mass 1.2), wind severe, set steps", {"fixed": True})]


def hparam_values(events) -> dict:
    from tensorboard.plugins.hparams import plugin_data_pb2

    content = events.PluginTagToContent("hparams")["_hparams_/session_start_info"]
    values = plugin_data_pb2.HParamsPluginData.FromString(content).session_start_info.hparams
    return {k: v.string_value or v.number_value for k, v in values.items()}


def test_hparams_name_the_options_and_the_policy_and_reward_settings(events):
    values = hparam_values(events)
    # the five TensorBoard ticks by default, the first by name: what sets a grid's cells apart
    assert sorted(values)[:5] == ["Aircraft", "Perturb", "Policy", "Reward", "Wind"]
    assert {k: values[k] for k in ("Aircraft", "Wind", "Reward", "Policy", "Perturb")} == {
        "Aircraft": "x8", "Wind": "light", "Reward": "curriculum", "Policy": "cnn_mlp", "Perturb": "nominal"}
    assert values["policy/extractor.conv_channels"] == "[8, 8]" and values["policy/squash"] == "clip"
    assert values["reward/alive"] == 1.0 and values["reward/schedule.name"] == "exponential"
    assert values["wind/severity"] == "light"


def test_the_cells_of_a_wind_grid_differ_in_their_hparams():
    cells = {wind: hp.hparams(compose_config("train", [f"wind={wind}", "aircraft.perturb.mass=1.2"]),
                                 {"wind": wind, "reward": "shaped", "policy": "mlp"}) for wind in ("calm", "severe")}
    differ = {k for k in cells["calm"].keys() | cells["severe"].keys() if cells["calm"].get(k) != cells["severe"].get(k)}
    assert "Wind" in differ and "wind/severity" in differ
    assert cells["severe"]["Perturb"] == "mass 1.2" and cells["severe"]["policy/net_arch.pi"] == "[64, 64]"
    assert all(isinstance(v, (bool, int, float, str)) for v in cells["severe"].values())  # what HParams takes
    # outside Hydra (no recorded choices) the options are still named
    bare = hp.hparams(compose_config("train", ["wind=severe"]))
    assert (bare["Aircraft"], bare["Policy"], bare["Wind"]) == ("x8", "mlp", "turbulence")


ENV_CFG = {"aircraft": "x8", "wind": "calm", "reward": {"alive": 0.7}, "control_hz": 100, "episode_s": 0.5,
           "flatten": True}


@pytest.mark.parametrize("floor_m, alive", [(None, 0.7), (5000.0, 0.0)])
def test_the_alive_bonus_is_logged_with_the_reward_components(tmp_path, floor_m, alive):
    """0.7 on every step of a flight that flies on; nothing when every step ends the flight
    (an altitude floor above the start)."""
    env_cfg = ENV_CFG if floor_m is None else {**ENV_CFG, "altitude_floor_m": floor_m}
    venv = DummyVecEnv([functools.partial(make_training_env, env_cfg, False)] * 2)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [8]})
    model.set_logger(configure(str(tmp_path), ["tensorboard"]))
    model.learn(128, callback=[cb.RolloutStatsCallback()])
    model.logger.close()
    ea = EventAccumulator(str(tmp_path))
    ea.Reload()
    assert [e.value for e in ea.Scalars("reward/alive")] == pytest.approx([alive, alive])
    if floor_m is not None:
        assert ea.Scalars("termination/altitude_floor")[0].value == 64  # every step ended a flight
