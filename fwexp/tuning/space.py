"""Search spaces (``sweeps/*.yaml``) as data, and the one converter of a trial's parameters.

Each entry of ``params`` names a dotted config key and a distribution. Optuna samples a
well-conditioned proxy; :func:`values` turns the stored proxies back into config values, for
a new trial and for any stored one alike:

==============================  =======================  ==================================
entry                            Optuna parameter         config value
==============================  =======================  ==================================
``{low, high[, log]}``           ``KEY`` (float)          the float
``{int: [low, high]}``           ``KEY`` (int)            the int
``{choices: [...]}``             ``KEY`` (categorical)    the choice
``{pow2: [lo, hi]}``             ``log2(KEY)`` (int)      ``2 ** exponent``
``{one_minus: {low, high}}``     ``1-KEY`` (log float)    ``1 - proxy`` (γ, λ near 1)
``{named: {name: value, ...}}``  ``KEY`` (categorical)    the value of the name (net sizes)
==============================  =======================  ==================================
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import yaml
from omegaconf import OmegaConf

from fwexp.tuning import TuneError

from fwexp.resources import data_file

KINDS = ("choices", "int", "pow2", "one_minus", "named")


class SpaceError(TuneError):
    pass


def load_sweep(path: str | Path) -> dict:
    """The whole sweeps file, its ``params`` checked; one line naming the fault otherwise."""
    path = data_file(path)
    try:
        sweep = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise SpaceError(f"tune.space: cannot read {path} ({exc})") from None
    params = sweep.get("params") if isinstance(sweep, dict) else None
    if not isinstance(params, dict) or not params:
        raise SpaceError(f"tune.space: {path} has no 'params' mapping")
    for key, spec in params.items():
        _check_spec(key, spec, path)
    return sweep


def _check_spec(key: str, spec: Any, path: Path) -> None:
    kind = kind_of(spec)
    if kind == "choices" or kind == "named":
        options = spec[kind]
        if not (isinstance(options, (list, dict)) and options):
            raise SpaceError(f"{path}: {key}: '{kind}' needs a non-empty {'list' if kind == 'choices' else 'mapping'}")
        return
    if kind in ("int", "pow2"):
        bounds = spec[kind]
        if not (isinstance(bounds, list) and len(bounds) == 2 and all(isinstance(b, int) for b in bounds)
                and bounds[0] < bounds[1]):
            raise SpaceError(f"{path}: {key}: '{kind}' needs two integers [low, high], low < high (got {bounds})")
        return
    rng = spec["one_minus"] if kind == "one_minus" else spec
    if not (isinstance(rng, dict) and {"low", "high"} <= set(rng)):
        raise SpaceError(f"{path}: {key}: needs {{low, high[, log]}}, {{choices: [...]}} or one of "
                         f"{', '.join(k for k in KINDS if k != 'choices')}")
    low, high = rng["low"], rng["high"]
    if not (isinstance(low, (int, float)) and isinstance(high, (int, float)) and low < high):
        raise SpaceError(f"{path}: {key}: needs numbers low < high (got {low}, {high})")
    if (rng.get("log") or kind == "one_minus") and low <= 0:
        raise SpaceError(f"{path}: {key}: a log range needs low > 0 (got {low})")


def kind_of(spec: Any) -> str:
    """``float`` or the one kind key (``choices``, ``pow2``, ...) an entry carries."""
    kinds = [k for k in KINDS if isinstance(spec, dict) and k in spec]
    return kinds[0] if len(kinds) == 1 else "float"


def param_name(key: str, spec: Mapping) -> str:
    """The Optuna parameter's name: the key, or the proxy it samples (``log2(...)``, ``1-...``)."""
    kind = kind_of(spec)
    return {"pow2": f"log2({key})", "one_minus": f"1-{key}"}.get(kind, key)


def suggest(trial, key: str, spec: Mapping) -> Any:
    """Sample one entry's proxy from ``trial``; returns the proxy (as stored in the study)."""
    name, kind = param_name(key, spec), kind_of(spec)
    if kind == "choices":
        return trial.suggest_categorical(name, spec["choices"])
    if kind == "named":
        return trial.suggest_categorical(name, list(spec["named"]))
    if kind in ("int", "pow2"):
        return trial.suggest_int(name, *spec[kind])
    if kind == "one_minus":
        return trial.suggest_float(name, float(spec["one_minus"]["low"]), float(spec["one_minus"]["high"]), log=True)
    return trial.suggest_float(name, float(spec["low"]), float(spec["high"]), log=bool(spec.get("log", False)))


def suggest_all(trial, params: Mapping[str, Mapping]) -> dict:
    """Every entry sampled: ``{parameter name: proxy}``."""
    return {param_name(k, s): suggest(trial, k, s) for k, s in params.items()}


def values(params: Mapping[str, Mapping], proxies: Mapping[str, Any]) -> dict:
    """The converter: ``{config key: value}`` from a trial's stored parameters."""
    out = {}
    for key, spec in params.items():
        proxy, kind = proxies[param_name(key, spec)], kind_of(spec)
        if kind == "pow2":
            out[key] = 2 ** int(proxy)
        elif kind == "one_minus":
            out[key] = 1.0 - float(proxy)
        elif kind == "named":
            out[key] = spec["named"][proxy]
        else:
            out[key] = proxy
    return out


def proxies_of(params: Mapping[str, Mapping], current: Mapping[str, Any]) -> dict:
    """The inverse of :func:`values` for the starting config (enqueued as trial 0), or a
    one-line error naming the key whose current value the space cannot express."""
    out = {}
    for key, spec in params.items():
        value, kind, name = current[key], kind_of(spec), param_name(key, spec)
        if kind == "pow2":
            exponent = math.log2(value) if isinstance(value, int) and value > 0 else math.nan
            if not exponent.is_integer():
                raise SpaceError(f"tune.space: {key}: the current value {value} is not a power of two")
            out[name] = int(exponent)
        elif kind == "one_minus":
            out[name] = 1.0 - float(value)
        elif kind == "named":
            names = [n for n, v in spec["named"].items() if v == value]
            if not names:
                raise SpaceError(f"tune.space: {key}: the current value {value} is none of {list(spec['named'])}")
            out[name] = names[0]
        else:
            out[name] = value
    return out


def check_contains(params: Mapping[str, Mapping], proxies: Mapping[str, Any]) -> None:
    """The starting trial must lie inside the space: Optuna refuses to copy (retry) a trial whose
    parameters its distributions do not contain, and TPE would learn from a point it cannot draw."""
    for key, spec in params.items():
        name, kind = param_name(key, spec), kind_of(spec)
        proxy = proxies[name]
        if kind in ("choices", "named"):
            inside = proxy in (spec[kind] if kind == "choices" else list(spec[kind]))
            bounds = spec[kind] if kind == "choices" else list(spec[kind])
        else:
            low, high = spec[kind] if kind in ("int", "pow2") else (
                (spec["one_minus"]["low"], spec["one_minus"]["high"]) if kind == "one_minus" else (spec["low"], spec["high"]))
            inside, bounds = low <= proxy <= high, [low, high]
        if not inside:
            raise SpaceError(f"tune.space: {name}: the starting value {proxy} lies outside {bounds} "
                             f"(trial 0 is the starting config: widen the range or change the start)")


def overrides(config_values: Mapping[str, Any]) -> list[str]:
    """Hydra command-line overrides (``key=value``) setting each config key."""
    return [f"{key}={hydra_value(value)}" for key, value in config_values.items()]


def hydra_value(value: Any) -> str:
    """A value in Hydra's override grammar; floats by ``repr``, so they read back bit for bit."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if not math.isfinite(value):
            raise SpaceError(f"tune: a non-finite value {value} cannot be an override")
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(hydra_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ",".join(f"{k}:{hydra_value(v)}" for k, v in value.items()) + "}"
    return "'" + str(value).replace("\\", "\\\\").replace("'", "\\'") + "'"


_ABSENT = object()


def has_key(cfg, key: str) -> bool:
    """Whether the dotted ``key`` exists in ``cfg`` (a DictConfig), whatever its value (None too)."""
    return OmegaConf.select(cfg, key, default=_ABSENT) is not _ABSENT
