"""The reward curriculum of Zhen et al. (2020): μ shrinks as training goes, λ may adapt.

A :class:`Curriculum` is a μ schedule (one small class per kind, registered by name in
:data:`SCHEDULES`) plus an optional :class:`LambdaAdapter`. Time-driven schedules are pure
functions of the timestep count; the ``gated`` schedule and the λ adapter move on the
periodic evaluation's per-channel errors (:meth:`Curriculum.observe`). Every piece has
``state_dict()`` / ``load_state_dict()``, so a resumed run continues where it stopped.

Configured by ``reward.schedule`` (``conf/reward/curriculum.yaml``); ``reward=paper`` has no
schedule, which means ``constant``: the paper's fixed μ and λ.
"""
from __future__ import annotations

import math
from typing import Mapping

from fwexp.envs.channels import BAND, CHANNELS

SCHEDULES: dict[str, type["MuSchedule"]] = {}


def register(name: str):
    """Class decorator: make a schedule available as ``reward.schedule.name: <name>``."""
    def wrap(cls):
        cls.name = name
        SCHEDULES[name] = cls
        return cls
    return wrap


class MuSchedule:
    """μ per channel as a function of training progress; starts at the reward's μ.

    :param start_mu: μ at timestep 0 per channel (the reward's ``mu``).
    :param total_timesteps: the training budget (time-driven schedules scale to it).
    """

    name = ""
    keys: tuple[str, ...] = ()  # reward.schedule keys this kind reads

    def __init__(self, start_mu: Mapping[str, float], total_timesteps: int, **options):
        self.start = {c: float(start_mu[c]) for c in CHANNELS}
        self.total_timesteps = int(total_timesteps)

    def mu(self, timesteps: int) -> dict:
        return dict(self.start)

    def observe(self, errors: Mapping[str, float]) -> None:
        """Per-channel evaluation errors (RMSE, deg / deg / m/s); only gated schedules use them."""

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: Mapping) -> None:
        pass


def _end_mu(end_mu, start: Mapping[str, float]) -> dict:
    """Validated end (or floor) values: 0 < end <= start for every channel."""
    end = dict(end_mu or {})
    missing = [c for c in CHANNELS if c not in end]
    if missing or set(end) - set(CHANNELS):
        raise ValueError(f"reward.schedule.end_mu: needs exactly {', '.join(CHANNELS)} (got {sorted(end)})")
    for c in CHANNELS:
        value = float(end[c])
        if not (0 < value <= start[c]):
            raise ValueError(f"reward.schedule.end_mu.{c} must be in (0, mu.{c}={start[c]}] (got {value})")
        end[c] = value
    return end


@register("constant")
class ConstantMu(MuSchedule):
    """The paper's fixed μ (``reward=paper``)."""


class _TimeSchedule(MuSchedule):
    """μ moves from ``start`` to ``end_mu`` between the budget fractions ``span`` = [a, b]."""

    keys = ("end_mu", "span")

    def __init__(self, start_mu, total_timesteps, end_mu=None, span=(0.0, 1.0)):
        super().__init__(start_mu, total_timesteps)
        self.end = _end_mu(end_mu, self.start)
        a, b = (float(x) for x in span)
        if not (0.0 <= a < b <= 1.0):
            raise ValueError(f"reward.schedule.span must be [a, b] with 0 <= a < b <= 1 (got {list(span)})")
        self.span = (a, b)

    def fraction(self, timesteps: int) -> float:
        """How far along the move is, 0..1."""
        a, b = self.span
        progress = timesteps / max(self.total_timesteps, 1)
        return min(max((progress - a) / (b - a), 0.0), 1.0)


@register("linear")
class LinearMu(_TimeSchedule):
    """μ(t) = start + (end - start) f, f the fraction of the span done."""

    def mu(self, timesteps: int) -> dict:
        f = self.fraction(timesteps)
        return {c: self.start[c] + (self.end[c] - self.start[c]) * f for c in CHANNELS}


@register("exponential")
class ExponentialMu(_TimeSchedule):
    """μ(t) = start (end / start)^f: the same factor per timestep, finer steps near the end."""

    def mu(self, timesteps: int) -> dict:
        f = self.fraction(timesteps)
        return {c: self.start[c] * (self.end[c] / self.start[c]) ** f for c in CHANNELS}


@register("gated")
class GatedMu(MuSchedule):
    """Shrink a channel's μ by ``gate.factor`` each evaluation whose error on that channel is
    below ``gate.fraction`` · μ, never below ``end_mu`` (the floor)."""

    keys = ("end_mu", "gate")

    def __init__(self, start_mu, total_timesteps, end_mu=None, gate=None):
        super().__init__(start_mu, total_timesteps)
        self.floor = _end_mu(end_mu, self.start)
        gate = dict(gate or {})
        unknown = set(gate) - {"fraction", "factor"}
        if unknown:
            raise ValueError(f"reward.schedule.gate: unknown {sorted(unknown)} (allowed: factor, fraction)")
        self.fraction, self.factor = float(gate.get("fraction", 0.5)), float(gate.get("factor", 0.8))
        if not self.fraction > 0:
            raise ValueError(f"reward.schedule.gate.fraction must be > 0 (got {self.fraction})")
        if not 0 < self.factor < 1:
            raise ValueError(f"reward.schedule.gate.factor must be in (0, 1) (got {self.factor})")
        self.current = dict(self.start)

    def mu(self, timesteps: int) -> dict:
        return dict(self.current)

    def observe(self, errors: Mapping[str, float]) -> None:
        for c in CHANNELS:
            error = errors.get(c, math.nan)
            if math.isfinite(error) and error < self.fraction * self.current[c]:
                self.current[c] = max(self.current[c] * self.factor, self.floor[c])

    def state_dict(self) -> dict:
        return {"mu": dict(self.current)}

    def load_state_dict(self, state: Mapping) -> None:
        self.current = {c: float(state["mu"][c]) for c in CHANNELS}


class LambdaAdapter:
    """The paper's λ rule: raise λ of the worst-tracked channel, keeping Σλ fixed.

    At each evaluation the channel with the largest error relative to its success band
    (:data:`fwexp.envs.channels.BAND`) takes ``step`` from the others, shared equally, none going
    below ``min``, if that relative error exceeds ``above`` (the paper raises λ of a channel it
    "can't control precisely"; 0: every evaluation). Σλ never changes, so the reward stays in [-Σλ, 0].

    :param lam: starting λ per channel (the reward's ``lam``).
    :param step: λ moved per evaluation; 0 turns the rule off.
    :param min: the smallest λ a channel may be left with.
    :param above: the worst channel's RMSE, in success bands, beyond which λ moves.
    """

    def __init__(self, lam: Mapping[str, float], step: float = 0.0, min: float = 0.1,  # noqa: A002 (config key)
                 above: float = 0.0):
        self.lam = {c: float(lam[c]) for c in CHANNELS}
        self.step, self.min, self.above = float(step), float(min), float(above)
        if self.step < 0 or self.min < 0 or self.above < 0:
            raise ValueError(f"reward.schedule.lam_adapt: step, min and above must be >= 0 "
                             f"(got {self.step:g}, {self.min:g}, {self.above:g})")

    def observe(self, errors: Mapping[str, float]) -> None:
        relative = {c: errors.get(c, math.nan) / BAND[c] for c in CHANNELS}
        if self.step == 0 or not all(math.isfinite(v) for v in relative.values()):
            return
        worst = max(CHANNELS, key=lambda c: relative[c])
        if relative[worst] <= self.above:  # every channel precise enough: λ stays
            return
        others = [c for c in CHANNELS if c != worst]
        give = {c: min(self.step / len(others), max(self.lam[c] - self.min, 0.0)) for c in others}
        for c in others:
            self.lam[c] -= give[c]
        self.lam[worst] += sum(give.values())

    def state_dict(self) -> dict:
        return {"lam": dict(self.lam)}

    def load_state_dict(self, state: Mapping) -> None:
        self.lam = {c: float(state["lam"][c]) for c in CHANNELS}


class TaskRange:
    """Bøhn et al.'s task curriculum: the env's initial and setpoint ranges start at ``start`` of
    their width about their midpoints and widen by ``step`` at each periodic evaluation whose
    all-channel success reaches ``success``, up to the full ranges (level 1).

    :param start: the first level, in (0, 1]; 1: the full ranges from the start (no curriculum).
    :param step: the level gained per passed evaluation, >= 0.
    :param success: the all-channel success rate (0..1) an evaluation must reach.
    """

    def __init__(self, start: float = 1.0, step: float = 0.1, success: float = 0.8):
        self.level, self.step, self.success = float(start), float(step), float(success)
        where = "train.task_curriculum"
        if not 0.0 < self.level <= 1.0:
            raise ValueError(f"{where}.start must be in (0, 1] (got {start})")
        if self.step < 0:
            raise ValueError(f"{where}.step must be >= 0 (got {step})")
        if not 0.0 <= self.success <= 1.0:
            raise ValueError(f"{where}.success must be in [0, 1] (got {success})")

    def observe(self, success_all: float) -> None:
        if math.isfinite(success_all) and success_all >= self.success:
            self.level = min(self.level + self.step, 1.0)

    def state_dict(self) -> dict:
        return {"level": self.level}

    def load_state_dict(self, state: Mapping) -> None:
        self.level = float(state["level"])


class Curriculum:
    """A μ schedule, a λ adapter and a task range: the values the callback pushes into every sub-env.

    :param schedule: the μ schedule.
    :param adapter: the λ rule (with ``step`` 0 it keeps λ fixed).
    :param task_range: the task's range level (start 1: the full ranges throughout).
    """

    def __init__(self, schedule: MuSchedule, adapter: LambdaAdapter, task_range: TaskRange | None = None):
        self.schedule, self.adapter = schedule, adapter
        self.task_range = task_range or TaskRange()

    def params(self, timesteps: int) -> dict:
        """``{"mu": {...}, "lam": {...}}`` at ``timesteps``, as ``set_reward_params`` takes them,
        and ``task_level``, as ``set_task_level`` takes it."""
        return {"mu": self.schedule.mu(timesteps), "lam": dict(self.adapter.lam), "task_level": self.task_range.level}

    def observe(self, errors: Mapping[str, float], success_all: float = math.nan) -> None:
        """Feed one periodic evaluation's per-channel RMSE (roll, pitch deg; airspeed m/s) and
        its all-channel success rate."""
        self.schedule.observe(errors)
        self.adapter.observe(errors)
        self.task_range.observe(success_all)

    def state_dict(self) -> dict:
        return {"schedule": self.schedule.name, "mu": self.schedule.state_dict(), "lam": self.adapter.state_dict(),
                "task": self.task_range.state_dict()}

    def load_state_dict(self, state: Mapping) -> None:
        if state["schedule"] != self.schedule.name:
            raise ValueError(f"reward.schedule.name: the checkpoint's curriculum is '{state['schedule']}', "
                             f"the config's '{self.schedule.name}'")
        self.schedule.load_state_dict(state["mu"])
        self.adapter.load_state_dict(state["lam"])
        if "task" in state:  # checkpoints from before the task range trained on the full ranges
            self.task_range.load_state_dict(state["task"])


def build_curriculum(reward: Mapping, total_timesteps: int, task_range: Mapping | None = None) -> Curriculum:
    """The curriculum of a ``conf/reward`` mapping (plain data); ``constant`` without a schedule.

    :param reward: ``{mu, lam, schedule?, ...}``; ``schedule.name`` picks from :data:`SCHEDULES`.
    :param total_timesteps: the training budget.
    :param task_range: ``train.task_curriculum`` ({start, step, success}: :class:`TaskRange`), or None.
    """
    task = dict(task_range or {})
    unknown = set(task) - {"start", "step", "success"}
    if unknown:
        raise ValueError(f"train.task_curriculum: unknown {sorted(unknown)} (allowed: start, step, success)")
    spec = dict(reward.get("schedule") or {"name": "constant"})
    name = spec.pop("name", None)
    if name not in SCHEDULES:
        raise ValueError(f"reward.schedule.name: unknown '{name}' (allowed: {', '.join(SCHEDULES)})")
    lam_adapt = dict(spec.pop("lam_adapt", None) or {})
    known = {k for cls in SCHEDULES.values() for k in cls.keys}
    unknown = set(spec) - known
    if unknown:
        raise ValueError(f"reward.schedule: unknown {sorted(unknown)} (allowed: name, lam_adapt, {', '.join(sorted(known))})")
    unknown = set(lam_adapt) - {"step", "min", "above"}
    if unknown:
        raise ValueError(f"reward.schedule.lam_adapt: unknown {sorted(unknown)} (allowed: above, min, step)")
    cls = SCHEDULES[name]
    schedule = cls(reward["mu"], total_timesteps, **{k: v for k, v in spec.items() if k in cls.keys})
    return Curriculum(schedule, LambdaAdapter(reward["lam"], **lam_adapt), TaskRange(**task))
