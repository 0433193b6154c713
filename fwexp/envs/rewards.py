"""The paper's tracking reward, eq. (9): R = -sum_i clip(|error_i| / mu_i, 0, lambda_i)."""
from __future__ import annotations

from typing import Mapping

import numpy as np

from fwexp.envs.channels import CHANNELS  # errors in deg, deg, m/s
PAPER_MU = {"roll": 50.0, "pitch": 25.0, "airspeed": 40.0}
PAPER_LAMBDA = {"roll": 0.5, "pitch": 0.25, "airspeed": 0.25}


class TrackingReward:
    """Clipped, normalised absolute tracking errors; ``mu`` and ``lam`` can change at run time.

    :param mu: error scale per channel (roll and pitch in deg, airspeed in m/s), > 0
    :param lam: cap of each channel's penalty, >= 0
    """

    def __init__(self, mu: Mapping[str, float] | None = None, lam: Mapping[str, float] | None = None):
        self.mu = [PAPER_MU[c] for c in CHANNELS]  # plain lists: 3 values, on the hot path
        self.lam = [PAPER_LAMBDA[c] for c in CHANNELS]
        self.set(mu=mu, lam=lam)

    def set(self, mu: Mapping[str, float] | None = None, lam: Mapping[str, float] | None = None) -> None:
        """Change mu and/or lambda for some channels; the curriculum calls this through the VecEnv."""
        for values, target, name, ok in ((mu, self.mu, "mu", lambda v: v > 0), (lam, self.lam, "lam", lambda v: v >= 0)):
            for key, value in dict(values or {}).items():
                if key not in CHANNELS:
                    raise ValueError(f"reward.{name}.{key}: unknown channel (allowed: {', '.join(CHANNELS)})")
                value = float(value)
                if not (np.isfinite(value) and ok(value)):
                    rule = "> 0" if name == "mu" else ">= 0"
                    raise ValueError(f"reward.{name}.{key} must be finite and {rule} (got {value})")
                target[CHANNELS.index(key)] = value

    def params(self) -> dict:
        return {"mu": dict(zip(CHANNELS, self.mu)), "lam": dict(zip(CHANNELS, self.lam))}

    def __call__(self, errors) -> tuple[float, list]:
        """Reward and its per-channel parts (each <= 0) for errors in CHANNELS order."""
        parts = [-min(abs(e) / mu, lam) for e, mu, lam in zip(errors, self.mu, self.lam)]
        return sum(parts), parts

    @property
    def worst(self) -> float:
        return -sum(self.lam)


def load_reward(reward) -> TrackingReward:
    if isinstance(reward, TrackingReward):
        return reward
    if reward is None:
        return TrackingReward()
    d = dict(reward)
    unknown = set(d) - {"mu", "lam"}
    if unknown:
        raise ValueError(f"unknown reward key(s) {sorted(unknown)} (allowed: lam, mu)")
    return TrackingReward(mu=d.get("mu"), lam=d.get("lam"))
