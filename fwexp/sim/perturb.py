"""Model perturbation: a changed aircraft (mass, inertia, control power, thrust, CG) set through
JSBSim properties after each load, never by editing the model files.

Mass, inertia and CG: JSBSim 1.3 exposes the empty weight, the base inertia and the CG as
read-only properties, but the weight and location of every point mass are writable and take
effect at the next run of the mass-balance model (the initial condition, or a step). The
bundled X8 carries ten massless *ballast* point masses (``perturb/ballast-count``); their
weights and locations are solved so that the total mass, the CG and the inertia tensor about
the new CG become what the perturbation asks (:func:`ballast`). The weights may be negative:
only the sums JSBSim forms matter. Nominal factors leave the ballast at zero weight, so the
nominal aircraft flies bit for bit as the model without ballast.

Control effectiveness and thrust: the X8's aerodynamic functions multiply the roll and yaw
moments per unit aileron by ``perturb/aileron-effectiveness``, the pitch moment per unit
elevator by ``perturb/elevator-effectiveness``, and the thrust law by ``perturb/thrust-factor``
(each 1 in the model). A model without such a property (JSBSim's own C172P) refuses the factor
in one line naming ``aircraft.perturb.<key>``.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Mapping

import numpy as np

from fwexp.sim.units import FT_PER_M

SLUG_PER_LB = 1.0 / 32.174049  # JSBSim's lbtoslug
IN_PER_FT = 12.0
SCALE_PROPERTIES = {  # factor -> the property of the model it sets
    "aileron": "perturb/aileron-effectiveness",
    "elevator": "perturb/elevator-effectiveness",
    "thrust": "perturb/thrust-factor",
}
BALLAST_COUNT = "perturb/ballast-count"
BALLAST_ARM_FT = FT_PER_M * 1.0  # distance of the ballast points from the CG
FACTORS = ("mass", "inertia", "aileron", "elevator", "thrust")  # scale factors, 1 = nominal
MAX_RANDOM_PCT = 90.0  # a draw of -100 % would be a massless or powerless aircraft


class PerturbError(ValueError):
    """A bad or unsupported perturbation; the message starts with ``aircraft.perturb.<key>``."""


@dataclass(frozen=True)
class Perturbation:
    """How the flown aircraft differs from its model; the defaults are the model itself.

    :param mass: total mass factor (added or removed at the CG: inertia about the CG unchanged).
    :param inertia: factor of the whole inertia tensor about the CG (all axes and Ixz together).
    :param aileron: factor of the roll and yaw moments per unit aileron deflection.
    :param elevator: factor of the pitch moment per unit elevator deflection.
    :param thrust: factor of the propeller thrust at every throttle and airspeed.
    :param cg_aft_m: CG moved aft (negative: forward) along the body x axis, m; mass and
        inertia about the CG unchanged, so only the moment arms of the forces change.
    :param random_pct: every reset draws each factor within ±random_pct % of its value above.
    :param random_cg_m: every reset draws the CG shift within ±random_cg_m of ``cg_aft_m``.
    """

    mass: float = 1.0
    inertia: float = 1.0
    aileron: float = 1.0
    elevator: float = 1.0
    thrust: float = 1.0
    cg_aft_m: float = 0.0
    random_pct: float = 0.0
    random_cg_m: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value):
                raise PerturbError(f"aircraft.perturb.{f.name} must be a finite number (got {value!r})")
            object.__setattr__(self, f.name, float(value))
        for name in FACTORS:
            if getattr(self, name) <= 0:
                raise PerturbError(f"aircraft.perturb.{name} must be a scale factor > 0 (got {getattr(self, name):g})")
        if not 0 <= self.random_pct <= MAX_RANDOM_PCT:
            raise PerturbError(f"aircraft.perturb.random_pct must lie in [0, {MAX_RANDOM_PCT:g}] (got {self.random_pct:g})")
        if self.random_cg_m < 0:
            raise PerturbError(f"aircraft.perturb.random_cg_m must be >= 0 (got {self.random_cg_m:g})")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> "Perturbation":
        d = dict(d or {})
        known = [f.name for f in fields(cls)]
        unknown = [k for k in d if k not in known]
        if unknown:
            raise PerturbError(f"aircraft.perturb.{unknown[0]}: unknown key (allowed: {', '.join(known)})")
        return cls(**d)

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def is_random(self) -> bool:
        return self.random_pct > 0 or self.random_cg_m > 0

    @property
    def is_nominal(self) -> bool:
        return self == Perturbation()

    def fixed(self) -> "Perturbation":
        """The factors without the random spread (what every draw is centred on)."""
        return replace(self, random_pct=0.0, random_cg_m=0.0)

    def draw(self, rng: np.random.Generator) -> "Perturbation":
        """One aircraft: each factor times U(1 - p, 1 + p), p = random_pct / 100, the CG shift plus
        U(-random_cg_m, random_cg_m); always six draws, in a fixed order, so a seed gives one aircraft."""
        u = rng.uniform(-1.0, 1.0, len(FACTORS) + 1)
        p = self.random_pct / 100.0
        factors = {name: getattr(self, name) * (1.0 + p * x) for name, x in zip(FACTORS, u)}
        return replace(self.fixed(), **factors, cg_aft_m=self.cg_aft_m + self.random_cg_m * u[-1])

    def changes(self) -> dict:
        """The keys that differ from the nominal model (``{}`` for the model itself)."""
        nominal = Perturbation()
        return {k: v for k, v in self.as_dict().items() if v != getattr(nominal, k)}

    def label(self) -> str:
        """``mass 1.2, cg_aft_m 0.01``; ``nominal`` when nothing changes."""
        return ", ".join(f"{k} {v:g}" for k, v in self.changes().items()) or "nominal"


def perturb_rng(seed: int) -> np.random.Generator:
    """The generator of a reset's aircraft draw: its own stream of the reset seed, so drawing an
    aircraft never moves the draws of the start, the setpoint or the wind."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x9E7]))


# ------------------------------------------------------------------------------ applying to JSBSim


def apply(fdm, p: Perturbation, aircraft: str) -> None:
    """Set ``p`` (its fixed part) on a freshly loaded ``fdm``, before its initial condition runs."""
    pm = fdm.get_property_manager()
    for name, prop in SCALE_PROPERTIES.items():
        value = getattr(p, name)
        if pm.hasNode(prop):
            fdm[prop] = value
        elif value != 1.0:
            raise PerturbError(f"aircraft.perturb.{name}: not supported on {aircraft} "
                               f"(its JSBSim model has no property {prop})")
    if p.mass == 1.0 and p.inertia == 1.0 and p.cg_aft_m == 0.0:
        return  # the ballast stays massless: the nominal model, bit for bit
    if not pm.hasNode(BALLAST_COUNT):
        key = next(k for k, off in (("mass", p.mass != 1), ("inertia", p.inertia != 1), ("cg_aft_m", True)) if off)
        raise PerturbError(f"aircraft.perturb.{key}: not supported on {aircraft} (its JSBSim model has no "
                           f"ballast point masses, {BALLAST_COUNT})")
    first = _first_ballast(fdm, int(fdm[BALLAST_COUNT]))
    fdm.run_ic()  # JSBSim forms the mass properties (read below) only when its models first run
    weights_lbs, locations_in = ballast(_mass_properties(fdm), p)
    for k, (w, loc) in enumerate(zip(weights_lbs, locations_in)):
        i = first + k
        suffix = "" if i == 0 else f"[{i}]"
        fdm[f"inertia/pointmass-weight-lbs{suffix}"] = w
        for axis, value in zip("XYZ", loc):
            fdm[f"inertia/pointmass-location-{axis}-inches{suffix}"] = value


def check_random(fdm, p: Perturbation, aircraft: str) -> None:
    """A random spread draws every factor (``random_pct``) or the CG (``random_cg_m``): refuse it
    at load, not at the first reset, on a model that lacks what the draws would set."""
    pm = fdm.get_property_manager()
    if p.random_pct > 0:
        missing = [prop for prop in (*SCALE_PROPERTIES.values(), BALLAST_COUNT) if not pm.hasNode(prop)]
        if missing:
            raise PerturbError(f"aircraft.perturb.random_pct: not supported on {aircraft} "
                               f"(its JSBSim model has no property {missing[0]})")
    if p.random_cg_m > 0 and not pm.hasNode(BALLAST_COUNT):
        raise PerturbError(f"aircraft.perturb.random_cg_m: not supported on {aircraft} "
                           f"(its JSBSim model has no ballast point masses, {BALLAST_COUNT})")


def _first_ballast(fdm, count: int) -> int:
    """The ballast points are the model's last ``count`` point masses."""
    pm = fdm.get_property_manager()
    n = 0
    while pm.hasNode(f"inertia/pointmass-weight-lbs[{n}]" if n else "inertia/pointmass-weight-lbs"):
        n += 1
    if n < count:
        raise PerturbError(f"aircraft.perturb: the model declares {count} ballast points but has {n} point masses")
    return n - count


@dataclass(frozen=True)
class MassProperties:
    """What JSBSim holds after a load, with the ballast massless (structural frame: x aft)."""

    mass_slug: float
    cg_in: np.ndarray       # structural frame, inches
    inertia_slug_ft2: np.ndarray  # 3x3 body-axis tensor about the CG, as FGMassBalance::GetJ


def _mass_properties(fdm) -> MassProperties:
    mb = fdm.get_mass_balance()
    with warnings.catch_warnings():  # jsbsim's binding hands out numpy.matrix objects
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        cg_in, inertia = np.asarray(mb.get_xyz_cg()).reshape(3), np.asarray(mb.get_J()).reshape(3, 3)
    return MassProperties(fdm["inertia/weight-lbs"] * SLUG_PER_LB, np.array(cg_in), np.array(inertia))


def target_inertia(nominal: np.ndarray, p: Perturbation) -> np.ndarray:
    """The tensor about the new CG: the nominal one times ``inertia`` (mass and CG shift leave it)."""
    return nominal * p.inertia


def _unit_tensor(s_ft: np.ndarray) -> np.ndarray:
    """Inertia of a unit mass at ``s_ft`` from the CG, body axes. x and z flip together between the
    structural and body frames, so every entry, the xz product included, is the same in both."""
    return float(s_ft @ s_ft) * np.eye(3) - np.outer(s_ft, s_ft)


def ballast(nominal: MassProperties, p: Perturbation) -> tuple[list[float], list[np.ndarray]]:
    """Weights (lbs) and structural locations (inches) of ten point masses that give total mass
    ``mass`` x nominal, the CG ``cg_aft_m`` aft of the nominal, and ``inertia`` x the nominal
    tensor about that CG.

    About the new CG c' (arm L): one mass at c' (mass), one at c' + L x (first moment: moves the
    CG), and pairs at c' ± L y, ± L z, ± L x and ± L (x + z)/sqrt 2, which add no first moment
    and each a known diagonal (the last also the xz product): five linear equations, solved.
    """
    big_l = BALLAST_ARM_FT
    shift_ft = p.cg_aft_m * FT_PER_M
    m = nominal.mass_slug
    # The nominal mass seen from c': its tensor about c' by the parallel axis theorem.
    d_ft = np.array([-shift_ft, 0.0, 0.0])  # nominal CG from c' (structural; the sign drops out of P)
    needed = target_inertia(nominal.inertia_slug_ft2, p) - nominal.inertia_slug_ft2 - m * _unit_tensor(d_ft)
    w_shift = m * shift_ft / big_l  # its first moment w L balances the nominal mass's -m shift
    w_xz = -2.0 * needed[0, 2] / big_l ** 2
    rest = np.diag(needed) - w_shift * big_l ** 2 * np.array([0, 1, 1]) - w_xz * big_l ** 2 * np.array([0.5, 1, 0.5])
    total = rest.sum() / (2 * big_l ** 2)
    w_x, w_y, w_z = (total - rest / big_l ** 2)
    w_centre = m * (p.mass - 1.0) - w_shift - w_x - w_y - w_z - w_xz
    c_in = nominal.cg_in + np.array([p.cg_aft_m * FT_PER_M * IN_PER_FT, 0.0, 0.0])
    arm_in = big_l * IN_PER_FT
    e = np.eye(3)
    diag_xz = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
    points = [(w_centre, c_in), (w_shift, c_in + arm_in * e[0])]
    for w, direction in ((w_y, e[1]), (w_z, e[2]), (w_x, e[0]), (w_xz, diag_xz)):
        points += [(w / 2, c_in + arm_in * direction), (w / 2, c_in - arm_in * direction)]
    return [w / SLUG_PER_LB for w, _ in points], [loc for _, loc in points]


__all__ = ["Perturbation", "PerturbError", "apply", "check_random", "ballast", "perturb_rng", "FACTORS", "SCALE_PROPERTIES"]
