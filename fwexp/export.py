"""``python -m fwexp export RUN_DIR``: a trained policy as ONNX and TorchScript, for a flight computer.

The artefact is the deterministic actor: the observation exactly as the env emits it (the
VecNormalize statistics of training, if any, are folded into the graph) -> the action in
[-1, 1] per channel, as ``PolicyController`` (SB3's ``predict(obs, deterministic=True)``,
then the clip) flies it. Beside it, ``obs_layout.json`` says everything a flight computer
must reproduce to build that observation and to apply the action (docs/EXPORT.md).

The command flies the policy and the PID in the run's own env (JSBSim) to record
``export.parity_obs`` real observations, and compares the exported models' actions with the
SB3 policy's on each of them; above :data:`PARITY_TOL` it fails (exit 1) and the files go to
this command's Hydra run dir, never beside the model. It then times one step (batch 1) of
each runtime. Files go to ``RUN_DIR/export/<final|step_N>/``; an existing one is never
overwritten (``export.out`` names another place).
"""
from __future__ import annotations

import json
import shutil
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
from omegaconf import DictConfig, OmegaConf

from fwexp import config

FORMATS = ("onnx", "torchscript", "both")
PARITY_TOL = 1e-5        # max |action difference| accepted between the export and the SB3 policy
ONNX_OPSET = 17
LAYOUT_FILE = "obs_layout.json"
LAYOUT_KEY = "fwexp_obs_layout"  # the ONNX metadata entry holding the same JSON: the layout travels with the model
REPORT_FILE = "export.json"
MODEL_FILES = {"onnx": "policy.onnx", "torchscript": "policy.pt"}
FLIGHT_STEPS = 250       # steps per parity flight at most: a few flights, each from its own start


class ExportError(ValueError):
    """A bad export setting or run dir; one line naming the key."""


class ParityError(RuntimeError):
    """The exported model does not reproduce the SB3 policy: exit 1 (the run itself failed)."""

    exit_code = 1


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
        path = self.model_dir / "vecnormalize.pkl"
        return path if path.is_file() else None

    def trained_with(self) -> dict:
        import yaml

        return (yaml.safe_load((self.model_dir / "policy.yaml").read_text()) or {}).get("trained_with") or {}

    def env_kwargs(self) -> dict:
        """The env the policy was trained in: the run's own config, as ``train`` built it."""
        from fwexp.train import run_config_file

        return config.env_kwargs(OmegaConf.load(run_config_file(self.run_dir)))


def resolve_source(run: str | None, checkpoint: str | None) -> Source:
    """The :class:`Source` of ``export.run`` and ``export.checkpoint``; ExportError naming the key."""
    if not run:
        raise ExportError("export.run: missing; usage: python -m fwexp export RUN_DIR (a train run dir)")
    run_dir = Path(run).expanduser()
    from fwexp.train import run_config_file

    config_file = run_config_file(run_dir)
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
    root = run_dir / "checkpoints"
    if checkpoint == "best":
        link = root / "best"
        if not (link.is_symlink() and link.resolve().is_dir()):
            raise ExportError(f"export.checkpoint: {run_dir} has no best checkpoint ({link} missing)")
        return link.resolve()
    for candidate in (root / checkpoint, Path(checkpoint).expanduser()):
        if candidate.is_dir():
            return candidate.resolve()
    found = ", ".join(p.name for p in sorted(root.glob("step_*"))) or "none"
    raise ExportError(f"export.checkpoint: no checkpoint '{checkpoint}' (best, a dir, or one of {root}: {found})")


def output_dir(source: Source, out: str | None) -> Path:
    """``export.out``, else ``RUN_DIR/export/<label>``: beside the model it came from, kept apart
    from ``checkpoints/`` (train prunes those)."""
    return Path(out).expanduser() if out else source.run_dir / "export" / source.label


def formats(name: str) -> tuple[str, ...]:
    if name not in FORMATS:
        raise ExportError(f"export.format: unknown '{name}' (allowed: {', '.join(FORMATS)})")
    return ("onnx", "torchscript") if name == "both" else (name,)


# --------------------------------------------------------------------------- the actor


def write_onnx(actor, obs_shape: tuple, path: Path, layout: str) -> None:
    """The actor as ONNX (opset :data:`ONNX_OPSET`), input ``obs`` (batch, *obs_shape), output ``action``;
    the layout JSON rides along as the metadata entry :data:`LAYOUT_KEY`."""
    import warnings

    import torch as th

    example = th.zeros((1, *obs_shape), dtype=th.float32)
    with warnings.catch_warnings():  # the TorchScript-based exporter is deprecated; it needs no onnxscript
        warnings.simplefilter("ignore")
        th.onnx.export(actor, (example,), str(path), dynamo=False, input_names=["obs"], output_names=["action"],
                       dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}}, opset_version=ONNX_OPSET)
    import onnx

    model = onnx.load(str(path))
    entry = model.metadata_props.add()
    entry.key, entry.value = LAYOUT_KEY, layout
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def write_torchscript(actor, obs_shape: tuple, path: Path, layout: str) -> None:
    """The actor scripted (no tracing: nothing depends on an example's batch size), with the layout
    JSON as the extra file :data:`LAYOUT_FILE` of the archive."""
    import warnings

    import torch as th

    with warnings.catch_warnings():  # TorchScript is deprecated in torch 2.x, and still what libtorch (C++) loads
        warnings.simplefilter("ignore", DeprecationWarning)
        th.jit.save(th.jit.script(actor), str(path), _extra_files={LAYOUT_FILE: layout})


WRITERS = {"onnx": write_onnx, "torchscript": write_torchscript}


def load_runtime(fmt: str, path: Path) -> Callable[[np.ndarray], np.ndarray]:
    """A function batch of observations -> actions running the exported file as a flight computer
    would: ONNX Runtime (one thread) or ``torch.jit.load``."""
    if fmt == "onnx":
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads, options.inter_op_num_threads = 1, 1
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        return lambda obs: session.run(None, {"obs": obs})[0]
    import warnings

    import torch as th

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        module = th.jit.load(str(path), map_location="cpu")

    def run(obs: np.ndarray) -> np.ndarray:
        with th.no_grad():
            return module(th.from_numpy(obs)).numpy()

    return run


# --------------------------------------------------------------------------- parity


def record_observations(env_kwargs: Mapping, fliers: list, count: int, seed: int) -> tuple[np.ndarray, int]:
    """(observations, flights): ``count`` observations as the env emits them, flying ``fliers`` in turn, one
    flight each from a random start and setpoint (reset seed ``(seed, flight)``), up to
    :data:`FLIGHT_STEPS` steps a flight."""
    from fwexp.envs import make_env
    from fwexp.eval.rollout import wind_seed

    env = make_env(env_kwargs)
    observations, flight = [], 0
    try:
        while len(observations) < count:
            controller = fliers[flight % len(fliers)]
            obs, info = env.reset(seed=wind_seed(seed, flight))
            controller.reset()
            for _ in range(FLIGHT_STEPS):
                observations.append(obs)
                if len(observations) >= count:
                    break
                obs, _, terminated, truncated, info = env.step(controller.act(obs, info))
                if terminated or truncated:
                    break
            flight += 1
    finally:
        env.close()
    return np.asarray(observations, dtype=np.float32), flight


def max_abs_difference(reference: Callable, candidate: Callable, observations: np.ndarray) -> float:
    """Largest |action difference| over the observations, each fed alone (batch 1), as onboard."""
    worst = 0.0
    for obs in observations:
        expected = np.asarray(reference(obs), dtype=np.float64).reshape(-1)
        got = np.asarray(candidate(obs[None]), dtype=np.float64).reshape(-1)
        worst = max(worst, float(np.max(np.abs(expected - got))))
    return worst


# --------------------------------------------------------------------------- the layout


STATE_UNITS = {"deg": "deg", "dps": "deg/s", "mps": "m/s", "m": "m"}


def _unit(name: str) -> str:
    return "1 (normalised)" if name.startswith("action_") else STATE_UNITS[name.rsplit("_", 1)[-1]]


def _feature_source(name: str) -> dict:
    """Where a flight computer takes a feature's raw value from, in the unit of its name."""
    from fwexp.sim import properties

    state = {p.name: p for p in properties.STATE}
    if name in state:
        p = state[name]
        return {"kind": "state", "jsbsim_property": p.path, "factor": p.scale,
                "meaning": f"{name} = {p.path} * factor"}
    if name.endswith("_err_deg") or name.endswith("_err_mps"):
        target = name.replace("_err", "")
        wrap = {"wrap_deg": [-180.0, 180.0]} if name == "roll_err_deg" else {}
        text = "; wrapped: (e + 180) mod 360 - 180" if wrap else ""
        return {"kind": "error", "of": target, "jsbsim_property": state[target].path, "factor": state[target].scale,
                **wrap, "meaning": f"setpoint {target} - measured {target} (jsbsim_property * factor){text}"}
    channel = name[len("action_"):]
    return {"kind": "previous_action", "channel": channel,
            "meaning": f"the {channel} action of the step that led to this observation (the last one "
                       f"applied), after its clip to [-1, 1]; after a reset, the trimmed command normalised"}


def _features(base) -> list[dict]:
    """The observation's columns in order: name, unit, clip, center, scale and raw source."""
    from fwexp.envs.attitude import feature_catalogue

    catalogue = feature_catalogue(base.aircraft)
    return [{"index": i, "name": name, "unit": _unit(name), "clip": [catalogue[name].lo, catalogue[name].hi],
             "center": catalogue[name].center, "scale": catalogue[name].scale, "source": _feature_source(name)}
            for i, name in enumerate(base.feature_names)]


def observation_layout(env, source: Source, normalizer) -> dict:
    """Everything needed to build the observation and apply the action outside fwexp."""
    from fwexp.rl.actor import normalisation

    base = env.unwrapped
    shape = tuple(base.observation_space.shape)
    flatten = len(shape) == 1
    history = shape[0] // len(base.feature_names) if flatten else shape[0]
    mean, inv_std, clip = normalisation(normalizer, shape)
    return {
        "model": {"input": "obs", "output": "action", "input_shape": ["batch", *shape], "dtype": "float32",
                  "source": str(source.model_dir / "model.zip"), "checkpoint": source.label},
        "observation": {
            "formula": "value = float32((clip(raw, clip[0], clip[1]) - center) * (1 / scale)), in float64 "
                       "before the cast; a NaN raw value is taken as 0",
            "setpoint": {"roll_deg": "deg", "pitch_deg": "deg", "airspeed_mps": "m/s (true airspeed, as "
                         "velocities/vt-fps)"},
            "features": _features(base),
            "history": history,
            "row_order": "oldest first: row history-1 is the current step; after a reset every row "
                         "holds the first observation",
            "flatten": flatten,
            "layout": (f"flat vector of history*N = {shape[0]}: index = row * N + feature (row-major)"
                       if flatten else f"matrix (history, N) = {shape}: rows are time steps, columns features"),
        },
        "normalisation": {
            "vecnormalize": normalizer is not None and bool(getattr(normalizer, "norm_obs", False)),
            "folded_into_model": True,
            "formula": "obs_n = clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs); the exported "
                       "model applies it itself: feed it the observation above",
            **({"mean": mean.tolist(), "inv_std": inv_std.tolist(), "clip_obs": clip}
               if np.isfinite(clip) else {}),
        },
        "action": {
            "range": [-1.0, 1.0],
            "formula": "a clipped to [-1, 1], then command = min + (max - min) * (a + 1) / 2",
            "channels": [{"index": i, "name": c.name, "jsbsim_property": c.property, "min": c.min, "max": c.max}
                         for i, c in enumerate(base.aircraft.channels)],
        },
        "timing": {"control_hz": base.control_hz, "sim_hz": base.sim_hz,
                   "note": "one model call per control step; the action holds until the next"},
        "aircraft": base.aircraft.name,
        "trained_with": source.trained_with(),
    }


# --------------------------------------------------------------------------- latency


def latency_us(runners: Mapping[str, Callable], obs: np.ndarray, steps: int, repeats: int) -> dict:
    """Median microseconds per call of each runner on one observation (batch 1), the runners
    measured in alternation ``repeats`` times so a load change hits them alike."""
    samples = {name: [] for name in runners}
    for name, run in runners.items():  # warm-up: first calls allocate
        for _ in range(20):
            run(obs)
    for _ in range(repeats):
        for name, run in runners.items():
            start = time.perf_counter()
            for _ in range(steps):
                run(obs)
            samples[name].append((time.perf_counter() - start) / steps * 1e6)
    return {name: statistics.median(values) for name, values in samples.items()}


# --------------------------------------------------------------------------- the command


def check(cfg: DictConfig) -> None:
    """Before Hydra starts: the run dir, the checkpoint, the format and its packages, the counts,
    and an output place that holds nothing yet."""
    e = cfg.export
    source = resolve_source(e.run, e.checkpoint)
    for fmt in formats(e.format):
        if fmt == "onnx":
            _need("onnx", "onnxruntime")
    config.require_counts(e, "export", {"parity_obs": False, "latency_steps": False, "latency_repeats": False})
    out = output_dir(source, e.out)
    if out.exists():
        raise ExportError(f"export.out: {out} already exists (nothing is overwritten; remove it or set export.out=DIR)")
    _load_policy(source).close()  # the model loads and fits the run's env


class _Loaded:
    """The run's env and its policy (a PolicyController); ``close()`` closes the env."""

    def __init__(self, source: Source):
        from fwexp.controllers import PolicyController
        from fwexp.envs import make_env

        self.env = make_env(source.env_kwargs())
        try:
            self.policy = PolicyController(source.model_dir / "model.zip", self.env, normalizer=source.normalizer,
                                           trained_with=source.trained_with(), actor="sb3")  # the reference
        except Exception:
            self.env.close()
            raise

    def close(self) -> None:
        self.env.close()


def _load_policy(source: Source) -> _Loaded:
    try:
        return _Loaded(source)
    except ValueError as exc:  # the controller names the file; on this command's line it is export.run
        raise ExportError(f"export.run: {exc}") from None


def _need(*modules: str) -> None:
    import importlib.util

    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise ExportError(f"export.format: ONNX needs {', '.join(missing)} (pip install {' '.join(missing)}), "
                          f"or set export.format=torchscript")


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """Export into ``RUN_DIR/export/<label>`` (or ``export.out``), check parity, time it; the report
    (``export.json``) goes there and into ``out_dir``, the Hydra run dir."""
    import torch as th

    check(cfg)
    e = cfg.export
    source = resolve_source(e.run, e.checkpoint)
    final = output_dir(source, e.out)
    staging = Path(out_dir) / "staging"  # copied into place only once parity holds
    staging.mkdir(parents=True)
    th.set_num_threads(1)  # batch-1 inference, as onboard; the same for every runtime timed
    policy, pid, actor, shape = _prepare(source, staging)
    observations, flights = record_observations(source.env_kwargs(), [policy, pid], int(e.parity_obs), int(e.seed))
    reference = lambda obs: policy.act(obs, None)  # noqa: E731 (what evaluate flies)
    report = {"source": str(source.model_dir), "checkpoint": source.label, "out": str(final),
              "parity": {"observations": len(observations), "flights": flights, "tolerance": PARITY_TOL},
              "files": {LAYOUT_FILE: (staging / LAYOUT_FILE).stat().st_size}}
    runners = {"sb3": reference}
    for fmt in formats(e.format):
        path = staging / MODEL_FILES[fmt]
        WRITERS[fmt](actor, shape, path, (staging / LAYOUT_FILE).read_text())
        runners[fmt] = load_runtime(fmt, path)
        report["parity"][f"{fmt}_max_abs_diff"] = max_abs_difference(reference, runners[fmt], observations)
        report["files"][path.name] = path.stat().st_size
    report["files"]["model.zip (SB3, whole PPO)"] = (source.model_dir / "model.zip").stat().st_size
    _require_parity(report, Path(out_dir), staging)
    batch1 = {name: (lambda o, r=r: r(o[0])) if name == "sb3" else r for name, r in runners.items()}
    report["latency_us"] = latency_us(batch1, observations[:1], int(e.latency_steps), int(e.latency_repeats))
    report["latency_ratio_to_sb3"] = {k: v / report["latency_us"]["sb3"] for k, v in report["latency_us"].items()}
    _publish(report, staging, final, Path(out_dir))
    print(summary_text(report))
    return report


def _prepare(source: Source, staging: Path) -> tuple:
    """(policy controller, PID, exportable actor, observation shape); writes the layout file."""
    from fwexp.controllers import build_controller
    from fwexp.rl.actor import DeterministicActor

    loaded = _load_policy(source)
    try:
        policy, env = loaded.policy, loaded.env
        pid = build_controller({"type": "pid"}, env)
        layout = observation_layout(env, source, policy.normalizer)
        shape = tuple(env.observation_space.shape)
    finally:
        loaded.close()
    (staging / LAYOUT_FILE).write_text(json.dumps(layout, indent=2))
    return policy, pid, DeterministicActor(policy.model.policy, policy.normalizer), shape


def _require_parity(report: dict, out_dir: Path, staging: Path) -> None:
    """ParityError naming the worst format when one is above :data:`PARITY_TOL` (or NaN)."""
    failed = {k: v for k, v in report["parity"].items() if k.endswith("_max_abs_diff") and not v <= PARITY_TOL}
    if failed:
        (out_dir / REPORT_FILE).write_text(json.dumps(report, indent=2))
        worst = max(failed, key=lambda k: float("inf") if failed[k] != failed[k] else failed[k])
        raise ParityError(f"parity: {worst.split('_')[0]} differs from the SB3 policy by {failed[worst]:.3g} "
                          f"> {PARITY_TOL:g} over {report['parity']['observations']} observations; "
                          f"files left in {staging}")


def _publish(report: dict, staging: Path, final: Path, out_dir: Path) -> None:
    """The staged files into ``final`` (a dir that did not exist: nothing of the user's is touched)."""
    (staging / REPORT_FILE).write_text(json.dumps(report, indent=2))
    final.parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(staging, final)  # raises if final appeared meanwhile: never merged into
    shutil.copy2(staging / REPORT_FILE, out_dir / REPORT_FILE)
    shutil.rmtree(staging)


def summary_text(report: Mapping) -> str:
    p = report["parity"]
    lines = [f"exported {report['source']} ({report['checkpoint']}) into {report['out']}",
             f"  parity over {p['observations']} observations from {p['flights']} JSBSim flights "
             f"(max |action difference|, tolerance {p['tolerance']:g}):"]
    lines += [f"    {k.split('_')[0]:12s} {v:.3g}" for k, v in p.items() if k.endswith("_max_abs_diff")]
    lines.append("  latency per step, batch 1, one thread (median):")
    for name, us in report["latency_us"].items():
        lines.append(f"    {name:12s} {us:8.1f} us   x{report['latency_ratio_to_sb3'][name]:.2f} of sb3")
    lines.append("  files: " + ", ".join(f"{n} {b / 1024:.1f} KiB" for n, b in report["files"].items()))
    return "\n".join(lines)
