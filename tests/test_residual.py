"""A residual policy (fwexp.controllers.residual): its spec, the action it applies over the tuned PID's,
the training wrapper, and a train whose policy at zero authority flies as the PID does."""
import json

import numpy as np
import pytest

from fwexp import cli, config
from fwexp.cli import main
from fwexp.controllers import build_controller
from fwexp.envs import AttitudeEnv
from fwexp.controllers.residual import ResidualAction, ResidualWrapper, channel_scales, residual_spec

NAMES = ("aileron", "elevator", "throttle")


def spec(scale=0.3):
    return residual_spec({"on": "pid_tuned", "scale": scale}, NAMES, lambda n: config.compose_option("controller", n))


def test_scales_by_channel_name_with_a_default():
    assert channel_scales({"default": 0.2, "throttle": 0.0}, NAMES) == {"aileron": 0.2, "elevator": 0.2, "throttle": 0.0}
    assert channel_scales(0.5, NAMES) == dict.fromkeys(NAMES, 0.5)


@pytest.mark.parametrize("value, message", [
    ({"on": "pid_tuned", "scale": {"rudder": 0.1, "default": 0.2}}, "policy.residual.scale.rudder: not a channel"),
    ({"on": "pid_tuned", "scale": {"throttle": 0.1}}, "policy.residual.scale: no value for aileron, elevator"),
    ({"on": "pid_tuned", "scale": -0.1}, r"policy.residual.scale.aileron must be a number in \[0, 2\]"),
    ({"on": "pid_tuned", "scale": "big"}, "policy.residual.scale.aileron must be a number"),
    ({"on": "pid_tuned", "gain": 1}, "policy.residual.gain: unknown key"),
    ({"scale": 0.3}, "policy.residual.on: missing"),
    ({"on": "nope"}, "policy.residual.on: unknown controller 'nope'"),
    ({"on": "ppo"}, "policy.residual.on: 'ppo' is a ppo controller"),
    (0.3, "policy.residual must be a mapping"),
])
def test_a_bad_residual_names_the_key(value, message):
    with pytest.raises(ValueError, match=message):
        residual_spec(value, NAMES, lambda n: config.compose_option("controller", n))


def test_the_action_is_the_pid_s_plus_the_scaled_clipped_correction():
    env = AttitudeEnv(episode_s=2.0)
    obs, info = env.reset(seed=3)
    pid = build_controller(config.compose_option("controller", "pid_tuned"), env)
    residual = ResidualAction(spec({"default": 0.3, "throttle": 0.0}), env)
    residual.reset()
    pid.reset()
    for k in range(50):
        u = np.array([np.sin(k), 5.0, -5.0])  # beyond the bounds: clipped first
        base = pid.act(obs, info)
        applied = residual(obs, info, u)
        expected = np.clip(base + np.array([0.3 * np.sin(k), 0.3, 0.0]), -1, 1)
        assert applied == pytest.approx(expected, abs=1e-6)
        obs, _, terminated, _, info = env.step(applied)
        assert not terminated


def test_the_wrapper_resets_the_base_with_each_flight():
    env = ResidualWrapper(AttitudeEnv(episode_s=1.0), spec(0.0))
    flights = []
    for _ in range(2):
        env.reset(seed=5)
        flights.append([env.unwrapped.action.copy() for _ in range(30) if env.step(np.ones(3)) is not None])
    assert np.array_equal(flights[0], flights[1])  # the integrators start from zero again
    assert np.abs(np.diff(np.array(flights[0])[:, 0])).max() > 0  # the PID flies, not the policy's constant 1


def test_train_corrects_the_tuned_pid_by_default_and_the_paper_s_setup_flies_alone():
    for policy in ("mlp", "cnn_mlp"):
        residual = cli.compose_config("train", [f"policy={policy}"]).policy.residual
        assert residual.on == "pid_tuned" and residual.scale == 0.5
    assert cli.compose_config("train", ["+experiment=paper"]).policy.residual is None
    assert cli.compose_config("train", ["policy.residual=null"]).policy.residual is None


SMALL = ["policy=mlp", "reward=curriculum", "algo.n_envs=2", "algo.ppo.n_steps=256", "algo.ppo.batch_size=128",
         "algo.ppo.n_epochs=2", "task.episode_s=2", "train.eval.episodes=1", "train.final_eval.episodes=2",
         "train.final_eval.plots=0", "train.progress=false", "train.timesteps=512", "train.eval.every_steps=0"]


def test_a_residual_at_zero_authority_trains_and_flies_as_the_pid(tmp_path):
    out = tmp_path / "res"
    assert main(["train", *SMALL, "policy.residual={on: pid_tuned, scale: 0}", "train.final_eval.compare=[pid_tuned]",
                 f"hydra.run.dir={out}"]) == 0
    text = (out / "policy.yaml").read_text()
    assert "residual:" in text and "tc_s: 0.2867" in text  # the base's gains travel with the policy
    policy, pid = np.load(out / "trajectories.npz"), np.load(out / "compare" / "pid_tuned" / "trajectories.npz")
    keys = [k for k in policy.files if k.endswith("/actions")]
    assert keys and all(np.array_equal(policy[k], pid[k]) for k in keys)
    assert main(["evaluate", f"controller.file={out / 'policy.yaml'}", "scenarios=paper_steps", "eval.episodes=1",
                 "eval.plots=0", "eval.workers=1", "eval.progress=false", f"hydra.run.dir={tmp_path / 'eval'}"]) == 0
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["episodes"] == 1


@pytest.mark.parametrize("overrides, message", [
    (["policy.residual={on: pid_tuned, scale: {rudder: 1}}"], "policy.residual.scale.rudder: not a channel"),
    (["policy.residual={on: pid_tuned}", "policy.lowpass_s={throttle: 0.1}"],
     "policy.residual: give a residual policy no filter (policy.lowpass_s)"),
])
def test_a_bad_residual_train_fails_in_one_line(capsys, tmp_path, overrides, message):
    assert main(["train", *overrides, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not (tmp_path / "run").exists()


# The PID's and the residual's actions over two short moderate flights, fixed bit for bit: recorded
# at 63420d7, before the PID's one-pass feed-forward and the residual's sums on Python floats, which
# must not move a float. A new tune of conf/controller's gains, JSBSim or numpy moves them too:
# then check why, and re-record with action_digest printed for each case.
DIGESTS = {("pid", False): "8ed692e5c8ed23e0", ("pid", True): "fe467f6f00e5e8d4",
           ("pid_tuned", False): "dc37d67f061d96e9", ("pid_tuned", True): "c3b2be361b43a7de"}


def action_digest(option: str, residual: bool) -> str:
    import hashlib

    from fwexp.controllers.pid import PIDController
    from fwexp.controllers.residual import plain_base
    from fwexp.envs import make_env

    env = make_env({}, wind="moderate", episode_s=3.0)
    base = config.compose_option("controller", option)
    act = (ResidualAction({"base": base, "scale": {"aileron": 0.5, "elevator": 0.3, "throttle": 1.0}}, env) if residual
           else PIDController.from_config(plain_base(base), env))
    h, rng = hashlib.sha256(), np.random.default_rng(3)
    for seed in (3, 4):
        obs, info = env.reset(seed=seed)
        act.reset()
        for _ in range(300):  # corrections beyond [-1, 1] too: the clip is part of the action
            a = act(obs, info, rng.uniform(-1.5, 1.5, 3).astype(np.float32)) if residual else act.act(obs, info)
            h.update(a.tobytes())
            obs, _, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                break
    return h.hexdigest()[:16]


@pytest.mark.parametrize("option, residual", list(DIGESTS))
def test_the_pid_s_and_the_residual_s_actions_are_fixed_bit_for_bit(option, residual):
    assert action_digest(option, residual) == DIGESTS[option, residual]
