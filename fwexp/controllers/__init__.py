"""Controllers that fly :class:`fwexp.envs.AttitudeEnv`: the PID autopilot and trained policies.

``build_controller(cfg, env)`` turns a ``conf/controller/*.yaml`` (plain data with a
``type``) into a :class:`Controller`; ``fwexp evaluate`` calls it in each worker.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

import yaml

from fwexp.controllers.base import Controller
from fwexp.envs.factory import deep_merge, plain
from fwexp.controllers.pid import PIDController, PIDGains
from fwexp.controllers.policy import PolicyController

# type -> from_config(cfg, env); one entry per conf/controller option kind
CONTROLLER_TYPES: dict[str, Callable[[Mapping, Any], Controller]] = {
    "pid": PIDController.from_config,
    "ppo": PolicyController.from_config,
}


def build_controller(cfg: Mapping, env) -> Controller:
    """The controller a config describes, for ``env``; ValueError naming the allowed types otherwise."""
    cfg = plain(cfg)
    path = cfg.pop("file", None)
    if isinstance(path, str) and not path.strip():  # `controller.file=` typed with no path: never the default controller
        raise ValueError("controller.file: empty (give the path of a controller file, e.g. RUN/policy.yaml)")
    if path:
        cfg = deep_merge(cfg, load_file(path))
    kind = cfg.get("type")
    if kind not in CONTROLLER_TYPES:
        raise ValueError(f"controller.type: unknown '{kind}' (allowed: {', '.join(CONTROLLER_TYPES)})")
    return CONTROLLER_TYPES[kind](cfg, env)


def load_file(path, key: str = "controller.file") -> dict:
    """A controller config written by a tool (``tune``'s best_pid.yaml, ``train``'s policy.yaml) or
    by hand, its relative file paths made the file's own; ValueError or FileNotFoundError naming
    ``key`` (the setting that gave ``path``) and the file when it is not one."""
    if Path(path).suffix == ".json":  # an export's report: the policy.yaml written beside it flies it
        path = _export_controller(Path(path).expanduser(), key)
    try:
        with open(Path(path).expanduser(), encoding="utf-8") as f:
            data = yaml.safe_load(f)
    except OSError as exc:
        raise FileNotFoundError(f"{key}: cannot read {path} ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{key}: {path} is not a text file") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{key}: {path} is not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{key}: {path} must hold a mapping of controller keys")
    data.pop("file", None)
    for key in FILE_KEYS:  # a relative path in a file is the file's own: a run dir can be moved
        if isinstance(data.get(key), str) and not Path(data[key]).expanduser().is_absolute():
            data[key] = str(Path(path).expanduser().parent / data[key])
    return data


FILE_KEYS = ("checkpoint", "vecnormalize")  # the keys of a controller file that name other files
EXPORT_CONTROLLER = "policy.yaml"  # what `fwexp export` writes beside its export.json and policy.onnx


def _export_controller(report: Path, key: str) -> Path:
    """The controller file of an export, given its ``export.json``; ValueError naming ``key`` otherwise."""
    controller = report.with_name(EXPORT_CONTROLLER)
    if not report.is_file():
        raise FileNotFoundError(f"{key}: no such file {report}")
    if not controller.is_file():
        raise ValueError(f"{key}: {report} is not an ONNX export of fwexp (no {EXPORT_CONTROLLER} beside it; "
                         f"export with export.format=onnx or both)")
    return controller


__all__ = ["Controller", "PIDController", "PIDGains", "PolicyController", "build_controller", "load_file",
           "CONTROLLER_TYPES"]
