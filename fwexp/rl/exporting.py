"""The export machinery of ``python -m fwexp export``: the deterministic actor as ONNX and
TorchScript, the runtimes that load them, the parity check against the SB3 policy on
observations flown in JSBSim, the observation layout (``obs_layout.json``, docs/EXPORT.md)
and the latency of one step.
"""
from __future__ import annotations

import json
import shutil
import statistics
import time
import warnings
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import torch as th

from fwexp.envs import make_env
from fwexp.envs.channels import ERROR_KEYS
from fwexp.envs.observation import AVG_KEYS, ENVELOPE_KEY, INT_KEYS
from fwexp.errors import RunFailed
from fwexp.eval.rollout import wind_seed
from fwexp.nets.actor import DeterministicActor, normalisation  # noqa: F401 (DeterministicActor: what is exported)
from fwexp.sim import properties

PARITY_TOL = 1e-5        # max |action difference| accepted between the export and the SB3 policy
ONNX_OPSET = 17
LAYOUT_FILE = "obs_layout.json"
LAYOUT_KEY = "fwexp_obs_layout"  # the ONNX metadata entry holding the same JSON: the layout travels with the model
REPORT_FILE = "export.json"
MODEL_FILES = {"onnx": "policy.onnx", "torchscript": "policy.pt"}
FLIGHT_STEPS = 250       # steps per parity flight at most: a few flights, each from its own start


class ParityError(RunFailed):
    """The exported model does not reproduce the SB3 policy: exit 1 (the run itself failed)."""


def write_onnx(actor, obs_shape: tuple, path: Path, layout: str) -> None:
    """The actor as ONNX (opset :data:`ONNX_OPSET`), input ``obs`` (batch, *obs_shape), output ``action``;
    the layout JSON rides along as the metadata entry :data:`LAYOUT_KEY`."""
    example = th.zeros((1, *obs_shape), dtype=th.float32)
    with warnings.catch_warnings():  # the TorchScript-based exporter is deprecated; it needs no onnxscript
        warnings.simplefilter("ignore")
        th.onnx.export(actor, (example,), str(path), dynamo=False, input_names=["obs"], output_names=["action"],
                       dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}}, opset_version=ONNX_OPSET)
    import onnx  # late: optional (pip install onnx onnxruntime), 1 s to import; only an ONNX export needs it

    model = onnx.load(str(path))
    entry = model.metadata_props.add()
    entry.key, entry.value = LAYOUT_KEY, layout
    onnx.checker.check_model(model)
    onnx.save(model, str(path))


def write_torchscript(actor, obs_shape: tuple, path: Path, layout: str) -> None:
    """The actor scripted (no tracing: nothing depends on an example's batch size), with the layout
    JSON as the extra file :data:`LAYOUT_FILE` of the archive."""
    with warnings.catch_warnings():  # TorchScript is deprecated in torch 2.x, and still what libtorch (C++) loads
        warnings.simplefilter("ignore", DeprecationWarning)
        th.jit.save(th.jit.script(actor), str(path), _extra_files={LAYOUT_FILE: layout})


WRITERS = {"onnx": write_onnx, "torchscript": write_torchscript}


def load_runtime(fmt: str, path: Path) -> Callable[[np.ndarray], np.ndarray]:
    """A function batch of observations -> actions running the exported file as a flight computer
    would: ONNX Runtime (one thread) or ``torch.jit.load``."""
    if fmt == "onnx":
        import onnxruntime as ort  # late: optional, as onnx above

        options = ort.SessionOptions()
        options.intra_op_num_threads, options.inter_op_num_threads = 1, 1
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        return lambda obs: session.run(None, {"obs": obs})[0]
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


STATE_UNITS = {"deg": "deg", "dps": "deg/s", "mps": "m/s", "m": "m", "degs": "deg s"}


def _unit(name: str) -> str:
    if name.startswith("action_") or name == ENVELOPE_KEY:
        return "1 (normalised)"
    return STATE_UNITS[name.rsplit("_", 1)[-1]]


def _feature_source(name: str) -> dict:
    """Where a flight computer takes a feature's raw value from, in the unit of its name."""
    state = {p.name: p for p in properties.STATE}
    if name in state:
        p = state[name]
        return {"kind": "state", "jsbsim_property": p.path, "factor": p.scale,
                "meaning": f"{name} = {p.path} * factor"}
    memory = _memory_source(name)
    if memory:
        return memory
    if name == ENVELOPE_KEY:
        return {"kind": "setpoint_in_envelope", "meaning": "where the setpoint's pitch lies in the pitch range the "
                "wings-level envelope holds at its airspeed: -1 the glide at idle, 1 the climb at full throttle "
                "(fwexp.envs.observation.envelope_position)"}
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


def _memory_source(name: str) -> dict | None:
    """An error's mean or integral (fwexp.envs.observation): the recursion a flight computer runs."""
    for key, kind, meaning in (
            (AVG_KEYS, "error_mean", "m += (dt / error_avg_s) * (e - m) each control step, m = e at the first step"),
            (INT_KEYS, "error_integral", "i = clip(i + e * dt, -bound, bound) each control step after the first, "
                                         "i = 0 at the first; bound = the clip below")):
        if name in key:
            return {"kind": kind, "of": ERROR_KEYS[key.index(name)], "meaning": meaning}
    return None


def _features(base) -> list[dict]:
    """The observation's columns in order: name, unit, clip, center, scale and raw source."""
    return [{"index": i, "name": name, "unit": _unit(name), "clip": [spec.lo, spec.hi], "center": spec.center,
             "scale": spec.scale, "source": _feature_source(name)}
            for i, (name, spec) in enumerate(zip(base.feature_names, base.observation.specs))]


def observation_layout(env, source, normalizer) -> dict:
    """Everything needed to build the observation and apply the action outside fwexp.

    :param source: what is exported: its ``model_dir``, ``label`` and ``trained_with()``
        (:class:`fwexp.commands.export.Source`).
    """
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


def require_parity(report: dict, out_dir: Path, staging: Path) -> None:
    """ParityError naming the worst format when one is above :data:`PARITY_TOL` (or NaN)."""
    failed = {k: v for k, v in report["parity"].items() if k.endswith("_max_abs_diff") and not v <= PARITY_TOL}
    if failed:
        (out_dir / REPORT_FILE).write_text(json.dumps(report, indent=2))
        worst = max(failed, key=lambda k: float("inf") if failed[k] != failed[k] else failed[k])
        raise ParityError(f"parity: {worst.split('_')[0]} differs from the SB3 policy by {failed[worst]:.3g} "
                          f"> {PARITY_TOL:g} over {report['parity']['observations']} observations; "
                          f"files left in {staging}")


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


def publish(report: dict, staging: Path, final: Path, out_dir: Path) -> None:
    """The staged files into ``final`` (a dir that did not exist: nothing of the user's is touched)."""
    (staging / REPORT_FILE).write_text(json.dumps(report, indent=2))
    final.parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(staging, final)  # raises if final appeared meanwhile: never merged into
    shutil.copy2(staging / REPORT_FILE, out_dir / REPORT_FILE)
    shutil.rmtree(staging)


