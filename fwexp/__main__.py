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
    "train": "PPO learns an attitude controller (μ curriculum, TensorBoard, resume): model.zip, policy.yaml",
}
USAGE = "usage: python -m fwexp {" + ",".join(COMMANDS) + "} [key=value ...]"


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
    # Overrides are key=value (or ~key); everything else is a Hydra flag or a flag's value (--cfg job).
    settings = [a for a in overrides if "=" in a and not a.startswith("-") or a.startswith("~")]
    try:
        _precheck(command, settings, multirun=bool({"-m", "--multirun"} & set(overrides)))
    except Exception as exc:  # one line, whatever layer raised it
        return _fail(f"{command}: {_one_line(exc)}")
    return _run_hydra(command, overrides)


MAX_SWEEP_CHECKS = 64  # a larger sweep is checked on its first values of each key


def _precheck(command: str, overrides: list[str], multirun: bool) -> None:
    """Compose and validate every configuration a run (or each value of a sweep) will use."""
    from hydra import compose, initialize_config_dir

    from fwexp import config

    config.register()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name=command):
        for variant in _variants(overrides, multirun):
            _check_group_options(variant)
            config.validate(compose(config_name=command, overrides=variant), command)


def _variants(overrides: list[str], multirun: bool) -> list[list[str]]:
    """The plain override lists to check: all first values, then each sweep value in turn."""
    if not multirun:
        return [overrides]
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(overrides)
    values = [[f"{o.get_key_element()}={v}" for v in o.sweep_string_iterator()] if o.is_sweep_override()
              else [o.input_line] for o in parsed]
    first = [v[0] for v in values]
    variants = [first]
    for i, options in enumerate(values):
        for option in options[1:]:
            if len(variants) < MAX_SWEEP_CHECKS:
                variants.append(first[:i] + [option] + first[i + 1:])
    return variants


def _check_group_options(overrides: list[str]) -> None:
    from fwexp import config

    for o in overrides:
        key, _, value = o.lstrip("+~").partition("=")
        if key in _groups() and value:
            options = group_options(key)
            if value not in options:
                raise config.ConfigError(f"unknown {key} '{value}' (allowed: {', '.join(options)})")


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
