"""``python -m fwexp train``: PPO learns an attitude controller (:class:`fwexp.rl.trainer.Trainer`, its :class:`~fwexp.rl.trainer.TrainResult`).

The run dir (:class:`fwexp.rundir.RunDir`) holds ``tb/`` (TensorBoard), ``checkpoints/``,
``model.zip`` (the final policy), ``policy.yaml`` (a controller file: ``evaluate
controller.file=RUN/policy.yaml``) and the final evaluation on ``train.final_eval.scenarios``
in the training wind, beside the tuned PID (``metrics.json``, ``episodes.csv``,
``trajectories.npz``, ``plots/``, ``compare/<pid>/``), through the evaluate harness.

Ctrl-C or SIGTERM saves a checkpoint and exits; ``train resume=RUN_DIR`` continues from the
newest checkpoint with that run's config. docs/TRAINING.md says what resumes exactly.
"""
from __future__ import annotations

import functools
import signal
import sys
from pathlib import Path
from typing import Mapping

from omegaconf import DictConfig

from fwexp import config
from fwexp.controllers import build_controller
from fwexp.eval import harness
from fwexp.eval.scenarios import named_set
from fwexp.rl import checks
from fwexp.rl.hparams import log_hparams
from fwexp.rl.trainer import Trainer, run_labels
from fwexp.rundir import CONFIG_NAME, RunDir

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + signal, the shell's convention


class TrainError(ValueError):
    """A bad train setting or resume directory; one line naming the key."""


def check(cfg: DictConfig, env=None) -> None:
    """Every train.* / algo.* / policy.* value, and the run dir a resume names."""
    checks.check(cfg)
    if cfg.resume:
        _resume_dir(cfg.resume)


def check_overrides(overrides: list[str]) -> None:
    """A resume reuses the run's own config: any other override would be silently dropped. A
    run dir named by ``hydra.run.dir`` that holds a run of an older fwexp (no train_config.yaml
    to compare with) is refused here, before Hydra rewrites its ``.hydra/``."""
    for o in overrides:
        key, _, path = o.partition("=")
        if key == "hydra.run.dir" and RunDir(path).holds_older_run():
            raise TrainError(f"hydra.run.dir: {RunDir(path).path} holds a run with no {CONFIG_NAME} to compare "
                             f"with; not touching it (resume it with resume={RunDir(path).path})")
    if any(o.startswith("resume=") for o in overrides):
        extra = [o for o in overrides if not o.startswith(("resume=", "hydra."))]
        if extra:
            raise TrainError(f"resume: the run's own config is reused; drop the other overrides {extra}")


def _resume_dir(path) -> RunDir:
    run_dir = RunDir(path)
    if run_dir.config_file() is None:
        raise TrainError(f"resume: {run_dir.path} is not a train run dir (no {CONFIG_NAME})")
    if run_dir.checkpoints().newest() is None:
        raise TrainError(f"resume: {run_dir.path} has no checkpoint to resume from (checkpoints/step_*)")
    return run_dir


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """Train into ``out_dir`` (or continue ``cfg.resume``); returns the summary (also summary.json)."""
    resume = bool(cfg.resume)
    run_dir = _resume_dir(cfg.resume) if resume else RunDir(out_dir)
    if resume:
        cfg = run_dir.load_config()
        cfg.resume = None
    else:
        try:
            state = run_dir.state(cfg)
        except ValueError as exc:
            raise TrainError(str(exc)) from None
        if state == "finished":  # a grid run again: this cell is done
            print(f"train: {run_dir.path} finished before; kept as it is", file=sys.stderr)
            return run_dir.read_summary()
        resume = state == "partial"
        if not resume:
            run_dir.start(cfg)
    choices = run_dir.group_choices()
    result = Trainer(cfg, run_dir, resume=resume, choices=choices).learn()
    summary = {"run_dir": str(run_dir.path), "tensorboard": f"tensorboard --logdir {run_dir.tb_dir}",
               "samples_per_s": round(result.samples_per_s, 1), "train_s": round(result.elapsed_s, 1),
               "budget_timesteps": result.budget_timesteps, "interrupted": result.interrupted,
               "checkpoint": str(result.checkpoint), "timesteps": result.timesteps, "curriculum": result.curriculum}
    if result.interrupted is None:
        (main_set, rows), *also = final_evaluation(cfg, run_dir, functools.partial(run_labels, cfg, choices))
        log_hparams(result.model, cfg, choices, {"final": rows, **{f"final/{name}": set_rows for name, set_rows in also}})
        summary["policy"] = str(result.policy_file)
        summary["final"], summary["final_set"] = _final_rows(rows), main_set
        summary["final_also"] = {name: _final_rows(set_rows) for name, set_rows in also}
        summary["best_checkpoint"] = str(result.best_checkpoint) if result.best_checkpoint else None
        summary["replays"] = [str(p) for p in replay_files(run_dir.path)]
    else:
        result.model.logger.close()
    run_dir.write_summary(summary)
    print(summary_text(summary))
    if summary["interrupted"]:  # the shell's convention: 128 + the signal
        summary["exit_code"] = EXIT_CODES.get(signal.Signals[summary["interrupted"]], 1)
    return summary


def final_evaluation(cfg: DictConfig, run_dir: RunDir, labels) -> list[tuple[str, list[dict]]]:
    """The policy and ``train.final_eval.compare`` on the final scenario set, in the training
    wind, through the evaluate harness (metrics.json etc. in the run dir, compare/<name>/); then
    on each ``train.final_eval.also`` set the same way, in ``<set>/``. Returns (set name, metrics
    rows) per set, the final set first.

    :param labels: ``scenarios -> row labels`` (:func:`fwexp.rl.trainer.run_labels`).
    """
    fe = cfg.train.final_eval
    fliers = [("ppo", {"type": "ppo", "file": str(run_dir.policy_file)})]
    fliers += [(name, config.compose_option("controller", name)) for name in fe.compare]
    makers = [(label, functools.partial(build_controller, c)) for label, c in fliers]
    out = []
    for i, scenarios in enumerate([fe.scenarios, *fe.also]):
        name, flights = named_set(scenarios, cfg.aircraft.airspeed_mps, fe.episodes)
        rows = harness.evaluate(config.env_kwargs(cfg), makers, flights, run_dir.evaluation_dir(name, i == 0),
                                labels(name), workers=int(fe.workers), seed=int(fe.seed),
                                progress=bool(cfg.train.progress), plots_count=int(fe.plots),
                                replays_count=int(fe.replays))
        out.append((name, rows))
    return out


def _final_rows(rows: list[dict]) -> dict:
    """What the summary keeps of a set's metrics rows: success and control variation per controller."""
    return {r["controller"]: {"success": r["success"], "control_variation": r["control_variation"]} for r in rows}


def replay_files(path: Path) -> list[Path]:
    """The replays the final evaluation wrote: its set's, then each ``also`` set's."""
    return sorted(path.glob(f"{harness.REPLAYS_DIR}/*")) + sorted(path.glob(f"*/{harness.REPLAYS_DIR}/*"))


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
        folders = sorted({str(Path(p).parent) for p in summary.get("replays") or []})
        if folders:
            lines.append(f"replays (Tacview .acmi, browser .html; docs/VISUALISE.md): {', '.join(folders)}")
    lines.append(summary["tensorboard"])
    return "\n".join(lines)
