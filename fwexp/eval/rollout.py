"""Flying scenarios: :func:`fly` one flight with any env and controller, :func:`fly_many` in parallel.

``fly`` is the plain loop every command shares (evaluate, tune, the periodic evaluation of
training); ``fly_many`` runs it in worker processes, each with its own env and controller,
and returns the same results for any number of workers.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from tqdm import tqdm

from fwexp.envs import make_env
from fwexp.envs.channels import CHANNELS, SETPOINT_KEYS
from fwexp.eval import metrics
from fwexp.eval.scenarios import Scenario

# Builds a controller for an env; must pickle (a module-level function or a functools.partial of
# one) when flights run in worker processes.
ControllerMaker = Callable[[Any], Any]


@dataclass
class EpisodeResult:
    """One flown scenario: its time series and its :func:`metrics.episode_summary`."""

    index: int                 # position in the full scenario set (seeds derive from it)
    name: str
    wind_seed: int
    termination: str | None    # the env's reason for an early end, None when flown to the end
    t_s: np.ndarray            # (T+1,) sample times, s; sample 0 is the reset state
    states: np.ndarray         # (T+1, len(state_names)) as the env's info["state"]
    setpoints: np.ndarray      # (T+1, 3) roll_deg, pitch_deg, airspeed_mps in force
    actions: np.ndarray        # (T, n_channels) normalised actions applied at steps 1..T
    segment_starts: tuple      # sample indices where a setpoint step begins
    summary: dict = field(default_factory=dict)
    state_names: tuple = ()
    action_names: tuple = ()
    perturb: dict = field(default_factory=dict)  # the aircraft flown (a random draw differs per flight)
    poses: np.ndarray | None = None  # (T+1, 4) as the env's pose (POSE_NAMES), when recorded for replays


def wind_seed(eval_seed: int, index: int, salt: int = 0) -> int:
    """The env's reset seed for scenario ``index``: same eval seed -> same wind, in any order. A set's
    ``salt`` (its ``wind_salt``; 0: none) gives its flight i air of its own, not another set's flight i's."""
    entropy = [int(eval_seed), int(index)] + ([int(salt)] if salt else [])
    return int(np.random.SeedSequence(entropy).generate_state(1)[0])


def fly(env, controller, scenario: Scenario, seed: int, index: int = 0, poses: bool = False) -> EpisodeResult:
    """Fly ``scenario`` once: reset ``env`` with wind seed ``seed``, step ``controller`` to the end.

    :param env: an ``AttitudeEnv`` (wrapped or not) whose time limit covers ``scenario.duration_s``.
    :param controller: anything with ``reset()`` and ``act(obs, info)`` (:class:`fwexp.controllers.Controller`).
    :param index: the scenario's position in its set, carried into the result.
    :param poses: also record the env's ``pose`` at each sample (replays need it; off, the loop reads nothing more).
    """
    base = env.unwrapped
    obs, info = env.reset(seed=seed, options=scenario.reset_options())
    controller.reset()
    steps = int(round(scenario.duration_s * base.control_hz))
    states, setpoints, actions = [list(info["state"].values())], [_setpoint(info)], []
    termination = None
    pose = [base.pose] if poses else None
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(controller.act(obs, info))
        if poses:
            pose.append(base.pose)
        states.append(list(info["state"].values()))
        setpoints.append(_setpoint(info))
        actions.append(base.action.copy())  # as applied (clipped), what control variation measures
        if terminated:
            termination = info["termination"]
            break
    result = EpisodeResult(
        index, scenario.name, seed, termination, np.arange(len(states)) * base.dt_s, np.array(states),
        np.array(setpoints), np.array(actions).reshape(len(actions), base.action_space.shape[0]),
        tuple(s for s in base.segment_starts if s < len(states)),  # the env's own rounding of t_s to steps
        state_names=tuple(info["state"]), action_names=tuple(base.aircraft.channel_names),
        perturb=base.perturbation.as_dict(), poses=None if pose is None else np.array(pose))
    result.summary = summarise(result, base.dt_s)
    return result


def _setpoint(info: Mapping) -> list:
    return [info["setpoint"][k] for k in SETPOINT_KEYS]


def summarise(result: EpisodeResult, dt_s: float) -> dict:
    """:func:`metrics.episode_summary` of a flight; an early end fails every channel."""
    cols = [result.state_names.index(k) for k in SETPOINT_KEYS]
    signals = {c: result.states[:, j] for c, j in zip(CHANNELS, cols)}
    targets = {c: result.setpoints[:, j] for j, c in enumerate(CHANNELS)}
    return metrics.episode_summary(result.t_s, signals, targets, result.segment_starts, result.actions, dt_s,
                                   ended_early=result.termination is not None)


# --------------------------------------------------------------------------- many flights


def fly_many(env_kwargs: Mapping, make_controller: ControllerMaker, scenarios: Sequence[Scenario], *,
             workers: int = 1, seed: int = 0, indices: Sequence[int] | None = None, progress: bool = False,
             label: str = "", poses: bool = False) -> list[EpisodeResult]:
    """Fly every scenario; results in scenario order, identical for any ``workers``.

    :param env_kwargs: plain keyword arguments of :func:`fwexp.envs.make_env` (no DictConfig).
    :param make_controller: ``env -> Controller``; built once per process.
    :param workers: processes; 1 flies in this process (any controller, e.g. an in-memory policy).
    :param seed: eval seed; scenario ``indices[i]`` gets :func:`wind_seed` (seed, indices[i], its wind_salt).
    :param indices: positions of ``scenarios`` in their full set (default 0..n-1), so a
        subsample flies exactly as the same scenarios do in the full set.
    :param poses: record each flight's poses (:func:`fly`).
    """
    indices = list(range(len(scenarios))) if indices is None else list(indices)
    jobs = [(i, s, wind_seed(seed, i, s.wind_salt)) for i, s in zip(indices, scenarios)]
    initargs = (dict(env_kwargs), make_controller, max(s.duration_s for s in scenarios), poses)
    bar = _progress(len(jobs), label, progress)
    try:
        if workers <= 1:
            flyer = _Flyer(*initargs)
            results = []
            for job in jobs:
                results.append(flyer.fly(*job))
                bar.update()
        else:
            results = _fly_parallel(jobs, workers, initargs, bar)
    finally:
        bar.close()  # before any error message, so that starts on a line of its own
    return sorted(results, key=lambda r: r.index)


class _Flyer:
    """One env and one controller, reused across the flights of a process."""

    def __init__(self, env_kwargs: Mapping, make_controller: ControllerMaker, duration_s: float, poses: bool = False):
        self.env = make_env(env_kwargs, episode_s=duration_s)
        self.controller = make_controller(self.env)
        self.poses = poses

    def fly(self, index: int, scenario: Scenario, seed: int) -> EpisodeResult:
        return fly(self.env, self.controller, scenario, seed, index, self.poses)


_WORKER: _Flyer | Exception | None = None  # the worker process's flyer, built once by _init_worker


def _init_worker(*initargs) -> None:
    global _WORKER
    try:
        _WORKER = _Flyer(*initargs)
    except Exception as exc:  # an initializer that raises only says "BrokenProcessPool": keep it for the job
        _WORKER = exc
    if "torch" in sys.modules:  # one thread per process: the processes already fill the cores
        sys.modules["torch"].set_num_threads(1)


def _fly_in_worker(index: int, scenario: Scenario, seed: int) -> EpisodeResult:
    if isinstance(_WORKER, Exception):
        raise _WORKER
    return _WORKER.fly(index, scenario, seed)


def worker_context():
    """forkserver: a worker forked from a clean server, never from a parent whose torch/OpenMP
    threads a fork would leave locked (a PPO evaluation hung for good with plain fork)."""
    if multiprocessing.get_start_method(allow_none=True) not in (None, *multiprocessing.get_all_start_methods()):
        # a joblib (loky) worker names its own method, which our workers could not set up
        multiprocessing.set_start_method(None, force=True)
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    preload = ["fwexp.eval.rollout", "fwexp.envs", "fwexp.controllers"]  # the server imports them once
    if "stable_baselines3" in sys.modules:  # a policy flies (evaluate and train built it here first):
        preload.append("stable_baselines3")  # torch imported once in the server, not in every worker
    ctx.set_forkserver_preload(preload)
    return ctx


def _fly_parallel(jobs, workers: int, initargs, bar) -> list[EpisodeResult]:
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=worker_context(), initializer=_init_worker,
                             initargs=initargs) as pool:
        futures = [pool.submit(_fly_in_worker, *job) for job in jobs]
        results = []
        try:
            for future in as_completed(futures):
                results.append(future.result())
                bar.update()
        except BaseException:
            pool.shutdown(cancel_futures=True)
            raise
    return results


def _progress(total: int, label: str, enabled: bool):
    return tqdm(total=total, desc=f"evaluate {label}".strip(), unit="flight", disable=not enabled,
                file=sys.stderr, dynamic_ncols=True)


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
