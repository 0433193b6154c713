"""Gymnasium render modes of AttitudeEnv, and videos of evaluated flights (real JSBSim)."""
import json

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fwexp import cli, config
from fwexp.cli import main
from fwexp.envs import AttitudeEnv, make_env
from fwexp.envs import render as render_module
from test_evaluate import FACTORY, FLIGHTS, MAKE

KWARGS = config.env_kwargs(cli.compose_config("evaluate", []))
BANK = {"setpoints": [{"t_s": 0.0, "roll_deg": 30.0, "pitch_deg": 5.0, "airspeed_mps": 20.0}]}


@pytest.mark.parametrize("mode", [None, "rgb_array", "human"])
def test_check_env_passes_with_each_render_mode(mode, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")  # human mode opens its window on whatever backend there is
    env = make_env(KWARGS, episode_s=1.0, render_mode=mode)
    check_env(env.unwrapped)  # with None, it also makes one env per declared render mode and renders it
    env.close()


def test_metadata_declares_the_modes_and_the_control_rate():
    env = AttitudeEnv(control_hz=50, sim_hz=500, render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array", "human"]
    assert env.metadata["render_fps"] == 50
    assert AttitudeEnv.metadata["render_fps"] == 100  # the class default is left as it was


def fly(env, steps):
    obs, info = env.reset(seed=0, options=BANK)
    controller = MAKE(env)
    controller.reset()
    for _ in range(steps):
        obs, _, _, _, info = env.step(controller.act(obs, info))
    return info


def test_without_a_render_mode_nothing_is_recorded_or_drawn():
    env = AttitudeEnv()
    fly(env, 5)
    assert env._renderer is None and env.render() is None


def test_a_frame_shows_the_attitude_and_moves_with_it():
    env = AttitudeEnv(render_mode="rgb_array")
    fly(env, 1)
    level = env.render()
    assert level.shape == (render_module.FRAME_PX[1], render_module.FRAME_PX[0], 3) and level.dtype == np.uint8
    info = fly(env, 120)
    banked = env.render()
    assert info["state"]["roll_deg"] > 10.0
    # the indicator's half of the frame changed (the horizon rolled), and it shows sky and ground
    w = level.shape[1] // 2
    assert np.abs(banked[:, :w].astype(int) - level[:, :w]).sum(axis=2).astype(bool).mean() > 0.05
    sky, ground = np.array([0x4a, 0x90, 0xd9]), np.array([0x8b, 0x5a, 0x2b])
    for colour in (sky, ground):
        assert (np.abs(banked[:, :w].astype(int) - colour).sum(axis=2) < 10).mean() > 0.1
    # a right bank raises the horizon's right end: above the indicator's centre, ground shows on the right only
    ground_px = np.abs(banked.astype(int) - ground).sum(axis=2) < 10
    cx, cy = 134, 180  # the indicator's centre in the frame, px (its axes: [0.01, 0.08, 0.4, 0.84] of 640 x 360)
    assert ground_px[cy - 40:cy - 5, cx + 60:cx + 110].mean() > ground_px[cy - 40:cy - 5, cx - 110:cx - 60].mean() + 0.1
    # after a reset the strip charts start again: the frame of a fresh start equals the first one
    fly(env, 1)
    np.testing.assert_array_equal(env.render(), level)


def test_the_strip_charts_keep_the_last_seconds():
    env = AttitudeEnv(render_mode="rgb_array", control_hz=100)
    fly(env, 700)
    samples = np.array(env._renderer.samples)
    assert len(samples) == round(render_module.WINDOW_S * 100) + 1
    assert samples[-1, 0] == pytest.approx(7.0) and samples[0, 0] == pytest.approx(7.0 - render_module.WINDOW_S)


def test_evaluate_writes_a_video_of_each_controller(tmp_path, capsys):
    import imageio_ffmpeg

    flights = tmp_path / "three.json"
    flights.write_text(json.dumps(FLIGHTS))
    run = tmp_path / "run"
    argv = ["evaluate", f"eval.controller_factory={FACTORY}", "eval.label=prop", "eval.progress=false",
            f"hydra.run.dir={run}", f"eval.scenario_file={flights}", "eval.episodes=1", "eval.plots=0",
            "eval.video=1", "eval.compare=[pid]", "task.control_hz=50"]
    assert main(argv) == 0
    assert sorted(p.name for p in (run / "videos").iterdir()) == ["000_s1_pid.mp4", "000_s1_prop.mp4"]
    assert f"videos: {run / 'videos'} (000_s1_prop.mp4, 000_s1_pid.mp4)" in capsys.readouterr().out
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(run / "videos" / "000_s1_prop.mp4"))
    assert frames == 2.0 * 50 + 1  # every step and the reset, at control_hz frames per second: real time
    assert seconds == pytest.approx(2.02, abs=0.03)
    reader = imageio_ffmpeg.read_frames(str(run / "videos" / "000_s1_prop.mp4"))
    meta = next(reader)
    assert meta["size"] == render_module.FRAME_PX and meta["fps"] == 50


def test_a_video_without_moviepy_is_one_line_before_any_run_dir(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "moviepy" else real(name, *a))
    assert main(["evaluate", "eval.video=1", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    assert capsys.readouterr().err.strip() == ("fwexp: error: evaluate: eval.video: writing videos needs MoviePy "
                                               "(pip install moviepy)")
    assert not (tmp_path / "run").exists()
