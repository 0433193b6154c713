"""Versioned Hydra multirun grids: ``python -m fwexp train grid=paper_c4``.

A grid file (``sweeps/grid/<name>.yaml``, or any path) names its command, the swept keys
(``params``: Hydra sweep values, the grid is their product) and the keys set alike in every
cell (``fixed``). :func:`expand` turns ``grid=NAME`` into the overrides a user would type by
hand, so the precheck sees every cell and Hydra runs it as any multirun. Cells are written
to ``multirun/grid/<name>/<key=value,...>`` (``conf/paths/default.yaml``), a stable place:
the same command run again skips the cells that finished and resumes those that were cut
short (:func:`fwexp.commands.train.run`).
"""
from __future__ import annotations

from pathlib import Path

import yaml
from omegaconf import OmegaConf

from fwexp.resources import SWEEPS_DIR, data_file
from fwexp.tuning.space import hydra_value

GRID_DIR = "multirun/grid"  # where a named grid's cells go, unless hydra.sweep.dir says otherwise


CELL_SEPARATORS = {",": "__", "=": "-", "/": "%"}  # Hydra's override grammar takes what replaces them unquoted


def cell_dir(override_dirname: str, job_num: int = 0) -> str:
    """A grid cell's folder name from its overrides, ``reward=curriculum,seed=1`` ->
    ``reward-curriculum__seed-1``: a path that can be given back as an override value
    (``resume=``, ``controller.file=``, ``runs=[...]``) without quoting. A multirun that sweeps
    nothing has no name to give: its job number."""
    if not override_dirname:
        return str(job_num)
    for old, new in CELL_SEPARATORS.items():
        override_dirname = override_dirname.replace(old, new)
    return override_dirname


def register_resolver() -> None:
    """``${cell_dir:...}`` for ``hydra.sweep.subdir`` (conf/paths/default.yaml); :mod:`fwexp.cli`
    calls it at its import (a launcher's worker process resolves the subdir there)."""
    if not OmegaConf.has_resolver("cell_dir"):
        OmegaConf.register_new_resolver("cell_dir", cell_dir)


class GridError(ValueError):
    """A missing or malformed grid file; one line naming it."""


def grid_path(name: str) -> Path:
    """A bundled grid by name (``paper_c4``), else a YAML file path."""
    if not name.endswith((".yaml", ".yml")) and "/" not in name:
        path = SWEEPS_DIR / "grid" / f"{name}.yaml"
        if not path.is_file():
            known = sorted(p.stem for p in (SWEEPS_DIR / "grid").glob("*.yaml"))
            raise GridError(f"grid: unknown '{name}' (bundled: {', '.join(known)}; or give a .yaml path)")
        return path
    path = data_file(name)
    if not path.is_file():
        raise GridError(f"grid: no file {path}")
    return path


def load(name: str, command: str) -> dict:
    path = grid_path(name)
    try:
        grid = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise GridError(f"grid: {path} is not YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(grid, dict) or not isinstance(grid.get("params"), dict) or not grid["params"]:
        raise GridError(f"grid: {path} needs a 'params' mapping of swept keys")
    if grid.get("command", command) != command:
        raise GridError(f"grid: {path} is a grid of '{grid['command']}', not of '{command}'")
    if not isinstance(grid.get("fixed") or {}, dict):
        raise GridError(f"grid: {path}: 'fixed' must be a mapping")
    return grid


def expand(command: str, overrides: list[str]) -> list[str]:
    """``grid=NAME`` in ``overrides`` replaced by the grid's overrides (a user's own override of
    the same key wins), ``-m`` and the grid's sweep dir; unchanged without ``grid=``."""
    picked = [o for o in overrides if o.startswith("grid=")]
    if not picked:
        return overrides
    if len(picked) > 1:
        raise GridError("grid: give one grid")
    name = picked[0].split("=", 1)[1]
    grid = load(name, command)
    rest = [o for o in overrides if o not in picked]
    given = {o.lstrip("+~").split("=", 1)[0] for o in rest if "=" in o}
    fixed = {k: v for k, v in (grid.get("fixed") or {}).items() if k not in given}
    out = [f"{k}={hydra_value(v)}" for k, v in fixed.items()]
    out += [f"{k}={v}" for k, v in grid["params"].items() if k not in given]  # Hydra sweep strings as written
    if "hydra.sweep.dir" not in given:
        out.append(f"hydra.sweep.dir={GRID_DIR}/{Path(name).stem}")
    flag = [] if {"-m", "--multirun"} & set(rest) else ["-m"]  # first: Hydra's parser takes overrides in one run
    return flag + out + rest
