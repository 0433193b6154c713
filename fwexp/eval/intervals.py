"""How well a success rate is measured: Wilson's binomial interval, and verdicts that respect it.

A success rate of k flights in n is a binomial estimate; with n = 30 one flight moves it 3.3
points. Wilson's score interval (Wilson 1927; Newcombe 1998, method 3) keeps its coverage near
the nominal 95 % for small n and for rates near 0 or 1, where the normal interval p ± z·se fails
(it gives [1, 1] for 30 of 30). A few lines of arithmetic: no statistics package needed.

A claim compares two controllers. Its verdict is "supported" or "contradicted" only where their
intervals do not overlap, both over the flights (pooled over seeds) and over the seeds (mean ±
sample std, when both have more than one seed): a difference inside either is "not resolved".
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

Z_95 = 1.959963984540054  # the standard normal's 97.5 % quantile: a two-sided 95 % interval


def wilson(successes: int, flights: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson's score interval (low, high) of a success fraction, ``successes`` of ``flights``."""
    if flights <= 0 or not 0 <= successes <= flights:
        raise ValueError(f"wilson: need 0 <= successes <= flights, flights > 0 (got {successes} of {flights})")
    p, z2 = successes / flights, z * z
    centre = (p + z2 / (2 * flights)) / (1 + z2 / flights)
    half = z / (1 + z2 / flights) * math.sqrt(p * (1 - p) / flights + z2 / (4 * flights * flights))
    # at 0 or all successes a bound is exactly 0 or 1: not a rounding of it
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == flights else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True)
class Rate:
    """A success rate measured over seeds: the successes and flights of each seed's evaluation."""

    successes: tuple[int, ...]
    flights: tuple[int, ...]

    @classmethod
    def of(cls, fractions: Sequence[float], flights: Sequence[int]) -> "Rate":
        """From metrics.json fractions (successes / flights) and each one's flights."""
        return cls(tuple(round(f * n) for f, n in zip(fractions, flights)), tuple(int(n) for n in flights))

    @property
    def seeds(self) -> int:
        return len(self.flights)

    @property
    def pooled(self) -> float:
        return sum(self.successes) / sum(self.flights)

    @property
    def interval(self) -> tuple[float, float]:
        """Wilson's 95 % interval over every seed's flights together."""
        return wilson(sum(self.successes), sum(self.flights))

    @property
    def per_seed(self) -> tuple[float, ...]:
        return tuple(k / n for k, n in zip(self.successes, self.flights))

    @property
    def mean_std(self) -> tuple[float, float]:
        """Mean and sample std of the seeds' rates (std 0 for one seed)."""
        rates = self.per_seed
        mean = sum(rates) / len(rates)
        std = math.sqrt(sum((r - mean) ** 2 for r in rates) / (len(rates) - 1)) if len(rates) > 1 else 0.0
        return mean, std

    def text(self) -> str:
        """``89 ± 1 [86, 92]`` in %: the seeds' mean ± std (the mean alone for one seed), then the
        flights' 95 % interval."""
        mean, std = self.mean_std
        low, high = self.interval
        spread = f" ± {100 * std:.0f}" if self.seeds > 1 else ""
        return f"{100 * mean:.0f}{spread} [{100 * low:.0f}, {100 * high:.0f}]"


def _apart(a: tuple[float, float], b: tuple[float, float]) -> int:
    """+1 when range a lies wholly above b, -1 wholly below, 0 when they overlap."""
    return 1 if a[0] > b[1] else -1 if a[1] < b[0] else 0


def compare(claimed: Rate, against: Rate) -> str:
    """The verdict on "``claimed`` succeeds more often than ``against``": ``supported``,
    ``contradicted`` (it succeeds less often) or ``not resolved`` (the intervals overlap)."""
    flights = _apart(claimed.interval, against.interval)
    seeds = flights
    if claimed.seeds > 1 and against.seeds > 1:
        (ma, sa), (mb, sb) = claimed.mean_std, against.mean_std
        seeds = _apart((ma - sa, ma + sa), (mb - sb, mb + sb))
    if flights == seeds == 1:
        return "supported"
    if flights == seeds == -1:
        return "contradicted"
    return "not resolved"
