"""Where fwexp's own files live; nothing else computes these paths.

The configs (``conf/``) and search spaces (``sweeps/``) have one source, the repository's top
level; a wheel carries copies inside the package (``fwexp/conf``, ``fwexp/sweeps``), which are
found first.
"""
from importlib import resources as _resources
from pathlib import Path

import yaml

PACKAGE_DIR = Path(str(_resources.files("fwexp")))
# The folder holding conf/ and sweeps/: the package in a wheel, the repository in a checkout.
DATA_DIR = PACKAGE_DIR if (PACKAGE_DIR / "conf").is_dir() else PACKAGE_DIR.parent
CONF_DIR = DATA_DIR / "conf"
SWEEPS_DIR = DATA_DIR / "sweeps"


def group_options(group: str) -> list[str]:
    """Names of the options of a config group, e.g. ``group_options("aircraft")``."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def group_file(group: str, name: str) -> Path:
    """The YAML file of one option; a clear ValueError naming the allowed ones otherwise."""
    path = CONF_DIR / group / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"unknown {group} '{name}' (allowed: {', '.join(group_options(group))})")
    return path


def load_option(group: str, name: str) -> dict:
    """The plain mapping of one option's YAML (no defaults list: aircraft and wind have none)."""
    with open(group_file(group, name)) as f:
        return yaml.safe_load(f)


def data_file(path: str | Path) -> Path:
    """A user path as given (absolute, or relative to the working dir) if it exists, else
    the bundled file of that relative name (``sweeps/pid.yaml``)."""
    path = Path(path).expanduser()
    if path.is_absolute() or path.exists():
        return path
    return DATA_DIR / path
