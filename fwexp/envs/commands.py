"""The action's map onto the aircraft's command channels: checked, clipped to [-1, 1], then
linear onto each channel's command range."""
from __future__ import annotations

import math
from collections import deque
from typing import Any, Mapping

import gymnasium as gym
import numpy as np

from fwexp.sim.aircraft import AircraftSpec
from fwexp.sim.simulation import Simulation


def by_channel_name(value: Mapping, names, where: str) -> list:
    """A mapping by action channel name (``{default: -1.0, throttle: -0.5}``, which holds for any
    aircraft) as one value per channel in ``names`` order, ``default`` for the channels it does not
    name; ValueError naming ``where`` for an unknown channel or one left without a value."""
    unknown = [k for k in value if k != "default" and k not in names]
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: not a channel of this aircraft (channels: "
                         f"{', '.join(names)}; 'default' for the others)")
    missing = [c for c in names if c not in value]
    if missing and "default" not in value:
        raise ValueError(f"{where}: no value for {', '.join(missing)} (name them or give 'default')")
    return [value.get(c, value.get("default")) for c in names]


class Commands:
    """``Box(-1, 1, (n_channels,))`` onto the channels' ``[min, max]``; :meth:`bind` to a loaded FDM.

    ``last`` is the action commanded last, after its clip (plain floats: on 3-4 values they beat numpy).
    ``delay_steps`` (0: none) holds each command that many control steps before the surfaces get
    it (an actuator's and a link's delay; the first steps fly the trim): ``last`` is then what was
    commanded, not yet flown, as the observation's previous action and the smoothness term read it.
    :meth:`draw_delay` sets it for an episode from ``delay_range`` ((min, max) steps; (0, 0): none).
    ``charge_sample``: :meth:`apply` returns the change of the action as handed to it, before its
    clip (a learner's unclipped sample: exploration's noise costs as much at a bound as inside),
    instead of the change of the action applied. :meth:`weigh_changes` gives each channel's change a
    factor in that sum (``reward.smoothness.weights``).
    """

    def __init__(self, aircraft: AircraftSpec, charge_sample: bool = False, delay_range: tuple[int, int] = (0, 0)):
        self.aircraft = aircraft
        self.names = aircraft.channel_names
        self._lo = np.array([c.min for c in aircraft.channels])
        self._span = np.array([c.max - c.min for c in aircraft.channels])
        self._lo_list, self._half_list = self._lo.tolist(), (0.5 * self._span).tolist()
        self._set: list = []
        self.last = [0.0] * len(self.names)
        self.charge_sample = bool(charge_sample)
        self._last_sample = self.last
        self.delay_steps = 0
        self.delay_range = delay_range
        self._delay_rng: np.random.Generator | None = None
        self._pending: deque = deque()  # the commands not yet flown, oldest first (delay_steps of them)
        self._change_weights: list | None = None  # per channel, in names order; None: each change counts once
        self.space = gym.spaces.Box(-1.0, 1.0, (len(self.names),), dtype=np.float32)

    def weigh_changes(self, weights: Mapping[str, float] | None) -> None:
        """The factor of each channel's change in :meth:`apply`'s sum, {channel: factor}, 1 if not
        named (``reward.smoothness.weights``; its values checked by the reward); None: 1 each."""
        self._change_weights = None if weights is None else [
            float(w) for w in by_channel_name({"default": 1.0, **weights}, self.names, "reward.smoothness.weights")]

    def bind(self, sim: Simulation) -> None:
        """Setters of this FDM's channel properties (stale after a reload)."""
        self._set = [sim.setter(c.property) for c in self.aircraft.channels]

    def values(self, action: Any) -> list:
        """The action as floats, one per channel, finite; else ValueError naming the channel."""
        if type(action) is np.ndarray and action.ndim == 1 and action.dtype.char in "fd":
            values = action.tolist()  # what a policy gives: plain floats at once, no copy through float64
        else:
            try:
                values = np.asarray(action, dtype=np.float64).reshape(-1).tolist()
            except (TypeError, ValueError):
                raise ValueError(f"action must be numbers, one per channel ({', '.join(self.names)}); "
                                 f"got {action!r}") from None
        if len(values) != len(self.names):
            raise ValueError(f"action has shape {np.shape(action)}, expected ({len(self.names)},) "
                             f"({', '.join(self.names)})")
        if not math.isfinite(sum(values)):  # one cheap check on the hot path; finite values can overflow it
            bad = next((i for i, v in enumerate(values) if not math.isfinite(v)), None)
            if bad is not None:
                raise ValueError(f"action for channel '{self.names[bad]}' is {values[bad]} (must be finite)")
        return values

    def apply(self, action: Any) -> float:
        """Check ``action``, clip it to [-1, 1] and write each channel's command; returns the summed
        absolute change from the last action (the reward's smoothness term): of the applied
        action, or of the action as handed with ``charge_sample``; each channel's times its factor
        of :meth:`weigh_changes`, if set."""
        values = self.values(action)
        clipped = [-1.0 if v < -1.0 else 1.0 if v > 1.0 else v for v in values]
        flown = clipped
        if self.delay_steps:
            self._pending.append(clipped)
            flown = self._pending.popleft()
        for set_cmd, lo, half, v in zip(self._set, self._lo_list, self._half_list, flown):
            set_cmd(lo + half * (v + 1.0))
        if self.charge_sample:
            now, before = values, self._last_sample
            self._last_sample = values
        else:
            now, before = clipped, self.last
        self.last = clipped
        if self._change_weights is None:
            return sum([abs(a - b) for a, b in zip(now, before)])
        return sum([w * abs(a - b) for w, a, b in zip(self._change_weights, now, before)])

    def draw_delay(self, seed: int | None) -> None:
        """This episode's delay: fixed, or drawn from ``delay_range`` on a stream of its own of the
        reset seed (no other draw of the env moves); before :meth:`hold`."""
        lo, hi = self.delay_range
        if lo == hi:
            self.delay_steps = lo
            return
        if seed is not None or self._delay_rng is None:
            self._delay_rng = np.random.default_rng(None if seed is None else np.random.SeedSequence([int(seed), 0xDE1]))
        self.delay_steps = int(self._delay_rng.integers(lo, hi + 1))

    def hold(self, commands: Mapping[str, float]) -> None:
        """``last`` becomes the action that gives ``commands`` (channel -> property value), clipped."""
        values = np.array([commands[c] for c in self.names])
        self.last = np.clip(2.0 * (values - self._lo) / self._span - 1.0, -1.0, 1.0).tolist()
        self._last_sample = self.last
        self._pending = deque([self.last] * self.delay_steps)  # the delay's first steps fly the trim
