"""``python -m fwexp <command> [overrides]``: the one wrapper around the commands of
:data:`fwexp.commands.COMMANDS`.

The arguments become plain Hydra overrides (:mod:`fwexp.overrides`), the precheck composes and
checks every configuration the run will use (:mod:`fwexp.precheck`: a bad key, value or file
ends with one line naming it and exit code 2, before any run directory is made), then Hydra
runs the command's ``run(cfg, run_dir)`` in its run dir on the checked config. The exit codes
follow one rule, :func:`exit_code`.
"""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig

from fwexp import config, grid, overrides as sugar, schemas
from fwexp.commands import COMMANDS
from fwexp.errors import RunFailed, one_line
from fwexp.precheck import precheck, validate  # noqa: F401  (validate: the API tests and notebooks use)
from fwexp.resources import CONF_DIR

USAGE = "usage: python -m fwexp {" + ",".join(COMMANDS) + "} [key=value ...]"

# At import, not only in main(): a launcher's worker process (submitit) unpickles the Hydra task,
# which imports this module, and resolves hydra.sweep.subdir (conf/paths/default.yaml) before running it.
grid.register_resolver()

compose_config = config.compose  # the composed config of a command as the CLI builds it (tests, notebooks)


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
        overrides = sugar.expand(name, overrides)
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
        overrides = ["-m", *(o for o in overrides if o not in ("-m", "--multirun")), *sugar.cell_names(settings)]
    return _run_hydra(name, overrides)


def _run_hydra(name: str, overrides: list[str]) -> int:
    schemas.register()
    if {"-h", "--help"} & set(overrides):
        print(f"fwexp {name}: {COMMANDS[name].help}")
    # hydra.main reads its arguments from sys.argv only (no public API takes a list), so the
    # checked overrides are put there; the job is named by hydra.job.name in conf/<command>.yaml.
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
