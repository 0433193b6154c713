"""``python -m fwexp train``: PPO learns an attitude controller, with the μ curriculum.

The run dir holds ``tb/`` (TensorBoard), ``checkpoints/``, ``model.zip`` (the final policy),
``policy.yaml`` (a controller file: ``evaluate controller.file=RUN/policy.yaml``) and the
final evaluation on ``train.final_eval.scenarios`` in the training wind, beside the tuned PID
(``metrics.json``, ``episodes.csv``, ``trajectories.npz``, ``plots/``, ``compare/<pid>/``).

Ctrl-C or SIGTERM saves a checkpoint and exits; ``train resume=RUN_DIR`` continues from the
newest checkpoint with that run's config. docs/TRAINING.md says what resumes exactly.
"""
from __future__ import annotations

import functools
import json
import signal
import sys
import time
from pathlib import Path
from typing import Mapping

from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.envs.channels import CHANNELS
from fwexp.resources import group_file, load_option

VEC_ENVS = ("dummy", "subproc")
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + signal, the shell's convention


class TrainError(ValueError):
    """A bad train setting or resume directory; one line naming the key."""


# --------------------------------------------------------------------------- checks


def check(cfg: DictConfig) -> None:
    """Run by the CLI before Hydra starts: every train.* / algo.* / policy.* value must make sense."""
    from fwexp.rl.curriculum import build_curriculum
    from fwexp.rl.policies import channel_log_std, policy_spec

    t, a = cfg.train, cfg.algo
    _at_least("train.timesteps", t.timesteps, 1)
    _at_least("algo.n_envs", a.n_envs, 1)
    _at_least("algo.torch_threads", a.torch_threads, 1)
    _at_least("train.eval.every_steps", t.eval.every_steps, 0)
    _at_least("train.checkpoint.every_steps", t.checkpoint.every_steps, 0)
    _at_least("train.checkpoint.keep_last", t.checkpoint.keep_last, 1)
    for key in ("train.eval.episodes", "train.final_eval.episodes"):
        value = OmegaConf.select(cfg, key)
        if value is not None:
            _at_least(key, value, 1)
    if a.vec_env not in VEC_ENVS:
        raise TrainError(f"algo.vec_env: unknown '{a.vec_env}' (allowed: {', '.join(VEC_ENVS)})")
    if cfg.policy.extractor is not None and cfg.task.flatten:
        raise TrainError(f"task.flatten: policy '{cfg.policy.name}' convolves the (history, features) "
                         f"observation; it needs task.flatten=false")
    for key, name in (("train.eval.scenarios", t.eval.scenarios), ("train.final_eval.scenarios", t.final_eval.scenarios)):
        _group_file(key, "scenarios", name)
    for name in t.final_eval.also:
        _group_file("train.final_eval.also", "scenarios", name)
    for name in t.final_eval.compare:
        _group_file("train.final_eval.compare", "controller", name)
    try:
        policy_cfg = OmegaConf.to_container(cfg.policy, resolve=True)
        channel_log_std(policy_cfg["log_std_init"], channel_names(cfg))
        policy_spec(policy_cfg)
        build_curriculum(OmegaConf.to_container(cfg.reward, resolve=True), int(t.timesteps),
                         OmegaConf.to_container(t.task_curriculum, resolve=True))
    except (KeyError, TypeError) as exc:
        raise TrainError(f"policy/reward: {exc}") from None
    if cfg.resume:
        _resume_dir(cfg.resume)


def _at_least(key: str, value, low: int) -> None:
    if value is None or int(value) < low:
        raise TrainError(f"{key} must be >= {low} (got {value})")


def _group_file(key: str, group: str, name: str) -> Path:
    try:
        return group_file(group, name)
    except ValueError as exc:
        raise TrainError(f"{key}: {exc}") from None


def run_config_file(run_dir: Path) -> Path | None:
    """The config a train run trained with: its ``train_config.yaml`` (runs of older fwexp
    versions: their first launch's ``.hydra/config.yaml``), or None for no train run dir."""
    for path in (Path(run_dir) / CONFIG_NAME, Path(run_dir) / ".hydra" / "config.yaml"):
        if path.is_file():
            return path
    return None


def _resume_dir(path) -> Path:
    from fwexp.rl.callbacks import Checkpoints

    run_dir = Path(path).expanduser()
    if run_config_file(run_dir) is None:
        raise TrainError(f"resume: {run_dir} is not a train run dir (no {CONFIG_NAME})")
    if not (run_dir / "checkpoints").is_dir() or Checkpoints(run_dir / "checkpoints").newest() is None:
        raise TrainError(f"resume: {run_dir} has no checkpoint to resume from (checkpoints/step_*)")
    return run_dir


# --------------------------------------------------------------------------- building


def env_config(cfg) -> dict:
    """The env's keyword arguments as plain data (picklable into SubprocVecEnv workers)."""
    return config.env_kwargs(cfg)


def _make_env(env_cfg: Mapping, in_worker: bool):
    """One training env; in a worker process Ctrl-C is the parent's to handle."""
    from stable_baselines3.common.monitor import Monitor

    from fwexp.envs import make_env

    if in_worker:  # the terminal sends SIGINT to the whole process group
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    return Monitor(make_env(env_cfg))


def make_venv(cfg, seed: int):
    """``algo.n_envs`` training envs in a DummyVecEnv or SubprocVecEnv, seeded from ``seed``,
    wrapped in VecNormalize when ``algo.normalize`` asks for it; returns (venv, normalizer)."""
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

    from fwexp.rl.vecenv import InfoSharingDummyVecEnv

    subproc = cfg.algo.vec_env == "subproc"
    thunk = functools.partial(_make_env, env_config(cfg), subproc)
    venv = (SubprocVecEnv if subproc else InfoSharingDummyVecEnv)([thunk] * int(cfg.algo.n_envs))
    venv.seed(int(seed))
    norm = cfg.algo.normalize
    if not (norm.obs or norm.reward):
        return venv, None
    normalizer = VecNormalize(venv, norm_obs=bool(norm.obs), norm_reward=bool(norm.reward),
                              gamma=float(cfg.algo.ppo.get("gamma", 0.99)))
    return normalizer, normalizer


def build_model(cfg, venv):
    """A fresh PPO from ``algo.ppo`` (instantiated by Hydra) and ``policy``."""
    from hydra.utils import instantiate

    from fwexp.rl.policies import policy_spec, set_channel_log_std

    policy_cfg = OmegaConf.to_container(cfg.policy, resolve=True)
    policy_cls, policy_kwargs, extra = policy_spec(policy_cfg)
    make = instantiate(cfg.algo.ppo, _partial_=True)
    model = make(policy=policy_cls, env=venv, policy_kwargs=policy_kwargs, seed=int(cfg.seed), device="cpu",
                 verbose=0, **extra)
    set_channel_log_std(model, policy_cfg, channel_names(cfg))
    return model


def channel_names(cfg) -> list[str]:
    """The aircraft's action channels, in the action's order."""
    return [c.name for c in cfg.aircraft.channels]


def rollout_size(cfg) -> int:
    return int(cfg.algo.ppo.n_steps) * int(cfg.algo.n_envs)


def budget(cfg) -> int:
    """``train.timesteps`` rounded up to whole rollouts: PPO stops only between rollouts."""
    size = rollout_size(cfg)
    return -(-int(cfg.train.timesteps) // size) * size


def policy_file(signature: Mapping, model_path: Path, normalizer_path: Path | None) -> dict:
    """The content of a ``policy.yaml`` written beside the model: a ``conf/controller/ppo.yaml`` with
    what it was trained on. Its paths are relative to its own folder, so a run dir can be moved."""
    return {"type": "ppo", "checkpoint": Path(model_path).name, "deterministic": True,
            "vecnormalize": Path(normalizer_path).name if normalizer_path else None,
            "trained_with": dict(signature)}


def controller_config(name: str) -> dict:
    """A ``conf/controller`` option composed by Hydra (its defaults list applied)."""
    from fwexp.evaluate import compose_option

    return compose_option("controller", name)


def group_choices(run_dir: Path) -> dict:
    """The option of each config group the run was composed with (its .hydra/hydra.yaml), else {}."""
    hydra_file = run_dir / ".hydra" / "hydra.yaml"
    if hydra_file.is_file():
        return dict(OmegaConf.load(hydra_file).hydra.runtime.choices)
    return {}


def wind_label(run_dir: Path) -> str:
    """The wind option the run was composed with, else 'wind'."""
    return str(group_choices(run_dir).get("wind", "wind"))


# --------------------------------------------------------------------------- the run


class Run:
    """One training run in ``run_dir``: builds envs, model, callbacks; learns; evaluates.

    :param cfg: the composed train config (for a resume: the run's own).
    :param run_dir: where everything is written.
    :param resume: continue from the newest checkpoint in ``run_dir/checkpoints``.
    :param listeners: also called with each periodic evaluation's metrics row (the tuner's pruning).
    """

    def __init__(self, cfg: DictConfig, run_dir: Path, resume: bool = False, listeners=()):
        self.cfg, self.run_dir, self.resume = cfg, Path(run_dir), resume
        self.listeners = list(listeners)
        self.total = budget(cfg)
        self.tb_dir = self.run_dir / "tb"

    def learn(self) -> dict:
        import torch
        from stable_baselines3.common.logger import configure

        from fwexp.controllers.policy import TASK_ATTR
        from fwexp.rl.callbacks import Checkpoints, StopRequest, TrainingDiverged
        from fwexp.rl.curriculum import build_curriculum

        cfg = self.cfg
        torch.set_num_threads(int(cfg.algo.torch_threads))
        self.checkpoints = Checkpoints(self.run_dir / "checkpoints", cfg.train.checkpoint.keep_last)
        self.curriculum = build_curriculum(OmegaConf.to_container(cfg.reward, resolve=True), self.total,
                                           OmegaConf.to_container(cfg.train.task_curriculum, resolve=True))
        start = self.checkpoints.newest() if self.resume else None
        seed = int(cfg.seed) + (int(json.loads((start / "meta.json").read_text())["timesteps"]) if start else 0)
        venv, self.normalizer = make_venv(cfg, seed)
        try:
            self.model = self._load(start, venv) if start else build_model(cfg, venv)
            setattr(self.model, TASK_ATTR, self._signature(venv))
            self.model.set_logger(configure(str(self.tb_dir), ["tensorboard"]))
            self.stop = StopRequest()
            callbacks = self._callbacks()
            started_s, start_steps = time.perf_counter(), self.model.num_timesteps
            with self.stop:
                try:
                    self.model.learn(self.total - self.model.num_timesteps, callback=callbacks,
                                     reset_num_timesteps=False, progress_bar=False)
                except TrainingDiverged as exc:  # nothing was saved with the bad weights
                    raise TrainingDiverged(f"{exc}; the last good checkpoint is {self.checkpoints.newest()}") from None
            self.elapsed_s = time.perf_counter() - started_s
            self.samples_per_s = (self.model.num_timesteps - start_steps) / max(self.elapsed_s, 1e-9)
            return self._finish_learning()
        finally:
            venv.close()

    def _signature(self, venv) -> dict:
        """The task settings of the training envs (a local env when they live in workers)."""
        from fwexp.controllers.policy import task_signature
        from fwexp.envs import make_env

        base = venv.unwrapped
        if hasattr(base, "envs"):
            return task_signature(base.envs[0])
        env = make_env(OmegaConf.create(env_config(self.cfg)))
        try:
            return task_signature(env)
        finally:
            env.close()

    def _load(self, checkpoint: Path, venv):
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecNormalize

        if self.normalizer is not None:
            stats = VecNormalize.load(str(checkpoint / "vecnormalize.pkl"), self.normalizer.venv)
            self.normalizer.obs_rms, self.normalizer.ret_rms = stats.obs_rms, stats.ret_rms
        model = PPO.load(str(checkpoint / "model.zip"), env=venv, device="cpu")
        model.set_random_seed(int(self.cfg.seed) + model.num_timesteps)  # a resume replays the same way
        self.curriculum.load_state_dict(json.loads((checkpoint / "curriculum.json").read_text()))
        print(f"resuming {self.run_dir} from {checkpoint.name} ({model.num_timesteps} of {self.total} timesteps)",
              file=sys.stderr)
        return model

    def _callbacks(self):
        from stable_baselines3.common.callbacks import CallbackList

        from fwexp.controllers.policy import TASK_ATTR
        from fwexp.rl import callbacks as cb

        cfg = self.cfg
        name, flights = scenario_set(cfg, cfg.train.eval.scenarios, cfg.train.eval.episodes)
        curriculum_cb = cb.CurriculumCallback(self.curriculum)
        self.evaluator = cb.EvalCallback(env_config(cfg), flights, cfg.train.eval.every_steps,
                                         seed=cfg.train.eval.seed, listeners=[curriculum_cb.observe, *self.listeners],
                                         normalizer=self.normalizer, labels=self._labels(name))
        signature = getattr(self.model, TASK_ATTR)
        self.checkpointer = cb.CheckpointCallback(
            self.checkpoints, self.curriculum, cfg.train.checkpoint.every_steps, self.evaluator, self.normalizer,
            policy_file=functools.partial(policy_file, signature))
        items = [cb.GuardCallback(self.stop), self.evaluator, curriculum_cb, self.checkpointer, cb.RolloutStatsCallback()]
        if cfg.train.progress:
            items.append(cb.ProgressCallback(self.total))
        return CallbackList(items)

    def _labels(self, scenarios: str) -> dict:
        """What a metrics row and a tracking figure name: aircraft, wind, scenario set, perturbation."""
        from fwexp.eval import outputs

        return outputs.row_labels(self.cfg.aircraft.name, wind_label(self.run_dir), scenarios, env_config(self.cfg))

    def _finish_learning(self) -> dict:
        """After ``learn`` returned: an interrupt checkpoint, or the final model and policy.yaml."""
        import yaml

        from fwexp.controllers.policy import TASK_ATTR

        model = self.model
        if self.stop.signum is not None:
            path = self.checkpointer.save(self.checkpointer.boundary)  # the samples after it were never trained on
            return {"interrupted": signal.Signals(self.stop.signum).name, "checkpoint": str(path),
                    "timesteps": self.checkpointer.boundary}
        path = self.checkpointer.save(model.num_timesteps, self.checkpointer.evaluation_now())
        tmp = self.run_dir / "model.tmp.zip"
        model.save(tmp)
        tmp.replace(self.run_dir / "model.zip")  # atomic
        normalizer_path = None
        if self.normalizer is not None:
            normalizer_path = self.run_dir / "vecnormalize.pkl"
            self.normalizer.save(str(normalizer_path))
        content = policy_file(getattr(model, TASK_ATTR), self.run_dir / "model.zip", normalizer_path)
        (self.run_dir / "policy.yaml").write_text(
            f"# Written by python -m fwexp train; fly it with\n"
            f"#   python -m fwexp evaluate controller.file={self.run_dir / 'policy.yaml'}\n"
            + yaml.safe_dump(content, sort_keys=False))
        return {"interrupted": None, "checkpoint": str(path), "timesteps": model.num_timesteps}

    def final_evaluation(self) -> list[dict]:
        """The policy and ``train.final_eval.compare`` on the final scenario set, in the training
        wind, through the evaluate harness: metrics.json etc. in the run dir, compare/<name>/;
        then on each ``train.final_eval.also`` set the same way, in ``<set>/``. Returns the first
        set's rows; ``self.also_rows`` holds the others' by set name."""
        fe = self.cfg.train.final_eval
        name, flights = scenario_set(self.cfg, fe.scenarios, fe.episodes)
        rows = self._fly_set(name, flights, self.run_dir)
        self.also_rows = {}
        for scenarios in fe.also:
            also_name, also_flights = scenario_set(self.cfg, scenarios, fe.episodes)
            self.also_rows[also_name] = self._fly_set(also_name, also_flights, self.run_dir / also_name)
        return rows

    def _fly_set(self, name: str, flights: list, out_dir: Path) -> list[dict]:
        """The policy, then each compared controller, on one scenario set: outputs in ``out_dir``."""
        from fwexp.controllers import build_controller
        from fwexp.eval import outputs, plots, rollout

        fe = self.cfg.train.final_eval
        fliers = [("ppo", {"type": "ppo", "file": str(self.run_dir / "policy.yaml")})]
        fliers += [(c, controller_config(c)) for c in fe.compare]
        labels = self._labels(name)
        flown, rows = [], []
        for i, (label, controller_cfg) in enumerate(fliers):
            start_s = time.perf_counter()
            results = rollout.fly_many(env_config(self.cfg), functools.partial(build_controller, controller_cfg),
                                       flights, workers=int(fe.workers), seed=int(fe.seed),
                                       progress=bool(self.cfg.train.progress), label=label)
            env = env_config(self.cfg)
            outputs.label_feasibility(results, env["aircraft"], env["altitude_m"], env["sim_hz"])
            row = outputs.metrics_row(results, controller=label, **labels)
            outputs.write_outputs(results, row, out_dir if i == 0 else out_dir / "compare" / label)
            print(outputs.summary_table(row, time.perf_counter() - start_s))
            flown.append((label, results))
            rows.append(row)
        plots.tracking_plots(flown, out_dir / "plots", count=int(fe.plots), labels=labels)
        return rows

    def log_hparams(self, rows: list[dict]) -> None:
        """The run's hyperparameters in TensorBoard's HParams tab, with the final metrics."""
        from stable_baselines3.common.logger import HParam

        metrics = {}
        for prefix, set_rows in (("final", rows), *((f"final/{n}", r) for n, r in self.also_rows.items())):
            for row in set_rows:
                for c in (*CHANNELS, "all"):
                    metrics[f"{prefix}/{row['controller']}/success_{c}"] = row["success"][c]
        for key, value in metrics.items():
            self.model.logger.record(key, value)
        self.model.logger.record("hparams", HParam(hparams(self.cfg, group_choices(self.run_dir)), metrics),
                                 exclude=("stdout", "log", "json", "csv"))
        self.model.logger.dump(self.model.num_timesteps)
        self.model.logger.close()


def scenario_set(cfg, scenarios: str, episodes) -> tuple[str, list]:
    """(name, scenarios) of a ``conf/scenarios`` option, cut to the first ``episodes``."""
    from fwexp.eval.scenarios import load_set

    return load_set(load_option("scenarios", scenarios), cfg.aircraft.airspeed_mps, episodes=episodes)


# The options named in HParams, by the key they get there. TensorBoard ticks the first five keys by
# name (case-sensitive) for display: these capitalised ones come before every other, lowercase, key.
HPARAM_GROUPS = {"aircraft": "Aircraft", "wind": "Wind", "reward": "Reward", "policy": "Policy", "task": "task",
                 "algo": "algo"}


def hparams(cfg, choices: Mapping | None = None) -> dict:
    """Flat scalar hyperparameters, enough to tell a grid's cells apart: the option of each of
    :data:`HPARAM_GROUPS` (from ``choices``, the run's group choices) and the aircraft's
    perturbation (``Perturb``), shown by default; every ``policy.*``, ``reward.*`` and ``wind.*``
    value, ``algo.ppo.*``, budget, seed."""
    from fwexp.sim.perturb import Perturbation

    plain = OmegaConf.to_container(cfg, resolve=True)
    choices = dict(choices or {})
    known = {"aircraft": plain["aircraft"]["name"], "policy": plain["policy"]["name"],  # when run outside Hydra
             "wind": str((plain["wind"] or {}).get("_target_", "calm")).rsplit(".", 1)[-1].lower()}
    out = {key: choices.get(group, known.get(group, "unknown")) for group, key in HPARAM_GROUPS.items()}
    out["Perturb"] = Perturbation.from_dict(plain["aircraft"].get("perturb")).label()  # the aircraft's, one column
    for section in ("policy", "reward", "wind"):
        out.update(_flat(plain[section], f"{section}/"))
    out.update({f"ppo/{k}": v for k, v in plain["algo"]["ppo"].items() if not k.startswith("_")})
    out.update({"algo/n_envs": plain["algo"]["n_envs"], "algo/vec_env": plain["algo"]["vec_env"],
                "train/timesteps": plain["train"]["timesteps"], "seed": plain["seed"]})
    for c in CHANNELS:  # the μ a run ends with, whatever its schedule
        end = ((plain["reward"].get("schedule") or {}).get("end_mu") or {}).get(c)
        out[f"reward/end_mu_{c}"] = plain["reward"]["mu"][c] if end is None else end
    return {k: "none" if v is None else v if isinstance(v, (bool, int, float, str)) else str(v) for k, v in out.items()}


def _flat(node: Mapping | None, prefix: str) -> dict:
    """``{prefix + dotted key: leaf}`` of a plain tree; lists are leaves, Hydra's ``_target_`` is left out."""
    out = {}
    for key, value in (node or {}).items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        elif not str(key).startswith("_"):
            out[f"{prefix}{key}"] = value
    return out


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """Train into ``out_dir`` (or continue ``cfg.resume``); returns the summary (also summary.json)."""
    check(cfg)
    resume = bool(cfg.resume)
    run_dir = _resume_dir(cfg.resume) if resume else Path(out_dir)
    if resume:
        cfg = OmegaConf.load(run_config_file(run_dir))
        cfg.resume = None
    else:
        state = cell_state(cfg, run_dir)
        if state == "finished":  # a grid run again: this cell is done
            print(f"train: {run_dir} finished before; kept as it is", file=sys.stderr)
            return json.loads((run_dir / "summary.json").read_text())
        resume = state == "partial"
        if not resume:
            OmegaConf.save(cfg, run_dir / CONFIG_NAME)
            _keep_launch_record(run_dir)
    run_ = Run(cfg, run_dir, resume=resume)
    learned = run_.learn()
    summary = {"run_dir": str(run_dir), "tensorboard": f"tensorboard --logdir {run_dir / 'tb'}",
               "samples_per_s": round(run_.samples_per_s, 1), "train_s": round(run_.elapsed_s, 1),
               "budget_timesteps": run_.total, **learned,
               "curriculum": run_.curriculum.params(run_.model.num_timesteps)}
    if learned["interrupted"] is None:
        rows = run_.final_evaluation()
        run_.log_hparams(rows)
        summary["policy"] = str(run_dir / "policy.yaml")
        summary["final"], summary["final_set"] = _final_rows(rows), rows[0]["scenarios"]
        summary["final_also"] = {name: _final_rows(also) for name, also in run_.also_rows.items()}
        best = run_.checkpoints.best()
        summary["best_checkpoint"] = str(best) if best else None
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    print(summary_text(summary))
    if summary["interrupted"]:  # the shell's convention: 128 + the signal
        summary["exit_code"] = EXIT_CODES.get(signal.Signals[summary["interrupted"]], 1)
    return summary


def _final_rows(rows: list[dict]) -> dict:
    """What the summary keeps of a set's metrics rows: success and control variation per controller."""
    return {r["controller"]: {"success": r["success"], "control_variation": r["control_variation"]} for r in rows}


CONFIG_NAME = "train_config.yaml"  # the run's config as trained (Hydra rewrites .hydra/ on every launch)
LAUNCH_RECORD = ".hydra_first"  # a copy of the first launch's .hydra/, put back if a later launch is refused


def cell_state(cfg: DictConfig, run_dir: Path) -> str:
    """``fresh``, ``partial`` (checkpoints, no final summary: resume it) or ``finished``, for a run
    dir that may hold an earlier launch of the same cell (a grid run again); a run of another
    config there is refused, never overwritten."""
    from fwexp.rl.callbacks import Checkpoints

    saved = run_dir / CONFIG_NAME
    if not saved.is_file():
        if _older_run(run_dir):
            raise TrainError(f"{run_dir} holds a run with no {CONFIG_NAME} to compare with; not touching it")
        return "fresh"
    differs = _first_difference(_comparable(OmegaConf.load(saved)), _comparable(cfg))
    if differs:
        _keep_launch_record(run_dir, restore=True)  # Hydra has already written this launch's .hydra/ there
        raise TrainError(f"{run_dir} holds a run of another config ({differs} differs); "
                         f"give this one another hydra.sweep.dir or hydra.run.dir")
    summary = run_dir / "summary.json"
    if summary.is_file() and json.loads(summary.read_text()).get("interrupted") is None:
        return "finished"
    has_checkpoint = (run_dir / "checkpoints").is_dir() and Checkpoints(run_dir / "checkpoints").newest()
    return "partial" if has_checkpoint else "fresh"


def _older_run(run_dir: Path) -> bool:
    """A run dir holding a training of an older fwexp: results, but no train_config.yaml."""
    return not (run_dir / CONFIG_NAME).is_file() and ((run_dir / "summary.json").is_file()
                                                      or (run_dir / "checkpoints").is_dir())


def _keep_launch_record(run_dir: Path, restore: bool = False) -> None:
    """Copy the run's .hydra/ (its overrides name its grid cell) aside, or put the copy back."""
    import shutil

    hydra_dir, kept = run_dir / ".hydra", run_dir / LAUNCH_RECORD
    if restore:
        if kept.is_dir():
            shutil.copytree(kept, hydra_dir, dirs_exist_ok=True)
    elif hydra_dir.is_dir():
        shutil.copytree(hydra_dir, kept, dirs_exist_ok=True)


def _comparable(cfg) -> dict:
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("resume", None)
    from fwexp.eval.cells import DISPLAY_KEYS  # settings that change no result: a re-run may differ in them

    for key in DISPLAY_KEYS:
        node = plain
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.get(part, {})
        node.pop(leaf, None)
    return plain


def _first_difference(a, b, prefix: str = "") -> str | None:
    """The first dotted key whose value differs between two plain trees, else None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b), key=str):
            found = _first_difference(a.get(key), b.get(key), f"{prefix}{key}.")
            if found:
                return found
        return None
    return None if a == b else prefix.rstrip(".")


def check_overrides(overrides: list[str]) -> None:
    """A resume reuses the run's own config: any other override would be silently dropped. A
    run dir named by ``hydra.run.dir`` that holds a run of an older fwexp (no train_config.yaml
    to compare with) is refused here, before Hydra rewrites its ``.hydra/``."""
    for o in overrides:
        if o.startswith("hydra.run.dir="):
            run_dir = Path(o.split("=", 1)[1]).expanduser()
            if _older_run(run_dir):
                raise TrainError(f"hydra.run.dir: {run_dir} holds a run with no {CONFIG_NAME} to compare "
                                 f"with; not touching it (resume it with resume={run_dir})")
    if any(o.startswith("resume=") for o in overrides):
        extra = [o for o in overrides if not o.startswith(("resume=", "hydra."))]
        if extra:
            raise TrainError(f"resume: the run's own config is reused; drop the other overrides {extra}")


def summary_text(summary: Mapping) -> str:
    """The lines printed at the end of a run."""
    lines = []
    if summary["interrupted"]:
        lines.append(f"{summary['interrupted']}: stopped at {summary['timesteps']} of {summary['budget_timesteps']} "
                     f"timesteps; checkpoint {summary['checkpoint']}")
        lines.append(f"continue with: python -m fwexp train resume={summary['run_dir']}")
    else:
        lines.append(f"trained {summary['timesteps']} timesteps ({summary['samples_per_s']:.0f} samples/s) "
                     f"into {summary['run_dir']}")
        sets = {summary.get("final_set", "final"): summary["final"], **summary.get("final_also", {})}
        for name, final in sets.items():
            lines.append(f"  on {name}:")
            for label, r in final.items():
                s, cv = r["success"], r["control_variation"]
                lines.append(f"    {label:10s} success roll {s['roll']:.0%} pitch {s['pitch']:.0%} airspeed "
                             f"{s['airspeed']:.0%} all {s['all']:.0%}, control variation "
                             f"{'-' if cv is None else f'{cv:.2f}'} /s")
        lines.append(f"policy: {summary['policy']}  (python -m fwexp evaluate controller.file={summary['policy']})")
        lines.append(f"best checkpoint: {summary['best_checkpoint'] or 'none (no periodic evaluation ran)'}")
    lines.append(summary["tensorboard"])
    return "\n".join(lines)
