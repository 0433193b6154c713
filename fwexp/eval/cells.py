"""Grid cells: the runs of one configuration over several seeds, as one row of mean ± std.

A run's configuration is read from its Hydra overrides (``.hydra/overrides.yaml``, beside
``metrics.json``, or in the run dir above ``compare/<label>/`` and a further set's ``<set>/``). Runs whose overrides differ only
in ``seed`` (and that fly the same controller on the same set in the same wind) form a cell;
the cell is named by the overrides that are not common to all runs given.
"""
from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import yaml

from fwexp.eval import plots
from fwexp.eval.intervals import Rate
from fwexp.rundir import DISPLAY_KEYS, RunDir

SEED_KEYS = ("seed",)  # the keys a cell's runs may differ in
SHOWN_ELSEWHERE = ("perturb", "aircraft.perturb")
# keys that choose or train a run's own controller: they say nothing of a controller flown beside
# it (``compare/<label>/``), which flies the same scenarios in the same wind on the same aircraft
PRIMARY_KEYS = ("controller", "eval.controller_factory", "eval.label", "eval.compare", "reward", "policy", "algo",
                "train", "resume", "overrides_file")
COMPARED_KEYS = ("train.final_eval",)  # ... except these, which set how the compared one flies,
LISTS_KEYS = ("train.final_eval.compare", "train.final_eval.also")  # ... but for the lists of what else flies


def is_compared(metrics_dir: Path) -> bool:
    """A controller flown beside a run's own (its ``compare/<label>/``)."""
    return Path(metrics_dir).parent.name == "compare" and run_dir(metrics_dir) != Path(metrics_dir)


def compared_with(metrics_dir: Path) -> str | None:
    """The controller a compared one was flown beside (the metrics.json above ``compare/``), else None."""
    own = Path(metrics_dir).parent.parent / "metrics.json"
    if not is_compared(metrics_dir) or not own.is_file():
        return None
    return json.loads(own.read_text()).get("controller")


def _describes_compared(override: str) -> bool:
    key = _key(override)
    return not _under(key, PRIMARY_KEYS) or _under(key, COMPARED_KEYS) and not _under(key, LISTS_KEYS)


def _under(key: str, prefixes: Sequence[str]) -> bool:
    return any(key == p or key.startswith(p + ".") for p in prefixes)


run_dir = RunDir.of_metrics


def overrides(metrics_dir: Path) -> tuple[str, ...]:
    """The task overrides of the run (``()`` when it has no Hydra record)."""
    path = run_dir(metrics_dir) / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return ()
    return tuple(str(o) for o in (yaml.safe_load(path.read_text()) or []))


def _key(override: str) -> str:
    return override.lstrip("+~").split("=", 1)[0]


def label_cells(rows: Sequence[dict]) -> None:
    """Set ``row["cell"]`` (the overrides that set it apart, seed left out), ``row["seeded"]``
    (whether it came from a run with a seed override) and, for a controller flown beside a run's
    own, ``row["compared_with"]`` (that one's label) on every row. A compared controller's cell
    leaves out the overrides that chose or trained the run's own (:data:`PRIMARY_KEYS`)."""
    per_row = [overrides(r["dir"]) for r in rows]
    recorded = [set(o) for o in per_row if o]  # a run with no Hydra record says nothing of what is common
    common = set.intersection(*recorded) if recorded else set()
    for row, over in zip(rows, per_row):
        apart = [o for o in over if o not in common and _key(o) not in (*SEED_KEYS, *DISPLAY_KEYS)]
        if is_compared(row["dir"]):
            apart = [o for o in apart if _describes_compared(o)]
            row["compared_with"] = compared_with(row["dir"])
        row["cell"] = ",".join(apart)
        # the report names a perturbed aircraft itself (fwexp.eval.robustness): not twice
        row["cell_shown"] = ",".join(o for o in apart if not _key(o).startswith(SHOWN_ELSEWHERE))
        row["seeded"] = any(_key(o) in SEED_KEYS for o in over)


def group(rows: Sequence[dict]) -> list[list[dict]]:
    """Rows in cells: same controller, set, wind and cell label; a run without a seed override
    (or without a Hydra record) is a cell of its own."""
    cells: dict[tuple, list[dict]] = {}
    for i, r in enumerate(rows):
        key = (r["scenarios"], r["wind"], r["controller"], r.get("cell", ""))
        cells.setdefault(key if r.get("seeded") else (*key, i), []).append(r)
    return list(cells.values())


def mean_std(values: Sequence) -> tuple[float, float] | None:
    """(mean, sample std) of the finite values; None when there are none."""
    finite = [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
              and math.isfinite(v)]
    if not finite:
        return None
    return float(np.mean(finite)), float(np.std(finite, ddof=1)) if len(finite) > 1 else 0.0


def aggregate(cell: Sequence[dict]) -> dict:
    """One row for a cell: every number a (mean, std) pair over its runs; counts summed."""
    first = cell[0]
    out = {k: first[k] for k in ("controller", "aircraft", "wind", "scenarios", "cell", "cell_shown", "perturb",
                                 "compared_with")
           if k in first}
    for key, value in first.items():
        if key in out or key in ("dir", "seeded"):
            continue
        if isinstance(value, Mapping):
            out[key] = {k: _combine([r.get(key, {}).get(k) for r in cell], key) for k in value}
        elif value is None or isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = _combine([r.get(key) for r in cell], key)
    out["terminations"] = {k: sum(r.get("terminations", {}).get(k, 0) for r in cell)
                           for k in sorted({k for r in cell for k in r.get("terminations", {})})}
    out["runs"] = len(cell)
    out["members"] = list(cell)  # each seed's own row: its flights, for the binomial intervals (:func:`rate`)
    out["dirs"] = [r["dir"] for r in cell]
    out["dir"] = Path(*_common_parts([r["dir"] for r in cell]))
    return out


_SUMMED = ("episodes",)  # flights flown in all
_COUNTS = ("feasible_flights", "infeasible_segments", "means_over")  # the same set flown: one run's count


def _combine(values: list, key: str):
    counts = [v for v in values if isinstance(v, (int, float))]
    if key in _SUMMED:
        return int(sum(counts))
    if key in _COUNTS:
        return int(round(float(np.mean(counts)))) if counts else None
    return mean_std(values)


def _common_parts(paths: Sequence[Path]) -> tuple:
    parts = [Path(p).parts for p in paths]
    common = []
    for level in zip(*parts):
        if len(set(level)) > 1:
            break
        common.append(level[0])
    return tuple(common) or ("/",)


_SAME_FLIGHTS = ("success", "success_strict", "rmse", "control_variation", "episodes")


def distinct(rows: Sequence[Mapping]) -> list[Mapping]:
    """The rows that are distinct evaluations: a deterministic controller flown beside each seed's
    policy (the PID, on the same flights in the same air) repeats one evaluation, counted once."""
    seen, out = set(), []
    for r in rows:
        key = json.dumps([r.get(k) for k in _SAME_FLIGHTS], sort_keys=True, default=str)
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


def rate(row: Mapping, kind: str = "success", channel: str = "all") -> Rate | None:
    """A row's success of ``kind`` (``success``, ``success_strict``, ``success_feasible``, ...) on
    ``channel`` as counts of flights per seed: a cell's distinct seeds, or the one run. The feasible kinds
    count the feasible flights only. None when a seed lacks it (an older run, no feasible flight)."""
    members = distinct(row.get("members") or [row])
    flights_key = "feasible_flights" if kind.endswith("_feasible") else "episodes"
    fractions = [m.get(kind, {}).get(channel) for m in members]
    flights = [m.get(flights_key) for m in members]
    if any(f is None for f in fractions) or any(not n for n in flights):
        return None
    return Rate.of(fractions, flights)


# --------------------------------------------------------------------------- learning curves

CURVE_TAGS = tuple(tag for tag, _ in plots.CURVE_PANELS)  # the scalars the learning-curve figure draws


def scalars(tb_dir: Path, tags: Sequence[str] = CURVE_TAGS) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{tag: (steps, values)}`` from a run's TensorBoard event files (tags it lacks left out)."""
    # late: TensorBoard's reader takes half a second to import, and only learning curves need it
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    logging.getLogger("tensorboard").setLevel(logging.WARNING)  # it logs every event file it opens
    acc = EventAccumulator(str(tb_dir), size_guidance={"scalars": 0})
    acc.Reload()
    have = set(acc.Tags().get("scalars", []))
    out = {}
    for tag in tags:
        if tag in have:
            events = acc.Scalars(tag)
            steps = np.array([e.step for e in events], dtype=float)
            values = np.array([e.value for e in events], dtype=float)
            _, last = np.unique(steps[::-1], return_index=True)  # a resumed run logs a step again: keep the newest
            keep = len(steps) - 1 - last
            out[tag] = (steps[keep], values[keep])
    return out
