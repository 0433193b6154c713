"""The evaluation harness: fly, label feasibility, score, write, summarise, plot.

:func:`score` flies one controller through a scenario set and returns its metrics row (the
periodic evaluation during training and the tuners stop there); :func:`evaluate` does it for
each controller in turn and writes what ``evaluate`` writes (``metrics.json``, ``episodes.csv``,
``trajectories.npz``, ``compare/<label>/``, ``plots/``, and with ``replays_count`` the
``replays/`` of :mod:`fwexp.eval.acmi`). ``evaluate`` and train's final evaluation both go through it.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Mapping, Sequence

from fwexp.eval import acmi, outputs, plots, replay_html, rollout, video
from fwexp.eval import flightgear as fg
from fwexp.eval.rollout import EpisodeResult
from fwexp.eval.scenarios import Scenario


def score(env_kwargs: Mapping, make_controller: Callable, flights: Sequence[Scenario], *, label: str = "",
          labels: Mapping | None = None, workers: int = 1, seed: int = 0, progress: bool = False,
          feasibility: bool = True, fly_many: Callable = rollout.fly_many,
          poses: bool = False) -> tuple[list[EpisodeResult], dict]:
    """(results, metrics row) of one controller on ``flights``.

    :param env_kwargs: the env's plain keyword arguments.
    :param make_controller: ``env -> controller`` (module level or a partial: it pickles).
    :param label: the row's ``controller``; also the progress bar's.
    :param labels: the row's other labels (:func:`fwexp.eval.outputs.row_labels`).
    :param feasibility: label every setpoint segment feasible or not (the ``*_feasible`` metrics).
    :param fly_many: what flies them: :func:`fwexp.eval.rollout.fly_many`, or a training
        ShardedVecEnv's, in its worker processes (the same results).
    :param poses: record each flight's poses, for replays (:func:`fwexp.eval.rollout.fly`).
    """
    extra = {"poses": True} if poses else {}  # a ShardedVecEnv's fly_many records none: never asked to
    results = fly_many(env_kwargs, make_controller, flights, workers=workers, seed=seed, progress=progress,
                       label=label, **extra)
    if feasibility:
        outputs.label_feasibility(results, env_kwargs["aircraft"], env_kwargs["altitude_m"], env_kwargs["sim_hz"])
    return results, outputs.metrics_row(results, controller=label, **dict(labels or {}))


def evaluate(env_kwargs: Mapping, fliers: Sequence[tuple[str, Callable]], flights: Sequence[Scenario],
             out_dir: Path, labels: Mapping, *, workers: int, seed: int, progress: bool, plots_count: int,
             replays_count: int = 0, videos_count: int = 0, flightgear: str | None = None,
             flightgear_speed: float = 1.0) -> list[dict]:
    """Each ``(label, make_controller)`` of ``fliers`` on the same flights with the same wind
    seeds: the first one's files in ``out_dir``, the others' in ``out_dir/compare/<label>/``,
    their tracking figures overlaid in ``out_dir/plots``; a summary table printed for each.
    With ``replays_count`` the first that many flights also get a replay of every controller
    in ``out_dir/replays/`` (``<index>_<scenario>.acmi`` for Tacview, :mod:`fwexp.eval.acmi`, and
    ``.html`` for a browser, :mod:`fwexp.eval.replay_html`), and with
    ``videos_count`` a video of each controller on the first that many in ``out_dir/videos/``
    (:mod:`fwexp.eval.video`), each named in a line printed at the end. With ``flightgear``
    (``HOST:PORT``) the first controller's flights are then flown again into FlightGear, at
    ``flightgear_speed`` times real time (:mod:`fwexp.eval.flightgear`). Returns their metrics rows, in order."""
    flown, rows = [], []
    for i, (label, make) in enumerate(fliers):
        start_s = time.perf_counter()
        results, row = score(env_kwargs, make, flights, label=label, labels=labels, workers=workers, seed=seed,
                             progress=progress, poses=replays_count > 0)
        outputs.write_outputs(results, row, out_dir if i == 0 else out_dir / "compare" / label)
        print(outputs.summary_table(row, time.perf_counter() - start_s))
        flown.append((label, results))
        rows.append(row)
    plots.tracking_plots(flown, out_dir / "plots", count=plots_count, labels=labels)
    if replays_count > 0:
        written = write_replays(flown, out_dir / REPLAYS_DIR, replays_count, labels)
        print(f"replays: {out_dir / REPLAYS_DIR} ({', '.join(p.name for p in written)})")
    if videos_count > 0:
        written = video.write_videos(env_kwargs, fliers, flights, flown, out_dir / VIDEOS_DIR, videos_count)
        print(f"videos: {out_dir / VIDEOS_DIR} ({', '.join(p.name for p in written)})")
    if flightgear:
        label, make = fliers[0]
        print(f"flightgear: streaming {len(flights)} flights of {label} to {flightgear} (speed {flightgear_speed:g})", flush=True)
        fg.stream(env_kwargs, make, flights, flown[0][1], flightgear, flightgear_speed, out_dir / FLIGHTGEAR_FILE)
    return rows


REPLAYS_DIR, VIDEOS_DIR = "replays", "videos"
FLIGHTGEAR_FILE = "flightgear.xml"  # the JSBSim output directive that streamed to FlightGear


def write_replays(flown, out_dir: Path, count: int, labels: Mapping) -> list[Path]:
    """The replay files of the first ``count`` flights, every controller in each: a Tacview
    ``.acmi`` and a browser's ``.html`` per flight."""
    paths = []
    for j, stem in enumerate(acmi.replay_names(flown[0][1], count)):
        series = [(label, results[j]) for label, results in flown]
        title = plots.flight_title(series, labels)
        paths.append(acmi.write(series, out_dir / f"{stem}.acmi", title, aircraft=str(labels.get("aircraft", ""))))
        paths.append(replay_html.write(series, out_dir / f"{stem}.html", title))
    return paths
