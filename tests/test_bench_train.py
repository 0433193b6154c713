"""``python -m fwexp bench train``: real PPO on real JSBSim, shrunk to seconds; the timers; bad input."""
import json
import time

import gymnasium as gym
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from fwexp import speed as bench
from fwexp.cli import main

# 2 envs x 64 steps = 128 samples a rollout; 129 requested -> 2 rollouts; 0.5 s episodes so envs reset
SMALL = ["algo.n_envs=2", "algo.ppo.n_steps=64", "algo.ppo.batch_size=64", "algo.ppo.n_epochs=1",
         "bench.train_steps=129", "bench.repeats=2", "task.episode_s=0.5"]


def test_shrunk_train_bench_measures_both_policies_on_the_same_samples(tmp_path, monkeypatch):
    stepped = []  # (wind, n_envs, steps) of each bare-env side
    env_steps_per_s = bench.env_steps_per_s
    monkeypatch.setattr(bench, "env_steps_per_s", lambda cfg, wind, n, steps: stepped.append(
        (wind.severity, n, steps)) or env_steps_per_s(cfg, wind, n, steps))
    assert main(["bench", "train", *SMALL, "bench.steps=300", f"hydra.run.dir={tmp_path}"]) == 0  # the bare word: bench.target=train
    assert stepped == [("moderate", 2, 300)] * 4  # after each of the 2 x 2 trainings: its envs, its wind
    r = json.loads((tmp_path / "bench.json").read_text())
    assert r["target"] == "train" and r["wind"] == "moderate" and r["samples_per_run"] == 256
    assert list(r["policies"]) == ["mlp", "cnn_mlp"] and r["reference_policy"] == "mlp"
    for name, p in r["policies"].items():
        assert [m["samples"] for m in p["runs"]] == [256, 256], name
        assert 0 < p["env_share"] < 1 and 0 < p["update_share"] < 1, name
        assert p["env_share"] + p["update_share"] < 1, name  # acting and buffering take some time too
        assert p["samples_per_s"] > 0
        for m in p["runs"]:
            assert m["ratio_to_bare_env"] == pytest.approx(m["samples_per_s"] / m["bare_env_steps_per_s"])
    assert r["policies"]["mlp"]["speed_ratio"] == 1.0


class SlowPendulum(gym.Wrapper):
    """Pendulum that takes ``step_s`` of wall time per step, so the env's share is known to dominate."""

    def __init__(self, step_s: float):
        super().__init__(gym.make("Pendulum-v1"))
        self.step_s = step_s

    def step(self, action):
        time.sleep(self.step_s)
        return self.env.step(action)


def tiny_ppo(venv):
    return PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu",
               policy_kwargs={"net_arch": [8]})


@pytest.mark.parametrize("normalize", [False, True])
def test_env_share_is_the_time_inside_the_vecenv(normalize):
    env_s, other_s = {}, {}
    for step_s in (0.0, 0.03):
        venv = DummyVecEnv([lambda: SlowPendulum(step_s)])
        venv = VecNormalize(venv) if normalize else venv  # a wrapper on top: the timers sit below it
        r = bench.timed_learn(tiny_ppo(venv), 128)
        assert r["samples"] == 128 and 0 < r["update_share"] and r["env_share"] + r["update_share"] < 1
        env_s[step_s] = r["env_share"] * r["learn_s"]
        other_s[step_s] = r["learn_s"] - env_s[step_s]
    # 128 steps x 30 ms = 3.84 s of sleep (a sleep is never shorter): all of it inside the env,
    # none outside; the margins are wide because a shared machine's load moves the rest
    assert env_s[0.03] >= 128 * 0.03 and other_s[0.03] < other_s[0.0] + 2.0, (env_s, other_s)


@pytest.mark.parametrize("argv,expected", [
    (["bench", "train", "bench.train_steps=0"], "bench.train_steps must be >= 1 (got 0)"),
    (["bench", "bench.target=fly"], "bench.target: unknown 'fly' (allowed: env, train, eval)"),
    (["bench", "fly"], "bench.target: unknown 'fly' (allowed: env, train, eval)"),
    (["bench", "train", "bench.policies=[transformer]"], "bench.policies: unknown policy 'transformer'"),
    (["bench", "train", "bench.train_wind=hurricane"], "bench.train_wind: unknown wind 'hurricane'"),
    (["bench", "train", "algo.n_envs=0"], "algo.n_envs must be >= 1"),
    (["evaluate", "fly"], "evaluate: unexpected argument 'fly' (overrides are key=value)"),
])
def test_bad_train_bench_input_is_one_line(argv, expected, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "outputs").exists()
