"""Plain objects from names or config mappings: the one factory idiom of the env's parts.

Each ``build_*`` takes an option name of the bundled configs (``"x8"``, ``"moderate"``), a
mapping as the YAML of that option holds it, or the object itself, so that the env works
from a notebook with keyword arguments and from Hydra alike.
"""
from __future__ import annotations

from typing import Any

from fwexp import resources
from fwexp.resources import deep_merge  # noqa: F401  (the controllers import it from here)
from fwexp.sim.aircraft import aircraft_spec
from fwexp.sim.wind import Calm, Wind


build_aircraft = aircraft_spec  # one resolver of aircraft names, below the env (the envelope needs it too)


def build_wind(spec: Any) -> Wind:
    """A wind model from an option of ``conf/wind/`` (``"moderate"``), a mapping with
    ``_target_`` (instantiated, nested targets too), a Wind, or None (calm)."""
    if spec is None:
        return Calm()
    if isinstance(spec, Wind):
        return spec
    if isinstance(spec, str):
        spec = resources.load_option("wind", spec)
    if not hasattr(spec, "keys"):
        raise TypeError(f"wind must be a name, a mapping or a Wind (got {type(spec).__name__})")
    from hydra.utils import instantiate  # only config mappings need Hydra

    wind = instantiate(plain(spec), _convert_="all")
    if not isinstance(wind, Wind):
        raise ValueError(f"wind: the config did not build a Wind (got {wind!r})")
    return wind


def plain(d) -> dict:
    """DictConfig -> dict (resolved) without importing omegaconf when it is not in use."""
    return dict(resources.plain_config(d))
