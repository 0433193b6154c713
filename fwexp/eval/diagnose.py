"""How a controller flies, from an evaluation's ``trajectories.npz``: bang-bang actions, and why
segments miss the strict band.

    python -m fwexp.eval.diagnose outputs/evaluate/<date>/<time>/trajectories.npz [more.npz ...]

Per file, one line per channel:
- ``saturated``: the fraction of control steps with the normalised action at a bound
  (|a| >= ``SATURATED``): a throttle flown idle-or-full is near 1, a PID's well below;
- ``variation``: that channel's share of the control variation, (1/T) Σ |a_t − a_t−1| (1/s);
- for each tracked channel, the segments that end outside the band (strict success fails) split
  into **offset** (the error's mean over the last ``SUCCESS_HOLD_S`` is larger than its half
  peak-to-peak: a steady error) and **oscillating** (the rest: it swings through the band);
- ``response`` and ``holding``: each channel's variation and each tracked channel's RMSE over the
  ``RESPONSE_S`` after the start and after every setpoint change, and over the rest: a step's rise
  (where a roll RMSE lies) told from the hold (where a chattering throttle shows); with, per
  channel, its **reversals** in each response after a setpoint change: how often the action turns
  back by at least ``REVERSAL``, so a swing about the new setpoint is told from a move to it.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np

from fwexp.envs.channels import BAND, CHANNELS, KEYS, UNITS
from fwexp.eval.metrics import SUCCESS_HOLD_S

SATURATED = 0.98  # |normalised action| at which a step counts as at a bound
RESPONSE_S = 3.0  # s after a setpoint change counted as its response: a roll step's rise and settling lie in it
REVERSAL = 0.02  # normalised action units an action must turn back by to count a reversal (a noise floor)


@dataclass(frozen=True)
class SegmentEnds:
    """Segment ends of one channel over many flights: strict-band hits and the two ways to miss."""

    held: int
    offset: int
    oscillating: int
    mean_abs_error: float  # mean over segments of |mean error| in the last hold window

    @property
    def total(self) -> int:
        return self.held + self.offset + self.oscillating


def flights(npz) -> list[dict]:
    """The flights of a ``trajectories.npz`` as dicts of t_s, states, setpoints, actions."""
    n = len(npz["scenario_index"])
    return [{k: npz[f"{i:03d}/{k}"] for k in ("t_s", "states", "setpoints", "actions")} for i in range(n)]


def saturation(actions: list[np.ndarray]) -> np.ndarray:
    """Fraction of steps at a bound, per action channel, over all flights."""
    stacked = np.concatenate(actions)
    return np.mean(np.abs(stacked) >= SATURATED, axis=0)


def variation_per_channel(actions: list[np.ndarray], t_s: list[np.ndarray]) -> np.ndarray:
    """Mean over flights of (1/T) Σ_t |a_t − a_t−1|, per channel (1/s)."""
    rows = [np.abs(np.diff(a, axis=0)).sum(axis=0) / max(t[-1] - t[0], 1e-9) for a, t in zip(actions, t_s)]
    return np.mean(rows, axis=0)


def change_indices(setpoints: np.ndarray) -> np.ndarray:
    """The samples at which any setpoint changes: each starts a segment, as strict success counts them."""
    return np.flatnonzero(np.any(np.diff(setpoints.reshape(len(setpoints), -1), axis=0) != 0, axis=1)) + 1


def segment_ends(errors: list[np.ndarray], setpoints: list[np.ndarray], dt_s: float, band: float) -> SegmentEnds:
    """Classify the last ``SUCCESS_HOLD_S`` of every setpoint segment of one channel.

    :param errors: per flight, setpoint minus state of the channel, per sample.
    :param setpoints: per flight, the setpoints per sample (samples, channels): a change of any
        channel starts a segment, as strict success counts them.
    """
    window = max(int(round(SUCCESS_HOLD_S / dt_s)), 1)
    held = offset = oscillating = 0
    means = []
    for err, sp in zip(errors, setpoints):
        for end in [*change_indices(sp), len(sp)]:
            tail = err[max(end - window, 0):end]
            mean, half_range = float(np.mean(tail)), float(np.ptp(tail)) / 2
            means.append(abs(mean))
            if np.all(np.abs(tail) <= band):
                held += 1
            elif abs(mean) > half_range:
                offset += 1
            else:
                oscillating += 1
    return SegmentEnds(held, offset, oscillating, float(np.mean(means)) if means else float("nan"))


def response_mask(setpoints: np.ndarray, dt_s: float, window_s: float = RESPONSE_S) -> np.ndarray:
    """True for the samples within ``window_s`` after the start or a change of any setpoint."""
    mask = np.zeros(len(setpoints), dtype=bool)
    for start in (0, *change_indices(setpoints)):
        mask[start:start + max(int(round(window_s / dt_s)), 1)] = True
    return mask


def reversals(action: np.ndarray, hysteresis: float = REVERSAL) -> int:
    """Times a 1-D action turns back by at least ``hysteresis`` from its last extreme (its first
    move of that size sets the direction of travel and is not counted)."""
    count, direction, extreme = 0, 0, float(action[0]) if len(action) else 0.0
    for a in map(float, action[1:]):
        if direction == 0:
            if abs(a - extreme) >= hysteresis:
                direction, extreme = (1 if a > extreme else -1), a
        elif (a - extreme) * direction > 0:
            extreme = a  # still travelling this way
        elif abs(a - extreme) >= hysteresis:
            count, direction, extreme = count + 1, -direction, a
    return count


def reversals_per_response(actions, setpoints, dt_s: float, window_s: float = RESPONSE_S) -> np.ndarray:
    """Each channel's mean :func:`reversals` over the ``window_s`` after every setpoint change
    (the start left out: it answers the initial state, not a change); nan without a change."""
    n = max(int(round(window_s / dt_s)), 1)
    counts = [[reversals(a[c:c + n, k]) for k in range(a.shape[1])]
              for a, p in zip(actions, setpoints) for c in change_indices(p)]
    return np.mean(counts, axis=0) if counts else np.full(actions[0].shape[1], np.nan)


def split_by_response(actions, errors, masks, dt_s: float) -> dict:
    """Per part (``response``, ``holding``): its share of the time, each action channel's mean
    |a_t − a_t−1| / dt (1/s) and each error's RMSE, pooled over flights. ``errors``: per flight,
    (samples, tracked channels); a step's action change belongs to the part of its later sample."""
    out = {}
    for part, pick in (("response", True), ("holding", False)):
        steps = [m[1:len(a)] == pick for a, m in zip(actions, masks)]
        moves = np.concatenate([np.abs(np.diff(a, axis=0))[s] for a, s in zip(actions, steps)])
        errs = np.concatenate([e[m == pick] for e, m in zip(errors, masks)])
        out[part] = {"share": len(errs) / sum(len(m) for m in masks),
                     "variation": moves.mean(axis=0) / dt_s if len(moves) else np.full(actions[0].shape[1], np.nan),
                     "rmse": np.sqrt(np.mean(errs ** 2, axis=0)) if len(errs) else np.full(errors[0].shape[1], np.nan)}
    return out


def diagnose(path: str) -> dict:
    """Saturation and variation per action channel, segment ends per tracked channel."""
    with np.load(path, allow_pickle=False) as npz:
        state_names = [str(s) for s in npz["state_names"]]
        setpoint_names = [str(s) for s in npz["setpoint_names"]]
        action_names = [str(s) for s in npz["action_names"]]
        runs = flights(npz)
    actions = [r["actions"] for r in runs]
    t_s = [r["t_s"] for r in runs]
    dt_s = float(np.median(np.diff(t_s[0])))
    ends, errors = {}, {}
    for c in CHANNELS:
        key = KEYS[c]
        s, p = state_names.index(key), setpoint_names.index(key)
        errors[c] = [r["setpoints"][:, p] - r["states"][:, s] for r in runs]  # unwrapped, as eval.metrics
        ends[c] = segment_ends(errors[c], [r["setpoints"] for r in runs], dt_s, BAND[c])
    masks = [response_mask(r["setpoints"], dt_s) for r in runs]
    by_flight = [np.stack(e, axis=1) for e in zip(*errors.values())]
    return {"flights": len(runs), "actions": action_names, "saturated": saturation(actions),
            "variation": variation_per_channel(actions, t_s), "segment_ends": ends,
            "parts": split_by_response(actions, by_flight, masks, dt_s),
            "reversals": reversals_per_response(actions, [r["setpoints"] for r in runs], dt_s)}


def report(path: str, d: dict) -> str:
    lines = [f"{path}: {d['flights']} flights"]
    for name, sat, var in zip(d["actions"], d["saturated"], d["variation"]):
        lines.append(f"  {name:<10} saturated {100 * sat:5.1f}% of steps, variation {var:.2f} /s")
    for c, e in d["segment_ends"].items():
        lines.append(f"  {c:<10} segment ends: {e.held}/{e.total} in the band, {e.offset} offset, "
                     f"{e.oscillating} oscillating; mean |error| over the last {SUCCESS_HOLD_S:g} s "
                     f"{e.mean_abs_error:.2f}")
    for part, v in d["parts"].items():
        what = f"the {RESPONSE_S:g} s after each setpoint change" if part == "response" else "the rest"
        moves = ", ".join(f"{n} {x:.2f}" for n, x in zip(d["actions"], v["variation"]))
        rmse = ", ".join(f"{c} {x:.2f} {UNITS[c]}" for c, x in zip(CHANNELS, v["rmse"]))
        lines.append(f"  {part:<10} {what} ({100 * v['share']:.0f} % of the time): variation {moves} /s; RMSE {rmse}")
    turns = ", ".join(f"{n} {x:.1f}" for n, x in zip(d["actions"], d["reversals"]))
    lines.append(f"  reversals per response to a setpoint change (turning back by >= {REVERSAL:g}): {turns}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fwexp.eval.diagnose", description=__doc__.split("\n\n")[0])
    parser.add_argument("trajectories", nargs="+", help="trajectories.npz files written by evaluate or train")
    args = parser.parse_args(argv)
    for path in args.trajectories:
        try:
            print(report(path, diagnose(path)))
        except (OSError, KeyError, ValueError) as exc:
            print(f"fwexp.eval.diagnose: {path}: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
