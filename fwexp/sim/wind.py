"""Wind and disturbance models applied to a JSBSim ``FGFDMExec``.

The environment owns one Wind object per env and calls exactly:

* ``reset(fdm, rng)`` on a fresh FDM, before the initial condition: draws this
  episode's wind from ``rng`` and (for turbulence) seeds JSBSim's turbulence RNG
  from ``rng``; ``Simulation.start`` then sets the initial state relative to
  that wind and restores the mean wind after ``run_ic`` (which clears it);
* ``step(fdm, t_s)`` once per control step (100 Hz), before the JSBSim
  sub-steps. Only :class:`Gusty` does work here; everything else is handled by
  JSBSim's own FGWinds model.

Every ``reset`` writes the complete wind state (mean wind, user gust,
turbulence), so an FDM reused with a different Wind object inherits nothing.

JSBSim facts this module relies on (JSBSim 1.3.3, FGWinds.cpp / FGFDMExec.cpp;
verified empirically in tests/test_wind.py):

* ``atmosphere/total-wind-*-fps`` = mean wind (``wind-*-fps``) + user gust
  (``gust-*-fps``) + 1-cos gust (``cosine-gust/*``) + turbulence, NED, ft/s.
* ``run_ic()`` overwrites the mean wind with the IC wind (zero), so the mean
  wind must be set after it (hence reset() after run_ic()).
* All FGFDMExec instances start with random seed 0: unseeded envs get
  *identical* turbulence. Setting ``atmosphere/randomseed`` gives FGWinds its
  own generator (independent of ``simulation/randomseed``, which other JSBSim
  components such as sensor noise draw from).
* ``run_ic()`` does NOT clear the Dryden filter states; only a fresh FGFDMExec
  or ``reset_to_initial_conditions(0)`` (-> FGWinds::InitModel) does. The env
  builds a fresh FGFDMExec each episode; :class:`Turbulence` warns otherwise.
* The Dryden filters start from zero, with time constants L/V of 20-40 s for a
  small UAV at 1000 m; ``warmup_s`` tells the env how long to run them, with the
  aircraft state frozen, before the episode starts, so an episode meets the
  nominal intensity from its first step.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

from fwexp.sim.units import FT_PER_M, MPS_PER_KT

FPS_PER_KT = MPS_PER_KT * FT_PER_M  # 1.68781 ft/s per knot
DEFAULT_WARMUP_S = 60.0  # ~2 time constants L/V at 18 m/s: >= 90 % of the nominal variance

# MIL-F-8785C turbulence levels -> JSBSim Milspec (Dryden) parameters.
# `atmosphere/turbulence/milspec/severity` is the row index into FGWinds'
# POE_Table, a copy of MIL-F-8785C Fig. 7 (high-altitude RMS intensity vs
# altitude). Its rows are the probability-of-exceedance curves in the order
#   index: 1     2     3     4     5     6     7      (0 = turbulence off)
#   POE:   2e-1  1e-1  1e-2  1e-3  1e-4  1e-5  1e-6
# MIL-F-8785C pairs light <-> 1e-2, moderate <-> 1e-3, severe <-> 1e-5, i.e.
# indices 3, 4, 6 (the same values FGWinds.h lists as reference). JSBSim uses
# this table above 2000 ft and the 20-ft wind (sigma_w = 0.1 * W20) below
# 1000 ft, interpolating in between, so both are set for each level.
# NB: JSBSim evaluates the height with altitude ASL, not AGL.
SEVERITY_INDEX = {"light": 3, "moderate": 4, "severe": 6}
WINDSPEED_20FT_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
_MILSPEC = 3  # atmosphere/turb-type: 3 = ttMilspec (Dryden). Not 4 (Tustin):
#               Tustin divides by dt, which is 0 inside run_ic() -> NaN state.
#               Not 1 (ttStandard): it does nothing in JSBSim 1.3.

_SEED_MAX = 2**31 - 1  # JSBSim takes the seed as a (32-bit) int property


@runtime_checkable
class Wind(Protocol):
    warmup_s: float  # how long the env runs the wind with the state frozen before an episode

    def reset(self, fdm, rng: np.random.Generator) -> None: ...

    def step(self, fdm, t_s: float) -> None: ...


def _as_range(value: float | Sequence[float], name: str) -> tuple[float, float]:
    """Accept a scalar (fixed value) or a (min, max) pair (uniform draw)."""
    if np.isscalar(value):
        lo = hi = float(value)  # type: ignore[arg-type]
    else:
        lo, hi = (float(v) for v in value)  # ListConfig/tuple/list
    if hi < lo:
        raise ValueError(f"{name}: max {hi} < min {lo}")
    return lo, hi


def _uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    lo, hi = lo_hi
    return lo if lo == hi else float(rng.uniform(lo, hi))


def _set_mean_wind_fps(fdm, north_fps: float, east_fps: float) -> None:
    fdm["atmosphere/wind-north-fps"] = north_fps
    fdm["atmosphere/wind-east-fps"] = east_fps
    fdm["atmosphere/wind-down-fps"] = 0.0
    # FGWinds rotates the Dryden u/v axes by psiw (the azimuth the wind blows
    # TOWARDS) but only updates psiw itself when wind-north != 0; set it
    # explicitly so it never carries over from an earlier episode. With zero
    # wind FGWinds resets psiw to 0.
    fdm["atmosphere/psiw-rad"] = math.atan2(east_fps, north_fps) % (2 * math.pi)


def _set_gust_fps(fdm, north_fps: float, east_fps: float, down_fps: float) -> None:
    fdm["atmosphere/gust-north-fps"] = north_fps
    fdm["atmosphere/gust-east-fps"] = east_fps
    fdm["atmosphere/gust-down-fps"] = down_fps


def _turbulence_off(fdm) -> None:
    fdm["atmosphere/turb-type"] = 0
    fdm["atmosphere/turbulence/milspec/severity"] = 0


class Calm:
    """No wind, no gusts, turbulence off."""

    warmup_s = 0.0

    def reset(self, fdm, rng: np.random.Generator) -> None:
        _set_mean_wind_fps(fdm, 0.0, 0.0)
        _set_gust_fps(fdm, 0.0, 0.0, 0.0)
        _turbulence_off(fdm)

    def step(self, fdm, t_s: float) -> None:
        pass

    def __repr__(self) -> str:
        return "Calm()"


class ConstantWind:
    """Horizontal mean wind, speed and direction drawn uniformly per episode.

    ``direction_deg`` is meteorological: where the wind blows FROM, clockwise
    from north (270 = westerly wind, blowing towards east).
    """

    warmup_s = 0.0

    def __init__(
        self,
        speed_mps: float | Sequence[float],
        direction_deg: float | Sequence[float],
    ):
        self.speed_mps = _as_range(speed_mps, "speed_mps")
        self.direction_deg = _as_range(direction_deg, "direction_deg")
        if self.speed_mps[0] < 0:
            raise ValueError("speed_mps must be >= 0")
        # This episode's draw (for logging/tests).
        self.drawn_speed_mps = 0.0
        self.drawn_direction_deg = 0.0

    @property
    def wind_ned_mps(self) -> tuple[float, float, float]:
        """This episode's mean wind vector (north, east, down), m/s."""
        from_rad = math.radians(self.drawn_direction_deg)
        # Blowing FROM psi means the air moves TOWARDS psi + 180 deg.
        return (
            -self.drawn_speed_mps * math.cos(from_rad),
            -self.drawn_speed_mps * math.sin(from_rad),
            0.0,
        )

    def reset(self, fdm, rng: np.random.Generator) -> None:
        self.drawn_speed_mps = _uniform(rng, self.speed_mps)
        self.drawn_direction_deg = _uniform(rng, self.direction_deg) % 360.0
        north_mps, east_mps, _ = self.wind_ned_mps
        _set_mean_wind_fps(fdm, north_mps * FT_PER_M, east_mps * FT_PER_M)
        _set_gust_fps(fdm, 0.0, 0.0, 0.0)
        _turbulence_off(fdm)

    def step(self, fdm, t_s: float) -> None:
        pass

    def __repr__(self) -> str:
        return f"ConstantWind(speed_mps={self.speed_mps}, direction_deg={self.direction_deg})"


class Turbulence:
    """JSBSim Milspec Dryden turbulence (MIL-F-8785C), optional mean wind.

    ``severity`` is a level name ("light", "moderate", "severe") or a raw JSBSim
    probability-of-exceedance index 0..7 (see SEVERITY_INDEX above).
    ``windspeed_20ft_kt`` sets the low-altitude (< 2000 ft) intensity; ``None``
    takes the MIL-F-8785C value of the named level (15/30/45 kt).

    Note the Dryden filters start from zero each episode: the variance builds
    up as 1 - exp(-2 t / tau) for u and 1 - exp(-4 t / tau) for v, w, with
    tau = L / V (L = 1750 ft above 2000 ft): tau ~ 11.6 s at 46 m/s, ~30 s at
    18 m/s, so short episodes start with less than the nominal intensity.
    """

    def __init__(
        self,
        severity: str | int,
        windspeed_20ft_kt: float | None = None,
        mean: ConstantWind | None = None,
        warmup_s: float = DEFAULT_WARMUP_S,
    ):
        if isinstance(severity, str):
            level = severity.lower()
            if level not in SEVERITY_INDEX:
                raise ValueError(
                    f"unknown turbulence severity {severity!r}; "
                    f"use one of {sorted(SEVERITY_INDEX)} or an index 0..7"
                )
            self.severity_index = SEVERITY_INDEX[level]
            if windspeed_20ft_kt is None:
                windspeed_20ft_kt = WINDSPEED_20FT_KT[level]
        else:
            self.severity_index = int(severity)
            if not 0 <= self.severity_index <= 7:
                raise ValueError(f"severity index must be in 0..7, got {severity}")
            if windspeed_20ft_kt is None:
                raise ValueError("windspeed_20ft_kt is required with a numeric severity")
        if windspeed_20ft_kt < 0:
            raise ValueError("windspeed_20ft_kt must be >= 0")
        if warmup_s < 0:
            raise ValueError(f"warmup_s must be >= 0 (got {warmup_s})")
        self.windspeed_20ft_kt = float(windspeed_20ft_kt)
        self.warmup_s = float(warmup_s)
        self.severity = severity
        self.mean = mean
        self.drawn_seed = 0  # this episode's JSBSim turbulence seed

    def reset(self, fdm, rng: np.random.Generator) -> None:
        if self.mean is not None:
            self.mean.reset(fdm, rng)  # also clears gusts / turbulence
        else:
            Calm().reset(fdm, rng)

        # run_ic() ran with this FDM's previous turbulence settings and dt = 0,
        # so the output equals the Dryden filter state left from the previous
        # episode: non-zero means the env used run_ic() instead of
        # reset_to_initial_conditions(0) and the series will not be reproducible.
        stale = any(
            fdm[f"atmosphere/turb-{axis}-fps"] != 0.0 for axis in ("north", "east", "down")
        )
        if stale:
            warnings.warn(
                "JSBSim Dryden turbulence state carried over from the previous episode; "
                "restart episodes with fdm.reset_to_initial_conditions(0) (run_ic() alone "
                "does not clear it) for reproducible turbulence",
                RuntimeWarning,
                stacklevel=2,
            )

        # Own generator for FGWinds, seeded per env and episode: unseeded
        # FGFDMExec instances all use seed 0 and would fly identical turbulence.
        self.drawn_seed = int(rng.integers(0, _SEED_MAX))
        fdm["atmosphere/randomseed"] = self.drawn_seed
        # Enabled only here, after run_ic() (see _MILSPEC for why Milspec).
        fdm["atmosphere/turb-type"] = _MILSPEC
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = (
            self.windspeed_20ft_kt * FPS_PER_KT
        )
        fdm["atmosphere/turbulence/milspec/severity"] = self.severity_index

    def step(self, fdm, t_s: float) -> None:
        pass  # JSBSim integrates the Dryden filters in every sub-step

    def __repr__(self) -> str:
        return (
            f"Turbulence(windspeed_20ft_kt={self.windspeed_20ft_kt}, "
            f"severity={self.severity!r}, mean={self.mean!r})"
        )


class Gusty:
    """Turbulence plus discrete "1 - cos" gusts at Poisson-distributed times.

    Each gust: start times form a Poisson process with ``gust_rate_per_min``;
    peak speed uniform in ``gust_speed_mps``, total length uniform in
    ``gust_duration_s``; velocity ``v(tau) = v_peak * (1 - cos(2 pi tau / T)) / 2``
    for 0 <= tau <= T along a random unit vector in NED:

    * ``"3d"``: uniform on the sphere,
    * ``"horizontal"``: uniform azimuth, no vertical part,
    * ``"vertical"``: straight up or down with equal probability.

    Overlapping gusts add up. The gust is written to ``atmosphere/gust-*-fps``
    in step() and held over the control period (10 ms << gust length).
    JSBSim's ``atmosphere/cosine-gust/*`` is deliberately not used: it runs one
    gust at a time, and a gust cut off by an episode end leaves its elapsed
    time and direction in FGWinds (not cleared even by
    reset_to_initial_conditions), so the next episode's first gust would be
    shortened and blow in the old direction.
    """

    DIRECTIONS = ("3d", "horizontal", "vertical")

    def __init__(
        self,
        turbulence: Turbulence,
        gust_rate_per_min: float,
        gust_speed_mps: float | Sequence[float],
        gust_duration_s: float | Sequence[float],
        gust_direction: str,
    ):
        if gust_rate_per_min < 0:
            raise ValueError("gust_rate_per_min must be >= 0")
        if gust_direction not in self.DIRECTIONS:
            raise ValueError(f"gust_direction must be one of {self.DIRECTIONS}")
        self.turbulence = turbulence
        self.warmup_s = turbulence.warmup_s
        self.gust_rate_per_min = float(gust_rate_per_min)
        self.gust_speed_mps = _as_range(gust_speed_mps, "gust_speed_mps")
        self.gust_duration_s = _as_range(gust_duration_s, "gust_duration_s")
        if self.gust_duration_s[0] <= 0:
            raise ValueError("gust_duration_s must be > 0")
        self.gust_direction = gust_direction
        # Per-episode state. `gusts` logs every gust started this episode as
        # (start_s, duration_s, peak_speed_mps, unit_ned) for logging/tests.
        self.gusts: list[tuple[float, float, float, tuple[float, float, float]]] = []
        self._rng = np.random.default_rng(0)
        self._active: list[tuple[float, float, float, float, float]] = []
        self._next_start_s = math.inf
        self._t0_s: float | None = None
        self._gust_written = False

    def _draw_interval_s(self) -> float:
        if self.gust_rate_per_min == 0:
            return math.inf
        return float(self._rng.exponential(60.0 / self.gust_rate_per_min))

    def _draw_unit_ned(self) -> tuple[float, float, float]:
        if self.gust_direction == "3d":
            v = self._rng.standard_normal(3)
            v /= np.linalg.norm(v)
            return float(v[0]), float(v[1]), float(v[2])
        if self.gust_direction == "horizontal":
            az = self._rng.uniform(0.0, 2 * math.pi)
            return math.cos(az), math.sin(az), 0.0
        return 0.0, 0.0, (1.0 if self._rng.random() < 0.5 else -1.0)

    def reset(self, fdm, rng: np.random.Generator) -> None:
        self.turbulence.reset(fdm, rng)  # also zeroes atmosphere/gust-*-fps
        # Gust draws come from a child generator, so the number of draws taken
        # from the env's rng here does not depend on the episode length.
        self._rng = np.random.default_rng(int(rng.integers(0, 2**63 - 1)))
        self.gusts = []
        self._active = []
        self._next_start_s = self._draw_interval_s()
        self._t0_s = None
        self._gust_written = False

    def step(self, fdm, t_s: float) -> None:
        # Episode time is counted from the first step() after reset(), so it
        # does not matter whether the env's clock restarts at 0.
        if self._t0_s is None:
            self._t0_s = t_s
        t = t_s - self._t0_s

        while t >= self._next_start_s:  # start every gust that is due
            start_s = self._next_start_s
            duration_s = _uniform(self._rng, self.gust_duration_s)
            speed_mps = _uniform(self._rng, self.gust_speed_mps)
            unit = self._draw_unit_ned()
            self.gusts.append((start_s, duration_s, speed_mps, unit))
            peak_fps = speed_mps * FT_PER_M
            self._active.append(
                (start_s, duration_s, peak_fps * unit[0], peak_fps * unit[1], peak_fps * unit[2])
            )
            self._next_start_s = start_s + self._draw_interval_s()

        if not self._active:
            if self._gust_written:
                _set_gust_fps(fdm, 0.0, 0.0, 0.0)
                self._gust_written = False
            return

        north = east = down = 0.0
        still_active = []
        for gust in self._active:
            start_s, duration_s, n_fps, e_fps, d_fps = gust
            tau = t - start_s
            if tau >= duration_s:
                continue
            still_active.append(gust)
            shape = 0.5 * (1.0 - math.cos(2.0 * math.pi * tau / duration_s))
            north += shape * n_fps
            east += shape * e_fps
            down += shape * d_fps
        self._active = still_active
        _set_gust_fps(fdm, north, east, down)
        self._gust_written = True

    def __repr__(self) -> str:
        return (
            f"Gusty(turbulence={self.turbulence!r}, gust_rate_per_min={self.gust_rate_per_min}, "
            f"gust_speed_mps={self.gust_speed_mps}, gust_duration_s={self.gust_duration_s}, "
            f"gust_direction={self.gust_direction!r})"
        )
