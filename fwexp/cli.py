"""``python -m fwexp <command> [overrides]``: the one registry of commands and the one wrapper.

Each command (:mod:`fwexp.commands`) is named here with its callables: ``run(cfg, out_dir)``,
``check(cfg, env)`` (raises ``ValueError`` naming the key), and where it has them ``prepare(cfg)``
(adjusts a composed config before both) and ``check_overrides(list)``. Before Hydra starts, the
wrapper composes every configuration the run (or each value of a sweep) will use, checks it
against its schema, builds its env once per distinct env config and hands it to the command's
``check``, so a bad key, value or file ends with one line naming it and exit code 2, before any
run directory is made. Then Hydra runs the command in its run dir on the checked config; ``run``
does not check again. The exit codes follow one rule, :func:`exit_code`.
"""
from __future__ import annotations

import difflib
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import hydra
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Glob
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

from fwexp import config, grid
from fwexp.commands import bench, envelope, evaluate, export, report, train, tune
from fwexp.envs import make_env
from fwexp.errors import RunFailed
from fwexp.resources import CONF_DIR, group_options


@dataclass(frozen=True)
class Command:
    """A command: its help line, schema and callables, and the key of ``run``'s result a sweeper optimises."""

    help: str
    schema: type
    run: Callable[[DictConfig, Path], Any]
    check: Callable[[DictConfig, Any], None]  # (cfg, the env built from it or None)
    prepare: Callable[[DictConfig], None] | None = None  # before check and run (evaluate: a policy's task)
    check_overrides: Callable[[list], None] | None = None  # on the raw overrides, before composing
    metric: str | None = None  # dotted key into run()'s dict, e.g. "success.all"
    word_key: str | None = None  # a bare word right after the command sets this key: `bench train`


S = config.SCHEMAS
COMMANDS: dict[str, Command] = {
    "train": Command("PPO learns an attitude controller (μ shrinking on airspeed; reward=shaped: fixed μ; "
                     "reward=curriculum: the paper's μ curriculum): "
                     "model.zip, policy.yaml, tb/",
                     S["train"], train.run, train.check, check_overrides=train.check_overrides,
                     metric="final.ppo.success.all"),
    "evaluate": Command("fly a controller through a scenario set: metrics.json, episodes.csv, plots",
                        S["evaluate"], evaluate.run, evaluate.check, prepare=evaluate.prepare, metric="success.all"),
    "tune": Command("Optuna tunes the PID gains (target=pid) or PPO (target=ppo): best_pid.yaml, best_ppo.yaml",
                    S["tune"], tune.run, tune.check, metric="best_value"),
    "report": Command("Bøhn-format tables from evaluate runs, beside the published numbers",
                      S["report"], report.run, report.check),
    "bench": Command("speed of the env against raw JSBSim (bench env), of PPO training (bench train), of flying a policy (bench eval)",
                     S["bench"], bench.run, bench.check, word_key="bench.target"),
    "envelope": Command("the pitch range an aircraft holds at each airspeed: envelope.json, envelope.png",
                        S["envelope"], envelope.run, envelope.check),
    "export": Command("a trained policy as ONNX/TorchScript with its observation layout, parity-checked in JSBSim",
                      S["export"], export.run, export.check, word_key="export.run"),
}
USAGE = "usage: python -m fwexp {" + ",".join(COMMANDS) + "} [key=value ...]"
MAX_SWEEP_CHECKS = 64  # a larger sweep is checked on its first values of each key


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        for name, command in COMMANDS.items():
            print(f"  {name:10s} {command.help}")
        return 0
    name, overrides = argv[0], argv[1:]
    if name not in COMMANDS:
        return fail(f"unknown command '{name}' (allowed: {', '.join(COMMANDS)})")
    try:
        overrides = grid.expand(name, expand_override_files(_word_as_override(name, overrides)))
        overrides = [_one_as_list(o, COMMANDS[name].schema) for o in overrides]
    except ValueError as exc:
        return fail(f"{name}: {exc}")
    # Overrides are key=value (or ~key); everything else is a Hydra flag or a flag's value (--cfg job).
    settings = [a for a in overrides if "=" in a and not a.startswith("-") or a.startswith("~")]
    sys.stdout = _QuietOnBrokenPipe(sys.stdout)  # `fwexp evaluate | head -1` still writes every file
    multirun = bool({"-m", "--multirun"} & set(overrides))
    runs = not {"-h", "--help", "--hydra-help"} & set(overrides)  # help composes the config and runs nothing
    try:
        precheck(name, settings, multirun=multirun, validated=runs)
    except Exception as exc:  # one line, whatever layer raised it
        return fail(f"{name}: {one_line(exc)}")
    if multirun:  # the flag first: Hydra's parser takes the overrides as one run of arguments
        overrides = ["-m", *(o for o in overrides if o not in ("-m", "--multirun")), *_cell_names(settings)]
    return _run_hydra(name, overrides)


def _cell_names(settings: list[str]) -> list[str]:
    """A multirun cell's dir is named by its swept values only (``reward=curriculum,seed=1``,
    conf/paths/default.yaml): the keys set alike in every cell are left out of the name."""
    exclude = "hydra.job.config.override_dirname.exclude_keys"
    if any(s.startswith(exclude) for s in settings):
        return []
    parsed = OverridesParser.create().parse_overrides(settings)
    fixed = [o.key_or_group for o in parsed if not o.is_sweep_override() and not o.is_hydra_override()]
    return [f"{exclude}=[{','.join(fixed)}]"] if fixed else []


def _word_as_override(name: str, overrides: list[str]) -> list[str]:
    """``bench train ...`` is ``bench bench.target=train ...``: a plain word (not key=value, a
    flag or ~key) as the first argument sets the command's ``word_key``; where it has none, the
    word is refused in one line rather than by Hydra's grammar."""
    if not overrides or overrides[0].startswith(("-", "~", "+")) or "=" in overrides[0]:
        return overrides
    key = COMMANDS[name].word_key
    if key is None:
        raise ValueError(f"unexpected argument '{overrides[0]}' (overrides are key=value)")
    return [f"{key}={overrides[0]}", *overrides[1:]]


def _one_as_list(override: str, schema: type) -> str:
    """``runs=DIR`` is ``runs=[DIR]``: a key the schema types as a list of names, given one name
    (not a sweep), gets it as a one-element list; every other argument is returned as it is."""
    key, eq, value = override.partition("=")
    if not eq or override.startswith(("-", "+", "~")) or value.lstrip().startswith("["):
        return override
    try:
        parsed = OverridesParser.create().parse_override(override)
    except Exception:  # Hydra's grammar names the fault later
        return override
    if parsed.is_sweep_override() or not isinstance(parsed.value(), str):
        return override
    node = OmegaConf.structured(schema)
    for part in key.split("."):
        node = node._get_node(part) if hasattr(node, "_get_node") and part in node.keys() else None
    is_names = isinstance(node, ListConfig) and node._metadata.element_type is str
    return f"{key}=[{value}]" if is_names else override


OVERRIDES_FILE = "overrides_file"


def expand_override_files(overrides: list[str]) -> list[str]:
    """``overrides_file=PATH`` stands for the ``overrides`` list of that YAML file, in its place
    (``tune target=ppo`` writes ``best_ppo.yaml`` so): later arguments still override it, and
    the run's ``.hydra/overrides.yaml`` records what it stood for."""
    out = []
    for o in overrides:
        key, _, value = o.partition("=")
        if key != OVERRIDES_FILE:
            out.append(o)
            continue
        path = Path(value).expanduser()
        try:
            listed = (yaml.safe_load(path.read_text()) or {}).get("overrides")
        except (OSError, yaml.YAMLError, AttributeError) as exc:
            raise ValueError(f"{OVERRIDES_FILE}: cannot read {path} ({one_line(exc)})") from None
        if not (isinstance(listed, list) and all(isinstance(x, str) and "=" in x for x in listed)):
            raise ValueError(f"{OVERRIDES_FILE}: {path} has no 'overrides' list of key=value strings")
        out.extend(listed)
    return out


# --------------------------------------------------------------------------- the precheck


def compose_config(name: str, overrides=()):
    """The composed config of command ``name`` as the CLI would build it (tests, notebooks)."""
    return config.compose(name, overrides)


def precheck(name: str, overrides: list[str], multirun: bool = False, validated: bool = True) -> None:
    """Compose and validate every configuration a run (or each value of a sweep) will use;
    ``validated=False`` (``--help``) only composes it, so a key a run needs may be left unset."""
    command = COMMANDS[name]
    envs: dict[str, Any] = {}  # one env per distinct env config: a sweep over seeds builds one
    config.register()
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name=name):
            for i, variant in enumerate(_variants(overrides, multirun)):
                _check_group_options(variant)
                _check_added_keys(variant, command.schema)
                if command.check_overrides is not None:
                    command.check_overrides(variant)
                try:
                    cfg = compose(config_name=name, overrides=variant)
                except Exception as exc:
                    hint = _did_you_mean(exc, name, variant)
                    if hint is None:
                        raise
                    raise config.ConfigError(f"{one_line(exc)}; did you mean `{hint}`?") from None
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
    if typed is None:
        return None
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
    groups = _group_names() - {"hydra"}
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
    tree = OmegaConf.structured(schema)
    for o in overrides:
        if not o.startswith("+") or o.startswith("++"):
            continue
        key = o.lstrip("+").partition("=")[0]
        if key.startswith("hydra.") or key in _group_names():  # +experiment=paper adds a group option
            continue
        node = tree
        parts = key.split(".")
        for i, part in enumerate(parts):
            if part not in node.keys():
                known = [str(k) for k in node.keys()]
                close = difflib.get_close_matches(part, known, n=1)
                hint = f"did you mean `{'.'.join(parts[:i] + close + parts[i + 1:])}`?" if close else "misspelt?"
                raise config.ConfigError(f"{key}: unknown key '{part}' ({hint} known here: {', '.join(known)})")
            child = node._get_node(part)
            if not isinstance(child, DictConfig):
                break  # a leaf, or a node the schema leaves open: what lies below is free
            node = child


def _group_names() -> set[str]:
    """The config groups of ``conf/`` (its folders)."""
    return {p.name for p in CONF_DIR.iterdir() if p.is_dir()}


# --------------------------------------------------------------------------- running


def _run_hydra(name: str, overrides: list[str]) -> int:
    config.register()
    if {"-h", "--help"} & set(overrides):
        print(f"fwexp {name}: {COMMANDS[name].help}")
    sys.argv = [f"fwexp {name}", *overrides]
    app = hydra.main(config_path=str(CONF_DIR), config_name=name, version_base="1.3")(_task(name))
    app()
    return 0


def _task(name: str):
    """The Hydra task of command ``name``: ``run(cfg, run_dir)`` on the checked config, the exit
    code of :func:`exit_code`, the sweep metric."""
    command = COMMANDS[name]

    def task(cfg):
        try:
            if command.prepare is not None:
                command.prepare(cfg)
            result = command.run(cfg, Path(HydraConfig.get().runtime.output_dir))
        except (ValueError, OSError, RunFailed) as exc:
            fail(f"{name}: {one_line(exc)}")
            raise SystemExit(exit_code(exc)) from None
        code = exit_code(result=result)
        if code:
            raise SystemExit(code)
        return _metric(result, command.metric)

    task.__name__ = name
    task.__module__ = f"fwexp.commands.{name}"  # Hydra names the job (outputs/<command>/..., --help) after it
    return task


def exit_code(exc: BaseException | None = None, result: Any = None) -> int:
    """The one exit-code rule: 2 for bad input (``ValueError``, ``OSError``: a key or file named in
    one line), a failed run's own code (:class:`fwexp.errors.RunFailed`: 1), a run stopped on
    purpose or partly failed by the ``exit_code`` of its result (130/143 for a signal, 1 for a
    failed tuning worker), else 0."""
    if isinstance(exc, RunFailed):
        return int(exc.exit_code)
    if isinstance(exc, (ValueError, OSError)):
        return 2
    return int(result.get("exit_code") or 0) if isinstance(result, dict) else 0


def _metric(result: Any, key: str | None) -> Any:
    """The value a sweeper optimises (``optimized_metric``), or the whole result when none."""
    if key is None or not isinstance(result, dict):
        return result
    value: Any = result
    for part in key.split("."):
        value = value.get(part) if isinstance(value, dict) else None
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else result


def one_line(exc: BaseException) -> str:
    """The most specific message of an exception chain, with OmegaConf's full_key kept."""
    while exc.__cause__ is not None and str(exc.__cause__):
        exc = exc.__cause__
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    key = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("full_key:")), None)
    head = lines[0] if lines else type(exc).__name__
    return f"{key}: {head}" if key and key not in head else head


def fail(message: str) -> int:
    print(f"fwexp: error: {message}", file=sys.stderr)
    return 2


class _QuietOnBrokenPipe:
    """stdout that goes quiet when its reader has gone (``| head``) instead of raising."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._silence()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._silence()

    def _silence(self) -> None:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self._stream.fileno())  # later writes and the exit flush go nowhere
        os.close(devnull)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)
