"""``tune target=ppo``: each trial a real training (:class:`fwexp.rl.trainer.Trainer`) with the
sweep file's short budget, in ``<trials dir>/<number>/``.

The objective is the evaluate harness's metrics on the training's periodic-evaluation set
(``train.eval.scenarios``, the ``tuning`` set; never ``steps``)::

    cost = (1 - success_all) + settle_weight_per_s * min(mean settling time, settle_cap_s)

Success decides; settling time (the mean over channels, over the flights that succeeded)
only breaks ties: at 0.005 /s and a 15 s cap it adds at most 0.075, less than one more
successful flight out of up to 13. Each periodic evaluation reports this cost to the trial at
its timestep, so the pruner compares trials at equal training; a diverged training (NaN)
and a batch larger than the rollout end the trial as PRUNED.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import yaml
from omegaconf import OmegaConf

from fwexp import config
from fwexp.rl import budget
from fwexp.rundir import RunDir
from fwexp.tuning import TuneError
from fwexp.tuning import space as sp
from fwexp.tuning.study import worker_label

BUDGET_KEYS = ("timesteps", "eval_every_steps", "eval_episodes")


class PPOTuneError(TuneError):
    pass


def check_sweep(sweep: Mapping, path: str) -> None:
    """The PPO sweep file's ``budget`` and ``objective`` sections (one line naming the key)."""
    budget = sweep.get("budget")
    if not isinstance(budget, dict) or any(not isinstance(budget.get(k), int) or budget[k] < 1 for k in BUDGET_KEYS):
        raise PPOTuneError(f"{path}: budget needs integers >= 1 for {', '.join(BUDGET_KEYS)} (got {budget})")
    objective = sweep.get("objective") or {}
    for key in ("settle_weight_per_s", "settle_cap_s"):
        if not isinstance(objective.get(key), (int, float)) or objective[key] < 0:
            raise PPOTuneError(f"{path}: objective.{key} must be a number >= 0 (got {objective.get(key)})")
    if not isinstance(sweep.get("trial_overrides", []), list):
        raise PPOTuneError(f"{path}: trial_overrides must be a list of key=value overrides")


def with_budget(sweep: Mapping, given: Mapping) -> dict:
    """The sweep with the values of ``tune.trial_budget`` that are set over its ``budget``."""
    set_here = {k: v for k, v in given.items() if v is not None}
    return {**sweep, "budget": {**sweep["budget"], **set_here}} if set_here else dict(sweep)


def budget_overrides(sweep: Mapping) -> list[str]:
    """A trial's budget and quiet settings; never part of the winner's override file."""
    b = sweep["budget"]
    return [f"train.timesteps={b['timesteps']}", f"train.eval.every_steps={b['eval_every_steps']}",
            f"train.eval.episodes={b['eval_episodes']}", "train.progress=false", *sweep.get("trial_overrides", [])]


def winner_overrides(base: Sequence[str], sweep: Mapping, proxies: Mapping) -> list[str]:
    """What trains a trial's hyperparameters at the full budget: the tuning's aircraft and wind
    (``base``) and the converted parameters."""
    return [*base, *sp.overrides(sp.values(sweep["params"], proxies))]


def trial_overrides(base: Sequence[str], sweep: Mapping, proxies: Mapping) -> list[str]:
    """A trial's ``train`` overrides: the shared base, its budget, then its parameters."""
    return [*base, *budget_overrides(sweep), *sp.overrides(sp.values(sweep["params"], proxies))]


def compose_train(overrides: Sequence[str]):
    """The ``train`` config of these overrides, as the CLI composes it (inside a Hydra run too)."""
    try:
        return config.compose("train", overrides)
    except Exception as exc:  # Hydra's own messages name the override
        raise PPOTuneError(f"tune: a trial's train overrides do not compose ({str(exc).splitlines()[0]})") from None


def current_values(params: Mapping, train_cfg) -> dict:
    """The starting config's value of every searched key (they must exist: no silent typos)."""
    out = {}
    for key in params:
        if not sp.has_key(train_cfg, key):
            raise PPOTuneError(f"tune.space: '{key}' is not a key of the train config")
        value = OmegaConf.select(train_cfg, key)
        out[key] = OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
    return out


def load(space_path: str, trial_budget: Mapping) -> dict:
    """The PPO sweep file, checked, with ``tune.trial_budget`` over its budget."""
    sweep = sp.load_sweep(space_path)
    check_sweep(sweep, space_path)
    return with_budget(sweep, trial_budget)


def start_params(sweep: Mapping, base: Sequence[str]) -> dict:
    """Trial 0's parameters: the train config's defaults (conf/algo/ppo.yaml, policy), as proxies."""
    defaults = compose_train([*base, *budget_overrides(sweep)])
    start = sp.proxies_of(sweep["params"], current_values(sweep["params"], defaults))
    sp.check_contains(sweep["params"], start)
    return start


def check_start(sweep: Mapping) -> None:
    """Trial 0 is a valid train run."""
    from fwexp.rl import checks  # late: torch and SB3 take seconds to import; a PID study needs neither

    checks.check(compose_train(trial_overrides([], sweep, start_params(sweep, []))))


def invalid_reason(train_cfg) -> str | None:
    """Why SB3 could not train this combination, or None (a minibatch must fit in a rollout)."""
    rollout = budget.rollout_size(train_cfg)
    batch = int(train_cfg.algo.ppo.batch_size)
    return f"batch_size {batch} > rollout n_steps*n_envs {rollout}" if batch > rollout else None


def cost(row: Mapping, objective: Mapping) -> tuple[float, float]:
    """``(cost, settle_s)`` of an evaluation's metrics row (see the module docstring)."""
    settles = [v for v in row["settling_time_s"].values() if v is not None and math.isfinite(v)]
    cap_s = float(objective["settle_cap_s"])
    settle_s = min(sum(settles) / len(settles), cap_s) if settles else cap_s
    return (1.0 - float(row["success"]["all"])) + float(objective["settle_weight_per_s"]) * settle_s, settle_s


class Objective:
    """The PPO objective of a study: ``objective(trial) -> cost``.

    :param sweep: the loaded sweeps file.
    :param base: overrides every trial and the winner share (the tuning's aircraft and wind).
    :param trials_dir: where each trial's run dir ``<number>/`` goes.
    """

    def __init__(self, sweep: Mapping, base: Sequence[str], trials_dir: Path):
        self.sweep, self.base, self.trials_dir = sweep, list(base), Path(trials_dir)

    def __call__(self, trial) -> float:
        import optuna  # late: as in fwexp.tuning.study

        proxies = sp.suggest_all(trial, self.sweep["params"])
        run_dir = self.trials_dir / str(trial.number)
        trial.set_user_attr("worker", worker_label())  # after sampling: a retry copies whole params
        trial.set_user_attr("run_dir", str(run_dir))
        overrides = trial_overrides(self.base, self.sweep, proxies)
        cfg = compose_train(overrides)
        reason = invalid_reason(cfg)
        if reason:
            trial.set_user_attr("note", f"invalid: {reason}")
            raise optuna.TrialPruned(reason)
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "overrides.yaml").write_text(yaml.safe_dump({"overrides": overrides}, sort_keys=False))
        OmegaConf.save(cfg, run_dir / "config.yaml")
        return self._train(trial, cfg, run_dir)

    def _train(self, trial, cfg, run_dir: Path) -> float:
        import optuna  # late: as in fwexp.tuning.study

        from fwexp.rl.callbacks import TrainingDiverged  # late: torch and SB3 (see check_start)
        from fwexp.rl.checks import check
        from fwexp.rl.trainer import Trainer

        objective = self.sweep["objective"]
        check(cfg)  # a trial's config is composed here, after the CLI's precheck
        reporting = True

        def report(timesteps: int, row: dict) -> None:  # each periodic evaluation: report, and maybe stop here
            if not reporting:
                return
            step = report_step(timesteps, int(cfg.train.eval.every_steps))
            value, settle_s = cost(row, objective)
            trial.report(value, step)
            if trial.should_prune():
                _record(trial, row, settle_s, timesteps, "pruned")
                raise optuna.TrialPruned(f"pruned at {timesteps} timesteps (cost {value:.4f})")

        try:
            result = Trainer(cfg, RunDir(run_dir), listeners=[report]).learn()
        except TrainingDiverged as exc:
            trial.set_user_attr("note", f"diverged: {exc}")
            raise optuna.TrialPruned(str(exc)) from None
        try:
            if result.interrupted:
                raise KeyboardInterrupt(result.interrupted)
            reporting = False  # the final evaluation is the value, not a report to prune on
            row = result.evaluate()
        finally:
            result.model.logger.close()
        value, settle_s = cost(row, objective)
        _record(trial, row, settle_s, result.model.num_timesteps, "")
        return value


def report_step(timesteps: int, every_steps: int) -> int:
    """The period mark of an evaluation (``k * every_steps``): the pruner compares trials at
    equal steps, and evaluations land on the first rollout boundary past each mark, which
    differs with ``n_steps * n_envs``; one evaluation per mark, so marks never collide."""
    return (timesteps // every_steps) * every_steps


def _record(trial, row: Mapping, settle_s: float, timesteps: int, note: str) -> None:
    trial.set_user_attr("success_all", float(row["success"]["all"]))
    trial.set_user_attr("settle_s", float(settle_s))
    trial.set_user_attr("timesteps", int(timesteps))
    if note:
        trial.set_user_attr("note", note)


def write_best(sweep: Mapping, base: Sequence[str], path: Path, study, best) -> Path:
    """``best_ppo.yaml``: the winner's train overrides (the converter's, from its stored params)."""
    content = {"study": study.study_name, "trial": best.number, "value": best.value,
               "success_all": best.user_attrs.get("success_all"), "settle_s": best.user_attrs.get("settle_s"),
               # as trials.md: what the trial trained, its budget rounded up to whole rollouts
               "tuned_at_timesteps": best.user_attrs.get("timesteps"), "budget_timesteps": sweep["budget"]["timesteps"],
               "params": dict(best.params),
               "overrides": winner_overrides(base, sweep, best.params)}
    path.write_text(f"# Best trial of `python -m fwexp tune target=ppo`; train it at the full budget with\n"
                    f"#   python -m fwexp train overrides_file={path.resolve()}\n"
                    + yaml.safe_dump(content, sort_keys=False))
    return path
