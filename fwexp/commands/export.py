"""``python -m fwexp export RUN_DIR``: a trained policy as ONNX and TorchScript, for a flight computer.

The artefact is the deterministic actor: the observation exactly as the env emits it (the
VecNormalize statistics of training, if any, are folded into the graph) -> the action in
[-1, 1] per channel, as ``PolicyController`` (SB3's ``predict(obs, deterministic=True)``,
then the clip) flies it. Beside it, ``obs_layout.json`` says everything a flight computer
must reproduce to build that observation and to apply the action (docs/EXPORT.md).

The command flies the policy and the PID in the run's own env (JSBSim) to record
``export.parity_obs`` real observations, and compares the exported models' actions with the
SB3 policy's on each of them (:mod:`fwexp.rl.exporting`); above its ``ex.PARITY_TOL`` it fails (exit 1) and the files go to
this command's Hydra run dir, never beside the model. It then times one step (batch 1) of
each runtime. Files go to ``RUN_DIR/export/<final|step_N>/``; an existing one is never
overwritten (``export.out`` names another place).
"""
from __future__ import annotations

import importlib.util
import json
from dataclasses import dataclass
from pathlib import Path

import yaml

from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.controllers import PolicyController, build_controller, load_file
from fwexp.envs import make_env
from fwexp.rundir import NORMALIZER_FILE, NORMALIZER_JSON, RunDir

FORMATS = ("onnx", "torchscript", "both")
CONTROLLER_FILE = "policy.yaml"  # beside policy.onnx: `evaluate controller.file=` flies the export


class ExportError(ValueError):
    """A bad export setting or run dir; one line naming the key."""


# --------------------------------------------------------------------------- the source


@dataclass(frozen=True)
class Source:
    """What is exported: a run dir's final model or one of its checkpoints.

    :param run_dir: the train run dir (holds ``.hydra/config.yaml``, the env it trained in).
    :param model_dir: where ``model.zip``, ``policy.yaml`` and maybe ``vecnormalize.pkl`` are.
    :param label: ``final`` or the checkpoint's name (``step_000002048``).
    """

    run_dir: Path
    model_dir: Path
    label: str

    @property
    def normalizer(self) -> Path | None:
        """``vecnormalize.json``; a run trained before it was written has only the pickle, which
        the controller reads only when trusted (``export.trust_pickle``)."""
        for name in (NORMALIZER_JSON, NORMALIZER_FILE):
            if (self.model_dir / name).is_file():
                return self.model_dir / name
        return None

    def trained_with(self) -> dict:
        return load_file(self.model_dir / "policy.yaml").get("trained_with") or {}

    def env_kwargs(self) -> dict:
        """The env the policy was trained in: the run's own config, as ``train`` built it."""
        return config.env_kwargs(RunDir(self.run_dir).load_config())


def resolve_source(run: str | None, checkpoint: str | None) -> Source:
    """The :class:`Source` of ``export.run`` and ``export.checkpoint``; ExportError naming the key."""
    if not run:
        raise ExportError("export.run: missing; usage: python -m fwexp export RUN_DIR (a train run dir)")
    run_dir = Path(run).expanduser()
    config_file = RunDir(run_dir).config_file()
    if config_file is None or "train" not in OmegaConf.load(config_file):
        raise ExportError(f"export.run: {run_dir} is not a train run dir ({_what_run_dir(run_dir)})")
    if checkpoint is None:
        model_dir, label = run_dir, "final"
    else:
        model_dir = _checkpoint_dir(run_dir, str(checkpoint))
        label = model_dir.name
    for name in ("model.zip", "policy.yaml"):
        if not (model_dir / name).is_file():
            key = "export.run" if checkpoint is None else "export.checkpoint"
            raise ExportError(f"{key}: no {name} in {model_dir} (an unfinished run? export.checkpoint=best "
                              f"exports its best checkpoint)")
    return Source(run_dir, model_dir, label)


def _what_run_dir(path: Path) -> str:
    """What a dir that is not a train run holds, by its Hydra files: the command its
    ``.hydra/hydra.yaml`` was composed for, or a multirun's cells."""
    hydra_file = path / ".hydra" / "hydra.yaml"
    if hydra_file.is_file():
        command = OmegaConf.load(hydra_file).hydra.job.config_name
        return f"{'an' if command[0] in 'aeiou' else 'a'} {command} run, by its .hydra/hydra.yaml"
    if (path / "multirun.yaml").is_file():
        return "a multirun: give one of its cells"
    return "no train_config.yaml" if path.is_dir() else "no such folder"


def _checkpoint_dir(run_dir: Path, checkpoint: str) -> Path:
    """``best`` (the symlink train keeps), a name under ``checkpoints/``, or a checkpoint dir's path."""
    try:
        return RunDir(run_dir).checkpoints().find(checkpoint)
    except ValueError as exc:
        raise ExportError(f"export.checkpoint: {exc}") from None


def output_dir(source: Source, out: str | None) -> Path:
    """``export.out``, else ``RUN_DIR/export/<label>``: beside the model it came from, kept apart
    from ``checkpoints/`` (train prunes those)."""
    return Path(out).expanduser() if out else source.run_dir / "export" / source.label


def formats(name: str) -> tuple[str, ...]:
    if name not in FORMATS:
        raise ExportError(f"export.format: unknown '{name}' (allowed: {', '.join(FORMATS)})")
    return ("onnx", "torchscript") if name == "both" else (name,)


# --------------------------------------------------------------------------- the command


def check(cfg: DictConfig, env=None) -> None:
    """Before Hydra starts: the run dir, the checkpoint, the format and its packages, the counts,
    and an output place that holds nothing yet."""
    e = cfg.export
    source = resolve_source(e.run, e.checkpoint)
    algo = RunDir(source.run_dir).load_config().algo.name
    if algo != "ppo":  # the exported actor is PPO's Gaussian mean (fwexp.nets.actor)
        raise ExportError(f"export.run: {source.run_dir} was trained with algo={algo}; export writes PPO policies "
                          f"only (fly it with python -m fwexp evaluate controller.file={source.model_dir / 'policy.yaml'})")
    for fmt in formats(e.format):
        if fmt == "onnx":
            _need("onnx", "onnxruntime")
    config.require_counts(e, "export", {"parity_obs": False, "latency_steps": False, "latency_repeats": False})
    out = output_dir(source, e.out)
    if out.exists():
        raise ExportError(f"export.out: {out} already exists (nothing is overwritten; remove it or set export.out=DIR)")
    _load_policy(source, bool(e.trust_pickle)).close()  # the model loads and fits the run's env


class _Loaded:
    """The run's env and its policy (a PolicyController); ``close()`` closes the env."""

    def __init__(self, source: Source, trust_pickle: bool):
        self.env = make_env(source.env_kwargs())
        try:
            self.policy = PolicyController(source.model_dir / "model.zip", self.env, normalizer=source.normalizer,
                                           trained_with=source.trained_with(), actor="sb3",  # the reference
                                           trust_pickle=trust_pickle)
        except Exception:
            self.env.close()
            raise

    def close(self) -> None:
        self.env.close()


def _load_policy(source: Source, trust_pickle: bool) -> _Loaded:
    try:
        return _Loaded(source, trust_pickle)
    except ValueError as exc:  # the controller names the file; on this command's line it is export.run
        raise ExportError(f"export.run: {exc}") from None


def _need(*modules: str) -> None:
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise ExportError(f"export.format: ONNX needs {', '.join(missing)} (pip install {' '.join(missing)}), "
                          f"or set export.format=torchscript")


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """Export into ``RUN_DIR/export/<label>`` (or ``export.out``), check parity, time it; the report
    (``export.json``) goes there and into ``out_dir``, the Hydra run dir."""
    from fwexp.rl import exporting as ex  # late: torch, which the other commands' start needs not

    e = cfg.export
    source = resolve_source(e.run, e.checkpoint)
    final = output_dir(source, e.out)
    staging = Path(out_dir) / "staging"  # copied into place only once parity holds
    staging.mkdir(parents=True)
    ex.th.set_num_threads(1)  # batch-1 inference, as onboard; the same for every runtime timed
    policy, pid, actor, shape = _prepare(source, staging, bool(e.trust_pickle))
    observations, flights = ex.record_observations(source.env_kwargs(), [policy, pid], int(e.parity_obs), int(e.seed))
    reference = policy.policy_action  # what evaluate flies, before the policy's low-pass (the graph's output)
    report = {"source": str(source.model_dir), "checkpoint": source.label, "out": str(final),
              "parity": {"observations": len(observations), "flights": flights, "tolerance": ex.PARITY_TOL},
              "files": {ex.LAYOUT_FILE: (staging / ex.LAYOUT_FILE).stat().st_size}}
    runners = {"sb3": reference}
    for fmt in formats(e.format):
        path = staging / ex.MODEL_FILES[fmt]
        ex.WRITERS[fmt](actor, shape, path, (staging / ex.LAYOUT_FILE).read_text())
        runners[fmt] = ex.load_runtime(fmt, path)
        report["parity"][f"{fmt}_max_abs_diff"] = ex.max_abs_difference(reference, runners[fmt], observations)
        report["files"][path.name] = path.stat().st_size
    report["files"]["model.zip (SB3, whole PPO)"] = (source.model_dir / "model.zip").stat().st_size
    if "onnx" in formats(e.format):  # evaluate flies the export as it flies the run (controller.file=)
        (staging / CONTROLLER_FILE).write_text(yaml.safe_dump(onnx_controller(source), sort_keys=False))
    ex.require_parity(report, Path(out_dir), staging)
    batch1 = {name: (lambda o, r=r: r(o[0])) if name == "sb3" else r for name, r in runners.items()}
    report["latency_us"] = ex.latency_us(batch1, observations[:1], int(e.latency_steps), int(e.latency_repeats))
    report["latency_ratio_to_sb3"] = {k: v / report["latency_us"]["sb3"] for k, v in report["latency_us"].items()}
    ex.publish(report, staging, final, Path(out_dir))
    print(ex.summary_text(report))
    return report


def onnx_controller(source: Source) -> dict:
    """The ``policy.yaml`` of an export: its ONNX actor, with the filters and the task it was trained with."""
    from fwexp.rl import exporting as ex  # late: as in run

    return {"type": "ppo", "checkpoint": ex.MODEL_FILES["onnx"], "deterministic": True,
            "trained_with": source.trained_with()}


def _prepare(source: Source, staging: Path, trust_pickle: bool) -> tuple:
    """(policy controller, PID, exportable actor, observation shape); writes the layout file."""
    from fwexp.rl import exporting as ex  # late: as in run

    loaded = _load_policy(source, trust_pickle)
    try:
        policy, env = loaded.policy, loaded.env
        pid = build_controller({"type": "pid"}, env)
        layout = ex.observation_layout(env, source, policy.normalizer)
        shape = tuple(env.observation_space.shape)
    finally:
        loaded.close()
    (staging / ex.LAYOUT_FILE).write_text(json.dumps(layout, indent=2))
    return policy, pid, ex.DeterministicActor(policy.policy, policy.normalizer), shape
