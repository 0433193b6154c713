"""``python -m fwexp <command> [hydra overrides]``: pops the command, runs its Hydra app.

Each command is a plain function ``run(cfg) -> dict`` in ``fwexp/<command>.py`` with its
primary config ``conf/<command>.yaml``. The composed config is checked once before Hydra
starts, so a bad key or value ends with one line naming it and exit code 2, before any run
directory is made.
"""
from __future__ import annotations

import importlib
import sys

from fwexp.paths import CONF_DIR, group_options

COMMANDS = {
    "bench": "speed of the environment against raw JSBSim",
    "evaluate": "fly a controller through a scenario set: metrics.json, episodes.csv, plots",
    "report": "Bøhn-format tables from evaluate runs, beside the published numbers",
    "tune": "Optuna tunes the PID gains on the tuning scenarios: best_pid.yaml",
}
USAGE = "usage: python -m fwexp {" + ",".join(COMMANDS) + "} [key=value ...]"
_SWEEP_MARKS = (",", "range(", "choice(", "interval(", "glob(")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        for name, text in COMMANDS.items():
            print(f"  {name:10s} {text}")
        return 0
    command, overrides = argv[0], argv[1:]
    if command not in COMMANDS:
        return _fail(f"unknown command '{command}' (allowed: {', '.join(COMMANDS)})")
    hydra_flags = [a for a in overrides if a.startswith("-")]
    try:
        _precheck(command, [o for o in overrides if not o.startswith("-")], multirun=bool(
            {"-m", "--multirun"} & set(hydra_flags)))
    except Exception as exc:  # one line, whatever layer raised it
        return _fail(f"{command}: {_one_line(exc)}")
    return _run_hydra(command, overrides)


def _precheck(command: str, overrides: list[str], multirun: bool) -> None:
    from hydra import compose, initialize_config_dir

    from fwexp import config

    for o in overrides:
        key, _, value = o.lstrip("+~").partition("=")
        if key in _groups() and value and not (multirun and any(m in value for m in _SWEEP_MARKS)):
            options = group_options(key)
            if value not in options:
                raise config.ConfigError(f"unknown {key} '{value}' (allowed: {', '.join(options)})")
    single = [o for o in overrides if not (multirun and any(m in o for m in _SWEEP_MARKS))]
    config.register()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name=command):
        cfg = compose(config_name=command, overrides=single)
    config.validate(cfg, command)


def _run_hydra(command: str, overrides: list[str]) -> int:
    import hydra

    from fwexp import config

    config.register()
    module = importlib.import_module(f"fwexp.{command}")
    sys.argv = [f"fwexp {command}", *overrides]
    app = hydra.main(config_path=str(CONF_DIR), config_name=command, version_base="1.3")(module.main)
    app()
    return 0


def _groups() -> set[str]:
    return {p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name != "hydra"}


def _one_line(exc: BaseException) -> str:
    """The most specific message of an exception chain, with OmegaConf's full_key kept."""
    while exc.__cause__ is not None and str(exc.__cause__):
        exc = exc.__cause__
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    key = next((ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("full_key:")), None)
    head = lines[0] if lines else type(exc).__name__
    return f"{key}: {head}" if key and key not in head else head


def _fail(message: str) -> int:
    print(f"fwexp: error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
