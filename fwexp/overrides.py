"""The argument sugar of ``python -m fwexp``: what a user types, turned into plain Hydra
overrides before anything is composed.

- ``bench train ...`` is ``bench bench.target=train ...`` (a command's ``word_key``);
- ``overrides_file=PATH`` stands for the ``overrides`` list of that YAML file;
- ``grid=NAME`` stands for a versioned grid's cells (:mod:`fwexp.grid`);
- ``runs=DIR`` is ``runs=[DIR]`` where the schema types the key as a list of names;
- a multirun cell's dir is named by its swept values only (:func:`cell_names`).
"""
from __future__ import annotations

import typing
from dataclasses import fields, is_dataclass
from pathlib import Path

import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser

from fwexp import grid
from fwexp.commands import COMMANDS
from fwexp.errors import one_line

OVERRIDES_FILE = "overrides_file"


def expand(name: str, overrides: list[str]) -> list[str]:
    """The Hydra overrides that the arguments of command ``name`` stand for; ``ValueError`` names
    a bad one in one line."""
    overrides = grid.expand(name, expand_override_files(word_as_override(name, overrides)))
    return [one_as_list(o, COMMANDS[name].schema) for o in overrides]


def cell_names(settings: list[str]) -> list[str]:
    """A multirun cell's dir is named by its swept values only (``reward=curriculum,seed=1``,
    conf/paths/default.yaml): the keys set alike in every cell are left out of the name."""
    exclude = "hydra.job.config.override_dirname.exclude_keys"
    if any(s.startswith(exclude) for s in settings):
        return []
    parsed = OverridesParser.create().parse_overrides(settings)
    fixed = [o.key_or_group for o in parsed if not o.is_sweep_override() and not o.is_hydra_override()]
    return [f"{exclude}=[{','.join(fixed)}]"] if fixed else []


def word_as_override(name: str, overrides: list[str]) -> list[str]:
    """``bench train ...`` is ``bench bench.target=train ...``: a plain word (not key=value, a
    flag or ~key) as the first argument sets the command's ``word_key``; where it has none, the
    word is refused in one line rather than by Hydra's grammar."""
    if not overrides or overrides[0].startswith(("-", "~", "+")) or "=" in overrides[0]:
        return overrides
    key = COMMANDS[name].word_key
    if key is None:
        raise ValueError(f"unexpected argument '{overrides[0]}' (overrides are key=value)")
    return [f"{key}={overrides[0]}", *overrides[1:]]


def one_as_list(override: str, schema: type) -> str:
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
    try:
        types = key_types(schema, key)
    except KeyError:  # composing names the unknown key
        return override
    is_names = len(types) == len(key.split(".")) and is_list_of_names(types[-1])
    return f"{key}=[{value}]" if is_names else override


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


def key_types(schema: type, key: str) -> list:
    """The type of each part of dotted ``key`` in ``schema`` (``Optional`` unwrapped), down to the first that is not a
    schema (a leaf, or ``Any``); an unknown part raises ``KeyError(part, known names, its index)``. From the dataclasses."""
    out, node = [], schema
    for part in key.split("."):
        if not is_dataclass(node):
            break
        hints = typing.get_type_hints(node)
        if part not in hints:
            raise KeyError(part, [f.name for f in fields(node)], len(out))
        node = _unwrap_optional(hints[part])
        out.append(node)
    return out


def _unwrap_optional(tp):
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    return args[0] if typing.get_origin(tp) is typing.Union and len(args) == 1 else tp


def is_list_of_names(tp) -> bool:
    """``List[str]`` (a list of option names, paths...)."""
    return typing.get_origin(tp) is list and typing.get_args(tp) == (str,)
