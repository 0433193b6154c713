"""``tune target=ppo``: the search space and its converter, pruning, diverged and invalid
trials, a short real study, the winner's override file, and local worker processes."""
import json
import re

import optuna
import pytest
import yaml

from fwexp.cli import compose_config, main
from fwexp.overrides import expand_override_files
from fwexp.tuning import ppo
from fwexp.tuning import space as sp

SPACE = sp.load_sweep("sweeps/ppo.yaml")["params"]


def test_every_kind_samples_its_proxy_and_converts_back():
    proxies = sp.suggest_all(optuna.trial.FixedTrial({
        "algo.ppo.learning_rate": 1e-4, "log2(algo.ppo.n_steps)": 10, "log2(algo.ppo.batch_size)": 7,
        "1-algo.ppo.gamma": 0.02, "1-algo.ppo.gae_lambda": 0.1, "algo.ppo.n_epochs": 4, "algo.ppo.clip_range": 0.3,
        "algo.ppo.ent_coef": 0.001, "policy.net_arch": "medium"}), SPACE)
    values = sp.values(SPACE, proxies)
    assert values["algo.ppo.n_steps"] == 1024 and values["algo.ppo.batch_size"] == 128
    assert values["algo.ppo.gamma"] == pytest.approx(0.98) and values["algo.ppo.gae_lambda"] == pytest.approx(0.9)
    assert values["policy.net_arch"] == {"pi": [128, 128], "vf": [128, 128]}
    assert sp.proxies_of(SPACE, values) == pytest.approx(proxies)  # the inverse, for trial 0


def test_distributions_are_well_conditioned():
    study = optuna.create_study()
    trial = study.ask()
    sp.suggest_all(trial, SPACE)
    d = trial.distributions
    assert d["algo.ppo.learning_rate"].log and d["1-algo.ppo.gamma"].log and d["1-algo.ppo.gae_lambda"].log
    assert isinstance(d["log2(algo.ppo.n_steps)"], optuna.distributions.IntDistribution)
    assert d["policy.net_arch"].choices == ("small", "medium", "large")


def test_overrides_compose_to_the_same_values_bit_for_bit():
    values = {"algo.ppo.learning_rate": 0.1 + 0.2, "algo.ppo.gamma": 1 - 0.0123456789,
              "policy.net_arch": {"pi": [32], "vf": [16, 16]}, "algo.ppo.clip_range": 0.25}
    cfg = compose_config("train", sp.overrides(values))
    assert cfg.algo.ppo.learning_rate == 0.1 + 0.2 and cfg.algo.ppo.gamma == 1 - 0.0123456789
    assert list(cfg.policy.net_arch.pi) == [32] and list(cfg.policy.net_arch.vf) == [16, 16]


def test_trial_zero_is_the_default_config():
    start = ppo.start_params(sp.load_sweep("sweeps/ppo.yaml"), [])
    defaults = compose_config("train")
    values = sp.values(SPACE, start)
    assert values["algo.ppo.learning_rate"] == defaults.algo.ppo.learning_rate
    assert values["algo.ppo.n_steps"] == defaults.algo.ppo.n_steps and values["algo.ppo.gamma"] == defaults.algo.ppo.gamma
    assert values["policy.net_arch"] == {"pi": [64, 64], "vf": [64, 64]}


@pytest.mark.parametrize("spec,message", [
    ({"pow2": [9, 8]}, "two integers [low, high], low < high"),
    ({"one_minus": {"low": 0.0, "high": 0.1}}, "a log range needs low > 0"),
    ({"named": {}}, "'named' needs a non-empty mapping"),
    ({"int": [1.5, 3]}, "two integers"),
])
def test_bad_entries_name_the_key(tmp_path, spec, message):
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump({"params": {"algo.ppo.n_steps": spec}}))
    with pytest.raises(sp.SpaceError, match=f"algo.ppo.n_steps: .*{re.escape(message)}"):
        sp.load_sweep(path)


def test_cost_is_success_then_settling_time():
    row = {"success": {"all": 0.5}, "settling_time_s": {"roll": 1.0, "pitch": 3.0, "airspeed": None}}
    objective = {"settle_weight_per_s": 0.005, "settle_cap_s": 15.0}
    assert ppo.cost(row, objective) == pytest.approx((0.5 + 0.005 * 2.0, 2.0))
    none = {"success": {"all": 0.0}, "settling_time_s": {"roll": None, "pitch": None, "airspeed": None}}
    assert ppo.cost(none, objective) == pytest.approx((1.0 + 0.075, 15.0))
    better = {"success": {"all": 4 / 6}, "settling_time_s": {"roll": 15.0, "pitch": 15.0, "airspeed": 15.0}}
    assert ppo.cost(better, objective)[0] < ppo.cost({**row, "success": {"all": 3 / 6}}, objective)[0]


def objective_of(sweep_path, tmp_path):
    return ppo.Objective(sp.load_sweep(sweep_path), ["wind=calm"], tmp_path / "trials")


def fixed(sweep_path, **changes):
    params = ppo.start_params(sp.load_sweep(sweep_path), [])
    params.update(changes)
    return params


def test_a_start_outside_the_space_is_one_line(tmp_path, capsys):
    sweep = sp.load_sweep("sweeps/ppo.yaml")
    sweep["params"]["algo.ppo.n_steps"] = {"pow2": [8, 9]}  # the default 2048 = 2^11
    path = tmp_path / "narrow.yaml"
    path.write_text(yaml.safe_dump(sweep))
    assert main(["tune", "target=ppo", f"tune.space={path}", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "log2(algo.ppo.n_steps): the starting value 11 lies outside [8, 9]" in err


def test_a_batch_larger_than_the_rollout_is_pruned_untrained(tiny_ppo_sweep, tmp_path):
    study = optuna.create_study()
    study.enqueue_trial(fixed(tiny_ppo_sweep, **{"log2(algo.ppo.n_steps)": 8, "log2(algo.ppo.batch_size)": 9}))
    study.optimize(objective_of(tiny_ppo_sweep, tmp_path), n_trials=1)
    trial = study.trials[0]
    assert trial.state.name == "PRUNED" and "batch_size 512 > rollout n_steps*n_envs 256" in trial.user_attrs["note"]
    assert not (tmp_path / "trials" / "0").exists()


@pytest.mark.parametrize("warmup_steps", [0, 1024])
def test_a_poor_trial_is_pruned_at_its_first_evaluation_after_the_warmup(tiny_ppo_sweep, tmp_path, warmup_steps):
    from fwexp.tuning.study import pruner

    study = optuna.create_study(pruner=pruner("median", warmup_steps))
    dist = optuna.distributions.FloatDistribution(0.0, 1.0)
    for _ in range(3):  # finished trials that were perfect at every evaluation
        study.add_trial(optuna.trial.create_trial(params={"x": 0.5}, distributions={"x": dist}, value=0.0,
                                                  intermediate_values={256: 0.0, 512: 0.0, 1024: 0.0}))
    study.enqueue_trial(fixed(tiny_ppo_sweep))
    study.optimize(objective_of(tiny_ppo_sweep, tmp_path), n_trials=1)
    trial = study.trials[3]
    if warmup_steps == 0:
        assert trial.state.name == "PRUNED" and trial.user_attrs["note"] == "pruned"
        assert trial.user_attrs["timesteps"] == 512 < 1024  # stopped at the first evaluation
        assert list(trial.intermediate_values) == [512]
    else:  # no evaluation reached the warm-up: the trial trains to its end
        assert trial.state.name == "COMPLETE" and trial.user_attrs["timesteps"] == 1024


@pytest.mark.parametrize("n_envs, n_steps, batch_size, reason", [
    (1, 256, 256, None),   # a minibatch of the whole rollout: valid
    (4, 64, 256, None),    # rollout 64 * 4 = 256: equal again
    (1, 256, 128, None),
    (4, 64, 512, "batch_size 512 > rollout n_steps*n_envs 256"),
    (1, 256, 257, "batch_size 257 > rollout n_steps*n_envs 256"),
])
def test_a_batch_equal_to_the_rollout_is_a_valid_trial(n_envs, n_steps, batch_size, reason):
    cfg = compose_config("train", [f"algo.n_envs={n_envs}", f"algo.ppo.n_steps={n_steps}",
                                   f"algo.ppo.batch_size={batch_size}"])
    assert ppo.invalid_reason(cfg) == reason


def test_evaluations_report_at_their_period_mark():
    # rollouts of 16384 samples, evaluations every 25000: boundaries 32768, 65536, 81920
    assert [ppo.report_step(t, 25000) for t in (32768, 65536, 81920)] == [25000, 50000, 75000]


def test_a_diverged_training_counts_as_pruned(tiny_ppo_sweep, tmp_path, monkeypatch):
    from fwexp.rl.callbacks import TrainingDiverged
    from fwexp.rl.trainer import Trainer

    def diverge(self):
        raise TrainingDiverged("training diverged at 256 timesteps: non-finite loss (nan)")

    monkeypatch.setattr(Trainer, "learn", diverge)
    study = optuna.create_study()
    study.optimize(objective_of(tiny_ppo_sweep, tmp_path), n_trials=1)  # no exception: the study goes on
    assert study.trials[0].state.name == "PRUNED" and "diverged" in study.trials[0].user_attrs["note"]


@pytest.fixture(scope="module")
def short_study(tmp_path_factory):
    """Two real trials (trial 0: the defaults) into a journal study."""
    root = tmp_path_factory.mktemp("tune_ppo")
    sweep = sp.load_sweep("sweeps/ppo.yaml")
    sweep["budget"] = {"timesteps": 1024, "eval_every_steps": 512, "eval_episodes": 1}
    sweep["trial_overrides"] += ["algo.n_envs=1", "task.episode_s=2", "algo.ppo.n_epochs=1", "algo.ppo.n_steps=256",
                                 "algo.ppo.batch_size=64"]
    sweep["params"]["algo.ppo.n_steps"] = {"pow2": [8, 9]}
    sweep["params"]["algo.ppo.batch_size"] = {"pow2": [6, 7]}
    del sweep["params"]["algo.ppo.n_epochs"]
    (root / "tiny.yaml").write_text(yaml.safe_dump(sweep, sort_keys=False))
    run = root / "run"
    assert main(["tune", "target=ppo", "wind=calm", f"tune.space={root / 'tiny.yaml'}", "tune.trials=2",
                 f"hydra.run.dir={run}"]) == 0
    return run, sweep


def test_a_short_study_keeps_each_trial_and_writes_the_winner(short_study):
    run, sweep = short_study
    summary = json.loads((run / "tune.json").read_text())
    assert summary["target"] == "ppo" and summary["trials"] == 2 and summary["complete"] + summary["pruned"] == 2
    for n in (0, 1):
        assert (run / "trials" / str(n) / "model.zip").is_file() and (run / "trials" / str(n) / "tb").is_dir()
    rows = (run / "trials.csv").read_text().splitlines()
    assert rows[0].startswith("number,state,value,success,settle_s") and len(rows) == 3
    assert "| number | state |" in (run / "trials.md").read_text()
    best = yaml.safe_load((run / "best_ppo.yaml").read_text())
    assert best["trial"] == summary["best_trial"] and best["overrides"][:2] == ["aircraft=x8", "wind=calm"]
    assert not any(o.startswith("train.") for o in best["overrides"])  # the trial budget stays out


def test_any_stored_trial_is_recreated_by_the_converter(short_study):
    run, sweep = short_study
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    study = optuna.load_study(study_name="ppo", storage=JournalStorage(JournalFileBackend(str(run / "study.journal"))))
    for t in study.trials:
        stored = yaml.safe_load((run / "trials" / str(t.number) / "overrides.yaml").read_text())["overrides"]
        assert ppo.trial_overrides(["aircraft=x8", "wind=calm"], sweep, t.params) == stored


def test_the_winner_trains_from_one_override(short_study, tmp_path):
    run, _ = short_study
    best_file = run / "best_ppo.yaml"
    best = yaml.safe_load(best_file.read_text())
    cfg = compose_config("train", expand_override_files([f"overrides_file={best_file}"]))
    values = sp.values(SPACE, {**ppo.start_params(sp.load_sweep("sweeps/ppo.yaml"), []), **best["params"]})
    assert cfg.algo.ppo.n_steps == values["algo.ppo.n_steps"] and cfg.algo.ppo.gamma == values["algo.ppo.gamma"]
    out = tmp_path / "winner"
    assert main(["train", f"overrides_file={best_file}", "train.timesteps=256", "algo.n_envs=1", "algo.ppo.n_steps=256",
                 "algo.ppo.batch_size=64", "task.episode_s=2", "train.eval.every_steps=0", "train.final_eval.episodes=1",
                 "train.final_eval.compare=[]", "train.final_eval.plots=0", "train.progress=false",
                 f"hydra.run.dir={out}"]) == 0
    assert (out / "model.zip").is_file()
    recorded = yaml.safe_load((out / ".hydra" / "overrides.yaml").read_text())
    assert recorded[:len(best["overrides"])] == best["overrides"]  # the run says what the file stood for


def test_bad_override_file_is_one_line(tmp_path, capsys):
    notes = tmp_path / "notes.yaml"
    notes.write_text("my: notes\n")
    assert main(["train", f"overrides_file={notes}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "has no 'overrides' list" in err


def test_two_local_processes_share_one_journal_study(tmp_path):
    run = tmp_path / "run"
    assert main(["tune", "wind=calm", "tune.trials=4", "tune.episodes=1", "tune.workers=1", "tune.processes=2",
                 f"hydra.run.dir={run}"]) == 0
    summary = json.loads((run / "tune.json").read_text())
    assert summary["complete"] >= 4 and summary["worker_exit_codes"] == [0]
    assert summary["complete"] <= 5  # the budget is the study's, not each process's (one overshoot at most)
    assert "trials in study 'pid'" in (run / "workers" / "1" / "worker.log").read_text()  # it joined this study


@pytest.mark.parametrize("override,expected", [
    ("tune.pruner=hyperband", "tune.pruner: unknown 'hyperband' (allowed: none, median, halving)"),
    ("tune.processes=0", "tune.processes must be >= 1"),
    ("tune.pruner_warmup_steps=-1", "tune.pruner_warmup_steps must be >= 0"),
    ("tune.grace_s=10", "tune.grace_s must exceed tune.heartbeat_s"),
])
def test_bad_worker_settings_are_one_line(tmp_path, capsys, override, expected):
    assert main(["tune", "target=ppo", override, f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err


def test_sqlite_refuses_several_processes(tmp_path, capsys):
    url = f"sqlite:///{tmp_path / 'studies.db'}"
    assert main(["tune", f"tune.storage={url}", "tune.processes=2", f"hydra.run.dir={tmp_path / 'run'}"]) == 2
    assert "SQLite cannot serve several workers" in capsys.readouterr().err


def test_a_study_behind_optunas_grpc_proxy(tmp_path):
    import socket
    import threading

    from optuna.storages import JournalStorage, run_grpc_proxy_server
    from optuna.storages.journal import JournalFileBackend

    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    backend = JournalStorage(JournalFileBackend(str(tmp_path / "behind.journal")))
    threading.Thread(target=run_grpc_proxy_server, args=(backend,), kwargs={"host": "localhost", "port": port},
                     daemon=True).start()
    assert main(["tune", "wind=calm", "tune.trials=2", "tune.episodes=1", "tune.workers=1",
                 f"tune.storage=grpc://localhost:{port}", f"hydra.run.dir={tmp_path / 'run'}"]) == 0
    assert len(optuna.load_study(study_name="pid", storage=backend).trials) == 2


def test_the_hydra_launcher_folder_leaves_the_cli_alone(capsys):
    from fwexp.precheck import group_names

    assert "hydra" in group_names()  # conf/hydra/launcher/slurm.yaml
    assert main(["tune", "target=ppo", "--cfg", "job"]) == 0
    assert "target: ppo" in capsys.readouterr().out
    assert main(["tune", "hydra/launcher=nowhere"]) == 2
    assert "hydra/launcher/nowhere" in capsys.readouterr().err


def test_the_slurm_launcher_config_composes(capsys):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="pip install -e '.[slurm]'")
    assert main(["tune", "target=ppo", "hydra/launcher=slurm", "--cfg", "hydra"]) == 0
    out = capsys.readouterr().out
    assert "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher" in out
    assert "cpus_per_task: 2" in out and "tasks_per_node: 1" in out


def test_workers_as_submitit_jobs_share_one_study(tmp_path):
    """The Slurm path (docs/SWEEPS.md) with submitit's local executor: one job per seed."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="pip install -e '.[slurm]'")
    journal = tmp_path / "study.journal"
    assert main(["tune", "-m", "hydra/launcher=submitit_local", "tune.seed=0,1", f"tune.storage={journal}",
                 "tune.study_trials=3", "tune.episodes=1", "tune.workers=1", "wind=calm",
                 f"hydra.sweep.dir={tmp_path / 'sweep'}"]) == 0
    assert sorted(p.name for p in (tmp_path / "sweep").glob("worker_*")) == ["worker_0", "worker_1"]
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    study = optuna.load_study(study_name="pid", storage=JournalStorage(JournalFileBackend(str(journal))))
    assert 3 <= sum(t.state.name == "COMPLETE" for t in study.trials) <= 4  # one overshoot at most
