"""A trained (here: untrained) PPO zip evaluates in parallel workers without hanging."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
from signing import sign

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def ppo_zip(tmp_path_factory):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    import gymnasium as gym

    import fwexp  # noqa: F401 (registers the env)

    env = gym.make("fwexp/Attitude-v0", aircraft="x8")
    path = tmp_path_factory.mktemp("ppo") / "model.zip"
    sign(PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu"), env).save(path)
    return path


def test_ppo_evaluates_with_two_workers_within_a_timeout(ppo_zip, tmp_path):
    # torch is loaded in the parent by the precheck; forked workers used to hang in its OpenMP pool
    argv = [sys.executable, "-m", "fwexp", "evaluate", "controller=ppo", f"controller.checkpoint={ppo_zip}",
            "scenarios=paper_steps", "eval.episodes=2", "eval.workers=2", "eval.plots=0", "eval.progress=false",
            f"hydra.run.dir={tmp_path / 'run'}"]
    run = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-2000:]
    row = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert (row["controller"], row["episodes"]) == ("ppo", 2)
