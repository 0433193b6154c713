"""The precheck: before Hydra starts, compose every configuration a run (or each value of a
sweep) will use, check it against its schema, build its env once per distinct env config and
hand it to the command's ``check``, so that a bad key, value or file ends with one line naming
it and exit code 2 before any run directory is made. ``run`` does not check again.
"""
from __future__ import annotations

import difflib
import json
import os
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Glob
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

from fwexp import config, schemas
from fwexp.commands import COMMANDS
from fwexp.envs import make_env
from fwexp.errors import one_line
from fwexp.overrides import key_types
from fwexp.resources import CONF_DIR, group_options

MAX_SWEEP_CHECKS = 64  # a larger sweep is checked on its first values of each key


def precheck(name: str, overrides: list[str], multirun: bool = False, validated: bool = True) -> None:
    """Compose and validate every configuration a run (or each value of a sweep) will use;
    ``validated=False`` (``--help``) only composes it, so a key a run needs may be left unset."""
    command = COMMANDS[name]
    envs: dict[str, Any] = {}  # one env per distinct env config: a sweep over seeds builds one
    schemas.register()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name=name):
            for i, variant in enumerate(_variants(overrides, multirun)):
                _check_group_options(variant)
                _check_added_keys(variant, command.schema)
                if command.check_overrides is not None:
                    command.check_overrides(variant)
                cfg = _compose(name, variant)
                if validated:
                    validate(cfg, name, envs)
                    if i == 0:  # every variant of a sweep writes under the same dir
                        check_output_dir(compose(config_name=name, overrides=variant, return_hydra_config=True), multirun)
    finally:
        for env in envs.values():
            env.close()


def check_output_dir(cfg, multirun: bool = False) -> None:
    """The run dir (``hydra.sweep.dir`` for a sweep) can be made where it is asked for: the
    nearest folder of it that exists is a writable folder. Hydra itself would fail with a trace
    after the run had begun."""
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    target = Path(str(OmegaConf.select(cfg, key))).expanduser().absolute()
    existing = next(p for p in (target, *target.parents) if p.exists())
    if not existing.is_dir():
        raise config.ConfigError(f"{key}: cannot make {target} ({existing} is a file, not a folder)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise config.ConfigError(f"{key}: cannot make {target} ({existing} is not writable)")


def _compose(name: str, overrides: list[str]) -> DictConfig:
    try:
        return compose(config_name=name, overrides=overrides)
    except Exception as exc:
        hint = _did_you_mean(exc, name, overrides)
        if hint is None:
            raise
        raise config.ConfigError(f"{one_line(exc)}; did you mean `{hint}`?") from None


def _did_you_mean(exc: BaseException, name: str, overrides: list[str]) -> str | None:
    """The known key nearest a mistyped one (``eval.episode=5``: ``eval.episodes``), or None.
    Only on a failed compose: the config is composed again without the mistyped override."""
    while exc.__cause__ is not None and not isinstance(exc, (ConfigKeyError, ConfigAttributeError)):
        exc = exc.__cause__
    if not isinstance(exc, (ConfigKeyError, ConfigAttributeError)):  # a bad value, not an unknown key
        return None
    full_key = str(getattr(exc, "full_key", None) or "")
    keys = [o.lstrip("+~").partition("=")[0] for o in overrides]
    typed = next((k for k in keys if full_key and (k == full_key or k.startswith(full_key + "."))), None)
    if typed is None:  # a map given whole (`policy.lowpass_s={aileron: 0.03}`) merges into the one the config holds
        whole = next((k for k in keys if full_key.startswith(k + ".")), None)
        return None if whole is None else f"+{full_key}=<value>"
    parent, _, leaf = full_key.rpartition(".")
    try:
        cfg = compose(config_name=name, overrides=[o for o, k in zip(overrides, keys) if k != typed])
    except Exception:  # something else is wrong too: Hydra's own message, then
        return None
    node = OmegaConf.select(cfg, parent) if parent else cfg
    close = difflib.get_close_matches(leaf, [str(k) for k in node.keys()], n=1) if isinstance(node, DictConfig) else []
    return f"{parent}.{close[0]}".lstrip(".") + typed[len(full_key):] if close and close[0] != leaf else None


def validate(cfg, name: str, envs: dict | None = None) -> None:
    """Shared rules over the whole tree, then the env (built once per distinct env config in
    ``envs``: its constructor names the key of any bad value), then the command's own ``check``
    with that env (which builds what else the run will build)."""
    command, own = COMMANDS[name], envs is None
    envs = {} if own else envs
    try:
        if command.prepare is not None:
            command.prepare(cfg)
        config.check_numbers(cfg)
        command.check(cfg, _env(cfg, envs) if "task" in cfg else None)
    except (ValueError, OSError) as exc:
        raise config.ConfigError(str(exc)) from exc
    finally:
        if own:
            for env in envs.values():
                env.close()


def _env(cfg, envs: dict):
    kwargs = config.env_kwargs(cfg)
    key = json.dumps(kwargs, sort_keys=True, default=str)
    if key not in envs:
        try:
            envs[key] = make_env(kwargs)
        except ValueError as exc:
            raise config.ConfigError(_task_key(str(exc), kwargs)) from None  # one_line reads causes first
    return envs[key]


def _task_key(message: str, kwargs: dict) -> str:
    """The env names its arguments (``control_hz ...``); on the CLI they are ``task.control_hz``."""
    head = message.split(" ", 1)[0].split(".", 1)[0].split("[", 1)[0].rstrip(":")
    task_keys = set(kwargs) - {"aircraft", "wind", "reward"}
    return f"task.{message}" if head in task_keys else message


def _variants(overrides: list[str], multirun: bool) -> list[list[str]]:
    """The plain override lists to check: all first values, then each sweep value in turn."""
    if not multirun:
        return [overrides]
    parsed = OverridesParser.create().parse_overrides(overrides)
    values = [[f"{o.get_key_element()}={v}" for v in _sweep_values(o)] if o.is_sweep_override()
              else [o.input_line] for o in parsed]
    first = [v[0] for v in values]
    variants = [first]
    for i, options in enumerate(values):
        for option in options[1:]:
            if len(variants) < MAX_SWEEP_CHECKS:
                variants.append(first[:i] + [option] + first[i + 1:])
    return variants


def _sweep_values(override) -> list[str]:
    """The values of one sweep override; ``group=glob(*)`` over the group's options, as Hydra expands it."""
    if isinstance(override.value(), Glob):
        return override.value().filter(group_options(override.get_key_element().lstrip("+~")))
    return list(override.sweep_string_iterator())


def _check_group_options(overrides: list[str]) -> None:
    if any(o.startswith("hydra.searchpath") for o in overrides):
        return  # a user's own config dir may add options: Hydra itself names a missing one
    groups = group_names() - {"hydra"}
    for o in overrides:
        key, _, value = o.lstrip("+~").partition("=")
        value = _unquoted(value)
        if key in groups and value:
            options = group_options(key)
            if value not in options:
                raise config.ConfigError(f"unknown {key} '{value}' (allowed: {', '.join(options)})")


def _unquoted(value: str) -> str:
    """``'paper'`` as Hydra reads it (grids write their string values quoted)."""
    quoted = len(value) >= 2 and value[0] == value[-1] and value[0] in "'\""
    return value[1:-1] if quoted else value


def _check_added_keys(overrides: list[str], schema: type) -> None:
    """``+eval.episods=3`` would add a key nobody reads: refuse keys the schema does not know,
    down to the first node the schema leaves open (``wind``, ``controller``, ...)."""
    for o in overrides:
        if not o.startswith("+") or o.startswith("++"):
            continue
        key = o.lstrip("+").partition("=")[0]
        if key.startswith("hydra.") or key in group_names():  # +experiment=paper adds a group option
            continue
        try:
            key_types(schema, key)
        except KeyError as exc:
            part, known, i = exc.args
            parts = key.split(".")
            close = difflib.get_close_matches(part, known, n=1)
            hint = f"did you mean `{'.'.join(parts[:i] + close + parts[i + 1:])}`?" if close else "misspelt?"
            raise config.ConfigError(f"{key}: unknown key '{part}' ({hint} known here: {', '.join(known)})") from None


def group_names() -> set[str]:
    """The config groups of ``conf/`` (its folders)."""
    return {p.name for p in CONF_DIR.iterdir() if p.is_dir()}
