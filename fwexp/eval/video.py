"""Videos of evaluated flights: each flown again in an env that renders (``render_mode="rgb_array"``,
:mod:`fwexp.envs.render`), through Gymnasium's ``RecordVideo`` (MoviePy writes the MP4).

A flight flies again exactly as it did (its scenario and wind seed): the video shows the
flight the metrics scored, at the env's ``control_hz`` frames per second (real time).
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Callable, Mapping, Sequence

from fwexp.envs import make_env
from fwexp.eval import rollout
from fwexp.eval.scenarios import Scenario


def record(env_kwargs: Mapping, make_controller: Callable, scenario: Scenario, result, path: Path) -> Path:
    """Fly ``scenario`` as ``result`` flew it (its wind seed) and write the video at ``path`` (``.mp4``)."""
    from gymnasium.wrappers import RecordVideo

    path = Path(path)
    env = make_env(env_kwargs, episode_s=scenario.duration_s, render_mode="rgb_array")
    with warnings.catch_warnings():  # "overwriting existing videos": the folder holds the other flights' videos
        warnings.simplefilter("ignore")
        env = RecordVideo(env, str(path.parent), episode_trigger=lambda _: True, name_prefix=path.stem,
                          disable_logger=True)
    try:
        rollout.fly(env, make_controller(env), scenario, result.wind_seed, result.index)
    finally:
        env.close()  # the recording is written on close
    Path(path.parent / f"{path.stem}-episode-0.mp4").replace(path)
    return path


def write_videos(env_kwargs: Mapping, fliers: Sequence[tuple[str, Callable]], flights: Sequence[Scenario],
                 flown: Sequence[tuple[str, Sequence]], out_dir: Path, count: int) -> list[Path]:
    """``<index>_<scenario>_<controller>.mp4`` for the first ``count`` flights of each controller."""
    paths = []
    for (label, make), (_, results) in zip(fliers, flown):
        for scenario, result in list(zip(flights, results))[:count]:
            paths.append(record(env_kwargs, make, scenario, result, Path(out_dir) / f"{result.index:03d}_{result.name}_{label}.mp4"))
    return paths
