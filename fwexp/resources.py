"""Where fwexp's own files live; nothing else computes these paths."""
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
CONF_DIR = REPO_DIR / "conf"
JSBSIM_ROOT_DIR = PACKAGE_DIR / "sim"  # holds aircraft/<name>/<name>.xml for our own models


def group_options(group: str) -> list[str]:
    """Names of the options of a config group, e.g. ``group_options("aircraft")``."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def group_file(group: str, name: str) -> Path:
    """The YAML file of one option; a clear ValueError naming the allowed ones otherwise."""
    path = CONF_DIR / group / f"{name}.yaml"
    if not path.is_file():
        allowed = ", ".join(group_options(group))
        raise ValueError(f"unknown {group} '{name}' (allowed: {allowed})")
    return path
