"""The paper's tracking reward, eq. (9): R = -sum_i clip(|error_i| / mu_i, 0, lambda_i),
plus Bøhn et al.'s optional action-smoothness term.

Scale: the tracking part lies in [-sum(lam), 0] (the paper's lam sum to 1, so [-1, 0]); the
smoothness part, ``-min(sum_k |a_k,t - a_k,t-1| / smoothness.mu, smoothness.lam)``, lies in
[-smoothness.lam, 0]. The whole reward is therefore in [-(sum(lam) + 3 band + smoothness.lam), 0]
(``band`` below, 0 unless set); keep that sum at 1 (e.g. lam 0.45/0.225/0.225 with smoothness.lam 0.1) for the paper's range.

``band`` (0 in the paper) charges an error beyond a channel's success band (Bøhn et al.'s,
``fwexp.envs.channels``): ``-band * min(|error| / band_c - 1, 1)``, from 0 at the band's edge to
``-band`` at twice it, folded into that channel's part. Eq. (9) is linear in the error, so it pays
as much to hold pitch 2° closer as to bring airspeed 1 m/s back into its 2 m/s band; the success
metric counts only the second. This term makes leaving a band cost more than moving inside it.

``mean_s`` (none in the paper) makes a channel's term read its error's exponential mean over that
many seconds instead of the error itself (the mean starts at the episode's first error, as the
observation's ``<channel>_err_avg_*`` do): a gust shorter than the controller can answer then costs
nothing, an offset that lasts costs in full, as a PID's filtered airspeed loop sees it.

``huber`` (none in the paper) rounds a channel's term near zero: within ``h`` of the setpoint it
charges ``e² / 2h`` instead of ``|e|`` (beyond, ``|e| - h/2``), before the division by μ and the cap.
Eq. (9) charges the smallest error at the full rate, which pays a throttle to jump at any offset
and cycle about the setpoint; a quadratic floor, as a PID's or an LQR's cost, pays a response in
proportion to the error there.

``alive`` (0 in the paper) is added to every step that does not end the episode. Eq. (9) is
never positive, so without it an episode that ends early (a dive to the pitch limit) earns
more than one that flies on with any error: PPO learns to crash. With ``alive`` >= the worst
step penalty, flying on always pays.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from fwexp.envs.channels import BAND, CHANNELS  # errors in deg, deg, m/s
PAPER_MU = {"roll": 50.0, "pitch": 25.0, "airspeed": 40.0}
PAPER_LAMBDA = {"roll": 0.5, "pitch": 0.25, "airspeed": 0.25}
PAPER_SMOOTHNESS = {"mu": 1.0, "lam": 0.0, "charge": "flown", "weights": None}  # lam 0: off, eq. (9) as published
SMOOTHNESS_ON = ("flown", "sample")  # the action whose change is charged: as applied (clipped), or as the learner sampled it
REWARD_KEYS = ("mu", "lam", "smoothness", "alive", "band", "mean_s", "huber")  # what the env's reward takes; other reward.* keys are the trainer's
COMPONENTS = (*CHANNELS, "smoothness")  # names of the parts in info["reward_components"]


class TrackingReward:
    """Clipped, normalised absolute tracking errors; ``mu`` and ``lam`` can change at run time.

    :param mu: error scale per channel (roll and pitch in deg, airspeed in m/s), > 0
    :param lam: cap of each channel's penalty, >= 0
    :param smoothness: ``{mu, lam, charge, weights}`` of the action-change penalty: ``mu`` (> 0) is the summed
        change of the normalised actions in one control step at which it saturates (each channel's
        change times its factor in ``weights``, {action channel: factor}, 1 if not named), ``lam``
        (>= 0) its cap; lam 0 turns it off. ``charge``: ``flown`` charges the change of the action
        applied, after its clip to [-1, 1]; ``sample`` the change of the action as the learner
        sampled it (the env is handed it unclipped: LeanPPO's ``hand_samples``). Clipped, the
        noise of a mean beyond a bound costs nothing, so the penalty pays the policy to sit there.
    :param alive: constant added to every step that does not end the episode, >= 0.
    :param band: weight of the charge for an error beyond the channel's success band (module doc), >= 0; 0: off.
    :param mean_s: ``{channel: s}``: that channel's term reads its error's exponential mean with this
        time constant (module doc), > 0; channels left out read the error. The env calls
        :meth:`set_step` with its control step and :meth:`start` at each reset.
    :param huber: ``{channel: h}`` in the channel's unit: that channel's term is quadratic within h of
        zero (module doc), h > 0; channels left out charge ``|e|``.
    """

    def __init__(self, mu: Mapping[str, float] | None = None, lam: Mapping[str, float] | None = None,
                 smoothness: Mapping[str, float] | None = None, alive: float = 0.0, band: float = 0.0,
                 mean_s: Mapping[str, float] | None = None, huber: Mapping[str, float] | None = None):
        self.mu = [PAPER_MU[c] for c in CHANNELS]  # plain lists: 3 values, on the hot path
        self.lam = [PAPER_LAMBDA[c] for c in CHANNELS]
        self.smooth_mu, self.smooth_lam, self.smooth_charge, self.smooth_weights = (
            PAPER_SMOOTHNESS[k] for k in ("mu", "lam", "charge", "weights"))
        self.set(mu=mu, lam=lam)
        self.set_smoothness(smoothness)
        self.alive = _checked("reward.alive", alive, lambda v: v >= 0, ">= 0")
        self.band = _checked("reward.band", band, lambda v: v >= 0, ">= 0")
        self.bands = [BAND[c] for c in CHANNELS]
        self.mean_s = _per_channel("mean_s", mean_s, "> 0")
        self.huber = _per_channel("huber", huber, "> 0")
        self._huber = [self.huber.get(c) for c in CHANNELS] if self.huber else None
        self._gains: list | None = None  # per channel dt / mean_s (None: the raw error), once set_step has run
        self._means: list = [0.0] * len(CHANNELS)

    def set_step(self, dt_s: float) -> None:
        """The control step the means advance by; each ``mean_s`` must be at least it."""
        for c, tau in self.mean_s.items():
            if tau < dt_s:
                raise ValueError(f"reward.mean_s.{c} must be >= the control step {dt_s:g} s (got {tau:g})")
        self._gains = [dt_s / self.mean_s[c] if c in self.mean_s else None for c in CHANNELS] if self.mean_s else None

    def start(self, errors) -> None:
        """A new episode: each mean starts at its first error."""
        self._means = list(errors)

    def _read(self, errors) -> list:
        """The errors the terms read: the raw error, or for a ``mean_s`` channel its mean, advanced one step."""
        self._means = [e if k is None else m + k * (e - m) for m, e, k in zip(self._means, errors, self._gains)]
        return self._means

    def set(self, mu: Mapping[str, float] | None = None, lam: Mapping[str, float] | None = None) -> None:
        """Change mu and/or lambda for some channels; the curriculum calls this through the VecEnv."""
        for name, values, target, rule in (("mu", mu, self.mu, "> 0"), ("lam", lam, self.lam, ">= 0")):
            for key, value in _per_channel(name, values, rule).items():
                target[CHANNELS.index(key)] = value

    def set_smoothness(self, smoothness: Mapping[str, float] | None) -> None:
        d = dict(smoothness or {})
        unknown = set(d) - set(PAPER_SMOOTHNESS)
        if unknown:
            raise ValueError(f"reward.smoothness: unknown {sorted(unknown)} (allowed: {', '.join(sorted(PAPER_SMOOTHNESS))})")
        if "mu" in d:
            self.smooth_mu = _checked("reward.smoothness.mu", d["mu"], lambda v: v > 0, "> 0")
        if "lam" in d:
            self.smooth_lam = _checked("reward.smoothness.lam", d["lam"], lambda v: v >= 0, ">= 0")
        if "charge" in d:
            if d["charge"] not in SMOOTHNESS_ON:
                raise ValueError(f"reward.smoothness.charge must be one of {', '.join(SMOOTHNESS_ON)} (got {d['charge']!r})")
            self.smooth_charge = d["charge"]
        if "weights" in d:
            self.smooth_weights = _weights(d["weights"])

    def params(self) -> dict:
        return {"mu": dict(zip(CHANNELS, self.mu)), "lam": dict(zip(CHANNELS, self.lam)),
                "smoothness": {"mu": self.smooth_mu, "lam": self.smooth_lam, "charge": self.smooth_charge,
                               "weights": None if self.smooth_weights is None else dict(self.smooth_weights)}, "alive": self.alive, "band": self.band,
                "mean_s": dict(self.mean_s), "huber": dict(self.huber)}

    def __call__(self, errors, action_change: float = 0.0) -> tuple[float, list]:
        """Reward and its parts (each <= 0, in COMPONENTS order) for errors in CHANNELS order
        and the summed absolute change of the normalised actions over this step."""
        if self._gains is not None:
            errors = self._read(errors)
        elif self.mean_s:
            raise RuntimeError("reward.mean_s: set_step() was not called (the env calls it; a bare reward has no step)")
        charged = errors if self._huber is None else [_huber(e, h) for e, h in zip(errors, self._huber)]
        # -min(x, lam) spelt out: the same value without a call per channel on the hot path
        parts = [-(lam if lam < (x := abs(e) / mu) else x) for e, mu, lam in zip(charged, self.mu, self.lam)]
        if self.band:
            parts = [p - self.band * min(max(abs(e) / b - 1.0, 0.0), 1.0) for p, e, b in zip(parts, errors, self.bands)]
        parts.append(-min(action_change / self.smooth_mu, self.smooth_lam) if self.smooth_lam else 0.0)
        return sum(parts) + self.alive, parts

    @property
    def worst(self) -> float:
        return sum(self.worst_parts())

    def worst_parts(self) -> list:
        return [-lam - self.band for lam in self.lam] + [-self.smooth_lam]


def _checked(key: str, value, ok, rule: str) -> float:
    value = float(value)
    if not (np.isfinite(value) and ok(value)):
        raise ValueError(f"{key} must be finite and {rule} (got {value})")
    return value


def _weights(weights) -> dict | None:
    """``reward.smoothness.weights``, {action channel: factor >= 0}, checked but for the names (the env
    knows its aircraft's channels: :meth:`fwexp.envs.commands.Commands.weigh_changes`); None: 1 each."""
    if weights is None:
        return None
    if not isinstance(weights, Mapping):
        raise ValueError(f"reward.smoothness.weights must be a mapping {{channel: factor}} (got {weights!r})")
    return {str(c): _checked(f"reward.smoothness.weights.{c}", w, lambda v: v >= 0, ">= 0") for c, w in weights.items()}


_RULES = {"> 0": lambda v: v > 0, ">= 0": lambda v: v >= 0}


def _per_channel(name: str, values: Mapping[str, float] | None, rule: str) -> dict:
    """``{channel: value}`` with each value checked against ``rule`` (``"> 0"`` or ``">= 0"``), an
    unknown channel named: ``reward.<name>.<channel>``."""
    out = {}
    for key, value in dict(values or {}).items():
        if key not in CHANNELS:
            raise ValueError(f"reward.{name}.{key}: unknown channel (allowed: {', '.join(CHANNELS)})")
        out[key] = _checked(f"reward.{name}.{key}", value, _RULES[rule], rule)
    return out


def _huber(error: float, h: float | None) -> float:
    """The magnitude a term charges: |e|, or within h of zero e² / 2h (continuous, with its slope, at h)."""
    a = abs(error)
    if h is None:
        return a
    return a - 0.5 * h if a >= h else a * a / (2.0 * h)


def load_reward(reward) -> TrackingReward:
    if isinstance(reward, TrackingReward):
        return reward
    if reward is None:
        return TrackingReward()
    d = dict(reward)
    unknown = set(d) - set(REWARD_KEYS)
    if unknown:
        raise ValueError(f"unknown reward key(s) {sorted(unknown)} (allowed: {', '.join(sorted(REWARD_KEYS))})")
    return TrackingReward(mu=d.get("mu"), lam=d.get("lam"), smoothness=d.get("smoothness"), alive=d.get("alive", 0.0),
                          band=d.get("band", 0.0), mean_s=d.get("mean_s"), huber=d.get("huber"))
