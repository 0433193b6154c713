"""A policy file from someone else runs none of its code (issue 36): a crafted zip, weights file or
VecNormalize file is flown or refused in one line naming the file, and the planted code never runs.

Each crafted file carries a pickle whose load creates a marker file, the harmless stand-in for
any code; SB3's own loader, reached only with ``trust_pickle``, is shown running it, so the files
are live and the tests can fail.
"""
import base64
import io
import json
import pickle
import zipfile

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3 import PPO

from fwexp.cli import main
from fwexp.controllers import build_controller
from fwexp.controllers.policy import PolicyController
from fwexp.controllers.trained import TASK_ATTR, task_signature
from fwexp.envs import AttitudeEnv
from fwexp.rundir import policy_content
from signing import sign


class Plant:
    """Unpickled, it creates ``path``: what a crafted file's author could run instead."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.fixture(scope="module")
def env():
    e = AttitudeEnv(aircraft="x8", wind="calm", episode_s=1.0)
    yield e
    e.close()


@pytest.fixture(scope="module")
def signed_zip(env, tmp_path_factory):
    model = sign(PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu"), env)
    path = tmp_path_factory.mktemp("signed") / "model.zip"
    model.save(path)
    return path


def rewrite(source, target, data=None, weights=None):
    """A copy of the zip ``source`` with its ``data`` (a dict) and/or ``policy.pth`` (bytes) replaced."""
    with zipfile.ZipFile(source) as z, zipfile.ZipFile(target, "w") as out:
        for item in z.infolist():
            content = z.read(item.filename)
            if item.filename == "data" and data is not None:
                content = json.dumps(data).encode()
            if item.filename == "policy.pth" and weights is not None:
                content = weights
            out.writestr(item, content)
    return target


def zip_data(path) -> dict:
    with zipfile.ZipFile(path) as z:
        return json.loads(z.read("data"))


def serialized(obj) -> dict:
    """An entry of SB3's data as SB3 writes a value JSON cannot hold: cloudpickle, base64."""
    return {":type:": "<class 'type'>", ":serialized:": base64.b64encode(pickle.dumps(obj)).decode()}


def assert_refused(crafted, env, reason: str) -> None:
    """Flying ``crafted`` is a one-line ValueError naming the file and ``reason``."""
    with pytest.raises(ValueError) as err:
        PolicyController(crafted, env)
    message = str(err.value)
    assert crafted.name in message and reason in message and "\n" not in message


def first_action(policy, env):
    obs, info = env.reset(seed=3)
    return policy.act(obs, info)


def test_a_pickle_in_the_zip_data_never_runs_and_the_policy_flies(signed_zip, env, tmp_path):
    marker = tmp_path / "ran"
    data = zip_data(signed_zip)
    data["policy_class"] = serialized(Plant(marker))  # the class SB3's loader would unpickle and call
    crafted = rewrite(signed_zip, tmp_path / "crafted.zip", data=data)
    for actor in ("numpy", "sb3"):
        got = first_action(PolicyController(crafted, env, actor=actor), env)
        assert np.allclose(got, first_action(PolicyController(signed_zip, env, actor=actor), env), atol=1e-6)
    assert not marker.exists()
    with pytest.raises(Exception):  # SB3's loader, trusted: it runs the plant (then fails on what it made)
        PolicyController(rewrite(signed_zip, tmp_path / "unsigned.zip", data={**data, TASK_ATTR: task_signature(env)}),
                         env, trust_pickle=True)
    assert marker.exists()


def test_a_pickled_signature_is_refused_in_one_line_and_never_runs(signed_zip, env, tmp_path):
    marker = tmp_path / "ran"
    data = zip_data(signed_zip)
    data[TASK_ATTR] = serialized(Plant(marker))
    crafted = rewrite(signed_zip, tmp_path / "crafted.zip", data=data)
    assert_refused(crafted, env, "++controller.trust_pickle=true")
    assert not marker.exists()


def test_a_pickle_in_the_weights_is_refused_in_one_line_and_never_runs(signed_zip, env, tmp_path):
    marker = tmp_path / "ran"
    with zipfile.ZipFile(signed_zip) as z:
        state = torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)
    buffer = io.BytesIO()
    torch.save({**state, "plant": Plant(marker)}, buffer)  # torch.save pickles what is not a tensor
    crafted = rewrite(signed_zip, tmp_path / "crafted.zip", weights=buffer.getvalue())
    assert_refused(crafted, env, "policy.pth holds more than tensors")
    assert not marker.exists()


def test_a_pickled_vecnormalize_is_refused_and_never_runs_unless_trusted(signed_zip, env, tmp_path):
    marker = tmp_path / "ran"
    stats = tmp_path / "vecnormalize.pkl"
    stats.write_bytes(pickle.dumps(Plant(marker)))
    policy = tmp_path / "policy.yaml"
    policy.write_text(yaml.safe_dump({**policy_content(task_signature(env), signed_zip, stats)}))
    policy.write_text(policy.read_text().replace("checkpoint: model.zip", f"checkpoint: {signed_zip}"))
    with pytest.raises(ValueError) as err:
        build_controller({"type": "pid", "file": str(policy)}, env)
    message = str(err.value)
    assert "vecnormalize.pkl is a pickle" in message and "trust_pickle" in message and "\n" not in message
    assert not marker.exists()
    with pytest.raises(ValueError):  # trusted: SB3's format is unpickled, and the plant runs
        build_controller({"type": "pid", "file": str(policy), "trust_pickle": True}, env)
    assert marker.exists()


def test_a_run_trained_before_the_signature_is_refused_then_flies_when_trusted(env, tmp_path):
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    setattr(model, TASK_ATTR, task_signature(env))  # what train wrote before the architecture
    model.save(tmp_path / "model.zip")
    policy = tmp_path / "policy.yaml"
    policy.write_text(yaml.safe_dump(policy_content(task_signature(env), tmp_path / "model.zip", None)))
    out = tmp_path / "refused"
    assert main(["evaluate", f"controller.file={policy}", "eval.episodes=1", "eval.workers=1", "eval.plots=0",
                 "eval.progress=false", f"hydra.run.dir={out}"]) == 2
    assert not out.exists()
    out = tmp_path / "trusted"
    assert main(["evaluate", f"controller.file={policy}", "++controller.trust_pickle=true", "eval.episodes=1",
                 "eval.workers=1", "eval.plots=0", "eval.progress=false", f"hydra.run.dir={out}"]) == 0
    assert json.loads((out / "metrics.json").read_text())["episodes"] == 1


def test_evaluate_flies_a_crafted_zip_and_the_plant_never_runs(signed_zip, env, tmp_path):
    marker = tmp_path / "ran"
    data = zip_data(signed_zip)
    for key in ("policy_class", "observation_space", "action_space", "lr_schedule", "clip_range"):
        data[key] = serialized(Plant(marker))
    crafted = rewrite(signed_zip, tmp_path / "model.zip", data=data)
    policy = tmp_path / "policy.yaml"
    policy.write_text(yaml.safe_dump(policy_content(task_signature(env), crafted, None)))
    out = tmp_path / "run"
    assert main(["evaluate", f"controller.file={policy}", "eval.episodes=2", "eval.workers=2", "eval.plots=0",
                 "eval.progress=false", f"hydra.run.dir={out}"]) == 0
    assert json.loads((out / "metrics.json").read_text())["episodes"] == 2 and not marker.exists()
