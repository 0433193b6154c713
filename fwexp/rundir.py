"""The layout of a train run dir, known here only.

::

    RUN_DIR/
      train_config.yaml     the config as trained (Hydra rewrites .hydra/ on every launch)
      .hydra/  .hydra_first/  this launch's Hydra record; a copy of the first launch's
      tb/                   TensorBoard
      checkpoints/step_<timesteps>/  model.zip curriculum.json meta.json policy.yaml [vecnormalize.json .pkl]
      checkpoints/best      symlink to the best checkpoint by evaluation success
      model.zip  policy.yaml  [vecnormalize.json .pkl]  summary.json   the final policy (save_policy, write_summary)
      metrics.json ... compare/  <set>/      the final evaluation on each scenario set (evaluation_dir)

A checkpoint dir and the run dir hold the same policy files (``model.zip``, ``policy.yaml``,
``vecnormalize.json``; ``vecnormalize.pkl`` for ``resume`` alone): ``evaluate controller.file=`` and ``export``
take either, and read nothing that unpickles (:mod:`fwexp.controllers.trained`).
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import yaml
from omegaconf import OmegaConf

CONFIG_NAME = "train_config.yaml"
LAUNCH_RECORD = ".hydra_first"  # a copy of the first launch's .hydra/, put back if a later launch is refused
MODEL_FILE, POLICY_FILE, NORMALIZER_FILE = "model.zip", "policy.yaml", "vecnormalize.pkl"
NORMALIZER_JSON = "vecnormalize.json"
NORMALIZER_FORMAT = "fwexp-vecnormalize-1"  # its "format" entry (fwexp.controllers.trained.read_normalizer reads it)  # the same statistics as data: what flying and export read (the pickle: resume)
SUMMARY_FILE = "summary.json"
STEP_DIR = "step_{:09d}"
DISPLAY_KEYS = ("train.progress", "eval.progress")  # change no number: runs differing in them are alike


def policy_content(signature: Mapping, model_path: Path, normalizer_path: Path | None) -> dict:
    """The content of a ``policy.yaml`` written beside the model: a ``conf/controller/ppo.yaml`` with
    what it was trained on. Its paths are relative to its own folder, so a run dir can be moved."""
    return {"type": "ppo", "checkpoint": Path(model_path).name, "deterministic": True,
            "vecnormalize": Path(normalizer_path).name if normalizer_path else None,
            "trained_with": dict(signature)}


def write_normalizer(normalizer, path: Path) -> None:
    """VecNormalize's observation statistics as JSON (floats written exactly)."""
    rms = normalizer.obs_rms
    content = {"format": NORMALIZER_FORMAT, "norm_obs": bool(normalizer.norm_obs), "epsilon": float(normalizer.epsilon),
               "clip_obs": float(normalizer.clip_obs), "count": float(rms.count),
               "mean": np.asarray(rms.mean, np.float64).tolist(), "var": np.asarray(rms.var, np.float64).tolist()}
    Path(path).write_text(json.dumps(content))


def save_normalizer(normalizer, folder: Path) -> Path:
    """VecNormalize's statistics into ``folder``: the pickle that ``resume`` loads and the JSON that
    flying reads (:func:`write_normalizer`); returns the JSON's path."""
    normalizer.save(str(Path(folder) / NORMALIZER_FILE))
    path = Path(folder) / NORMALIZER_JSON
    write_normalizer(normalizer, path)
    return path


class Checkpoints:
    """A run's ``checkpoints/``: one directory per save, written atomically.

    ``step_<timesteps>/`` holds ``model.zip``, ``curriculum.json``, ``meta.json`` (timesteps,
    the evaluation at that point), ``policy.yaml`` (fly it with ``evaluate controller.file=``)
    and ``vecnormalize.pkl`` when observations are normalised. It is written under a
    temporary name and renamed, so a directory named ``step_*`` is always complete. The last
    ``keep_last`` are kept, plus the best by evaluation success, which ``best`` (a symlink)
    names.

    :param root: the ``checkpoints/`` directory (made at the first save).
    :param keep_last: how many of the newest to keep (>= 1).
    """

    def __init__(self, root: Path, keep_last: int = 3):
        self.root, self.keep_last = Path(root), int(keep_last)

    def save(self, model, curriculum, timesteps: int, normalizer=None, evaluation: Mapping | None = None,
             policy_file: Callable[[Path, Path | None], dict] | None = None) -> Path:
        """Write a checkpoint of ``model`` at ``timesteps``; returns its directory.

        :param policy_file: builds the ``policy.yaml`` content from the checkpoint's model and
            normalizer paths.
        """
        self.root.mkdir(parents=True, exist_ok=True)
        final = self.root / STEP_DIR.format(int(timesteps))
        tmp = self.root / f".{final.name}.tmp{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir()
        saved_timesteps, model.num_timesteps = model.num_timesteps, int(timesteps)
        try:
            model.save(tmp / MODEL_FILE)
        finally:
            model.num_timesteps = saved_timesteps
        (tmp / "curriculum.json").write_text(json.dumps(curriculum.state_dict(), indent=2))
        meta = {"timesteps": int(timesteps), "evaluation": dict(evaluation) if evaluation else None}
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2))
        if normalizer is not None:
            save_normalizer(normalizer, tmp)
        if policy_file is not None:
            content = policy_file(final / MODEL_FILE, final / NORMALIZER_JSON if normalizer is not None else None)
            (tmp / POLICY_FILE).write_text(yaml.safe_dump(content, sort_keys=False))
        if final.exists():  # the same timesteps saved again (a final save right after a periodic one)
            shutil.rmtree(final)
        os.rename(tmp, final)
        self._prune()
        return final

    def all(self) -> list[Path]:
        """Complete checkpoints, oldest first."""
        return sorted(p for p in self.root.glob("step_*") if p.is_dir())

    def newest(self) -> Path | None:
        found = self.all()
        return found[-1] if found else None

    def best(self) -> Path | None:
        link = self.root / "best"
        return link.resolve() if link.is_symlink() and link.resolve().is_dir() else None

    def best_evaluation(self) -> dict | None:
        """The periodic evaluation the best checkpoint was saved with (``meta.json``), or None."""
        best = self.best()
        return None if best is None else json.loads((best / "meta.json").read_text()).get("evaluation")

    def mark_best(self, path: Path) -> None:
        tmp = self.root / f".best.tmp{os.getpid()}"
        if tmp.is_symlink():
            tmp.unlink()
        tmp.symlink_to(path.name)  # relative: the run dir may move
        os.replace(tmp, self.root / "best")  # atomic

    def find(self, name: str) -> Path:
        """``best``, a name under ``checkpoints/`` or a checkpoint dir's path; ValueError naming
        what there is otherwise."""
        if name == "best":
            best = self.best()
            if best is None:
                raise ValueError(f"no best checkpoint ({self.root / 'best'} missing)")
            return best
        for candidate in (self.root / name, Path(name).expanduser()):
            if candidate.is_dir():
                return candidate.resolve()
        found = ", ".join(p.name for p in self.all()) or "none"
        raise ValueError(f"no checkpoint '{name}' (best, a dir, or one of {self.root}: {found})")

    def step(self, checkpoint: Path) -> int:
        """The timesteps a checkpoint was saved at."""
        return int(json.loads((Path(checkpoint) / "meta.json").read_text())["timesteps"])

    def _prune(self) -> None:
        keep = set(self.all()[-self.keep_last:])
        best = self.best()
        for path in self.all():
            if path not in keep and path != best:
                shutil.rmtree(path)


class RunDir:
    """One train run dir: where each of its files is, and what state a launch finds it in.

    :param path: the run dir.
    """

    def __init__(self, path: Path | str):
        self.path = Path(path).expanduser()
        self.saved_config = self.path / CONFIG_NAME
        self.tb_dir = self.path / "tb"
        self.model_file = self.path / MODEL_FILE
        self.policy_file = self.path / POLICY_FILE
        self.normalizer_file = self.path / NORMALIZER_FILE
        self.summary_file = self.path / SUMMARY_FILE

    def save_policy(self, model, normalizer, signature: Mapping) -> Path:
        """The final policy: ``model.zip`` (written whole, then moved in), ``vecnormalize.json`` and
        ``.pkl`` when observations are normalised, and the ``policy.yaml`` naming them; returns policy.yaml's path."""
        tmp = self.path / "model.tmp.zip"
        model.save(tmp)
        tmp.replace(self.model_file)  # atomic
        normalizer_path = None if normalizer is None else save_normalizer(normalizer, self.path)
        content = policy_content(signature, self.model_file, normalizer_path)
        self.policy_file.write_text(
            f"# Written by python -m fwexp train; fly it with\n"
            f"#   python -m fwexp evaluate controller.file={self.policy_file}\n"
            + yaml.safe_dump(content, sort_keys=False))
        return self.policy_file

    def write_summary(self, summary: Mapping) -> None:
        """The run's ``summary.json`` (a finished run's marks it finished: :meth:`state`)."""
        self.summary_file.write_text(json.dumps(summary, indent=2, default=str))

    def read_summary(self) -> dict:
        return json.loads(self.summary_file.read_text())

    def evaluation_dir(self, scenarios: str, first: bool) -> Path:
        """Where the final evaluation on a scenario set writes: the run dir for the first set,
        ``<set>/`` for each further one (``train.final_eval.also``)."""
        return self.path if first else self.path / scenarios

    def checkpoints(self, keep_last: int = 3) -> Checkpoints:
        """Its ``checkpoints/``, keeping the ``keep_last`` newest (``train.checkpoint.keep_last``)."""
        return Checkpoints(self.path / "checkpoints", keep_last)

    def config_file(self) -> Path | None:
        """The config the run trained with: its ``train_config.yaml`` (runs of older fwexp
        versions: their first launch's ``.hydra/config.yaml``), or None for no train run dir."""
        for path in (self.saved_config, self.path / ".hydra" / "config.yaml"):
            if path.is_file():
                return path
        return None

    def load_config(self):
        """The run's own config (a DictConfig)."""
        return OmegaConf.load(self.config_file())

    def group_choices(self) -> dict:
        """The option of each config group the run was composed with (its .hydra/hydra.yaml), else {}."""
        hydra_file = self.path / ".hydra" / "hydra.yaml"
        return dict(OmegaConf.load(hydra_file).hydra.runtime.choices) if hydra_file.is_file() else {}

    def holds_older_run(self) -> bool:
        """A run dir holding a training of an older fwexp: results, but no train_config.yaml."""
        return not self.saved_config.is_file() and (self.summary_file.is_file() or (self.path / "checkpoints").is_dir())

    def state(self, cfg) -> str:
        """``fresh``, ``partial`` (checkpoints, no final summary: resume it) or ``finished``, for a
        launch of ``cfg`` into a dir that may hold an earlier launch of the same cell (a grid run
        again); a run of another config there is refused (ValueError), never overwritten."""
        if not self.saved_config.is_file():
            if self.holds_older_run():
                raise ValueError(f"{self.path} holds a run with no {CONFIG_NAME} to compare with; not touching it")
            return "fresh"
        differs = _first_difference(_comparable(OmegaConf.load(self.saved_config)), _comparable(cfg))
        if differs:
            self.keep_launch_record(restore=True)  # Hydra has already written this launch's .hydra/ there
            raise ValueError(f"{self.path} holds a run of another config ({differs} differs); "
                             f"give this one another hydra.sweep.dir or hydra.run.dir")
        if self.summary_file.is_file() and self.read_summary().get("interrupted") is None:
            return "finished"
        return "partial" if self.checkpoints().newest() else "fresh"

    def start(self, cfg) -> None:
        """A fresh launch: the config as trained, and a copy of this launch's Hydra record."""
        OmegaConf.save(cfg, self.saved_config)
        self.keep_launch_record()

    def keep_launch_record(self, restore: bool = False) -> None:
        """Copy the run's .hydra/ (its overrides name its grid cell) aside, or put the copy back."""
        hydra_dir, kept = self.path / ".hydra", self.path / LAUNCH_RECORD
        if restore:
            if kept.is_dir():
                shutil.copytree(kept, hydra_dir, dirs_exist_ok=True)
        elif hydra_dir.is_dir():
            shutil.copytree(hydra_dir, kept, dirs_exist_ok=True)

    @staticmethod
    def of_metrics(metrics_dir: Path) -> Path:
        """The Hydra run dir a ``metrics.json`` belongs to: its own, or the run whose evaluation wrote
        it into ``compare/<label>/``, a further set's ``<set>/`` or ``<set>/compare/<label>/``."""
        metrics_dir = Path(metrics_dir)
        above = metrics_dir.parent.parent if metrics_dir.parent.name == "compare" else metrics_dir
        for candidate in (metrics_dir, above, above.parent):
            if (candidate / ".hydra").is_dir():
                return candidate
        return metrics_dir


def _comparable(cfg) -> dict:
    """A config as plain data without what changes no result (a re-run may differ in it)."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("resume", None)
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
