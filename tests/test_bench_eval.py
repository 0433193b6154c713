"""``python -m fwexp bench eval``: the PID, the policy and the policy through SB3's predict fly
the same flights with the same workers, a real shrunk ``train`` run's policy."""
import json

import pytest

from fwexp.cli import main

# a rollout of 256 samples, short episodes, tiny networks, no final evaluation worth the name
TINY = ["train.timesteps=256", "algo.n_envs=1", "algo.ppo.n_steps=256", "algo.ppo.batch_size=64", "algo.ppo.n_epochs=1",
        "task.episode_s=2", "train.eval.every_steps=0", "train.final_eval.episodes=1", "train.final_eval.compare=[]",
        "train.final_eval.plots=0", "train.final_eval.workers=1", "train.progress=false",
        "policy.net_arch.pi=[16,16]", "policy.net_arch.vf=[16,16]", "algo.normalize.obs=true"]


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    run = tmp_path_factory.mktemp("train") / "run"
    assert main(["train", *TINY, f"hydra.run.dir={run}"]) == 0
    return run / "policy.yaml"


@pytest.mark.slow  # with its fixture, a train run: 40 s
def test_the_policy_flies_the_pids_flights_in_both_actors(policy_file, tmp_path):
    out = tmp_path / "bench"
    assert main(["bench", "eval", f"bench.eval.policy={policy_file}", "bench.eval.episodes=2", "bench.eval.workers=2",
                 "bench.repeats=2", f"hydra.run.dir={out}"]) == 0
    r = json.loads((out / "bench.json").read_text())
    sides = r["sides"]
    assert list(sides) == ["pid_tuned", "ppo", "ppo_sb3_predict"] and r["flights"] == 2 and r["workers"] == 2
    assert sides["pid_tuned"]["ratio_to_pid"] == 1.0 and sides["pid_tuned"]["steps"] == 2 * 1500
    for side in sides.values():
        assert len(side["runs_s"]) == 2 and side["wall_s"] > 0
    # the two actors fly the same flights to float tolerance: same lengths, same actions
    assert sides["ppo"]["steps"] == sides["ppo_sb3_predict"]["steps"] > 0
    assert r["actor_max_abs_diff"] <= 1e-5


@pytest.mark.parametrize("argv,expected", [
    (["bench", "eval"], "bench.eval.policy: a policy.yaml written by train is needed (got None)"),
    (["bench", "eval", "bench.eval.policy=/no/such/policy.yaml"], "bench.eval.policy: a policy.yaml written by train"),
])
def test_bad_eval_bench_input_is_one_line(argv, expected, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "outputs").exists()


@pytest.mark.slow  # the fixture's train run
def test_bad_eval_bench_sets_are_one_line(policy_file, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for key, value in (("scenarios", "nowhere"), ("wind", "hurricane"), ("workers", "0")):
        assert main(["bench", "eval", f"bench.eval.policy={policy_file}", f"bench.eval.{key}={value}"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"bench.eval.{key}" in err, err
