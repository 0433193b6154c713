"""Where fwexp's own files live; nothing else computes these paths.

The configs (``conf/``) and search spaces (``sweeps/``) have one source, the repository's top
level; a wheel carries copies inside the package (``fwexp/conf``, ``fwexp/sweeps``), which are
found first.
"""
import sys
from importlib import resources as _resources
from pathlib import Path
from typing import Mapping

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
    """The plain mapping of one option's YAML, as Hydra composes it where its defaults list names
    other options of its group only (``conf/wind/gusty.yaml``: ``moderate@turbulence``), so that
    the env's parts load by name without Hydra; tests/test_config.py holds it to Hydra's result."""
    with open(group_file(group, name)) as f:
        own = yaml.safe_load(f) or {}
    entries = own.pop("defaults", None)
    if not entries:
        return own
    if "_self_" not in entries:
        entries = [*entries, "_self_"]  # Hydra >= 1.1: the option's own keys last
    out: dict = {}
    for entry in entries:
        if entry == "_self_":
            out = deep_merge(out, own)
            continue
        if not isinstance(entry, str) or "/" in entry or ":" in entry:
            raise ValueError(f"{group}/{name}.yaml: defaults entry {entry!r} is not an option of {group}/")
        other, _, key = entry.partition("@")
        part = load_option(group, other)
        out = deep_merge(out, {key: part} if key else part)
    return out


def plain_config(value):
    """A DictConfig or ListConfig as a plain, resolved container; anything else as it is. Without
    importing omegaconf: where nothing has imported it, no DictConfig exists."""
    omegaconf = sys.modules.get("omegaconf")
    if omegaconf is not None and omegaconf.OmegaConf.is_config(value):
        return omegaconf.OmegaConf.to_container(value, resolve=True)
    return value


def deep_merge(base: Mapping, over: Mapping) -> dict:
    """``over`` merged onto ``base``, mappings key by key: keys ``over`` omits keep ``base``'s value."""
    out = dict(base)
    for key, value in over.items():
        both = isinstance(value, Mapping) and isinstance(out.get(key), Mapping)
        out[key] = deep_merge(out[key], value) if both else value
    return out


def data_file(path: str | Path) -> Path:
    """A user path as given (absolute, or relative to the working dir) if it exists, else
    the bundled file of that relative name (``sweeps/pid.yaml``)."""
    path = Path(path).expanduser()
    if path.is_absolute() or path.exists():
        return path
    return DATA_DIR / path
