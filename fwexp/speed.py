"""The measurements of ``python -m fwexp bench``: env throughput against a bare JSBSim loop
(:func:`measure`), PPO training speed (:func:`measure_training`) and the cost of flying a
policy against the PID (:func:`measure_evaluation`). Each side of a ratio is measured in
alternation ``repeats`` times and medians are reported, so a load change on a shared machine
hits both sides alike.
"""
from __future__ import annotations

import functools
import os
import resource
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.controllers import build_controller, load_file
from fwexp.controllers.trained import TRAINED_TASK_KEYS
from fwexp.envs import make_env
from fwexp.envs.factory import build_aircraft
from fwexp.eval import rollout
from fwexp.eval.scenarios import named_set
from fwexp.resources import load_option
from fwexp.rl.budget import whole_rollouts
from fwexp.rl.learners import build_model
from fwexp.rl.training_env import make_venv
from fwexp.sim.simulation import InitialState, Simulation


def raw_control_steps_per_s(cfg: DictConfig, steps: int) -> float:
    """A bare ``run()`` loop at ``sim_hz``, counted in control steps (sim_hz/control_hz runs each)."""
    sim = Simulation(build_aircraft(dict(cfg.aircraft)), cfg.task.sim_hz)
    sim.reset(InitialState(airspeed_mps=20.0, alpha_deg=1.4, pitch_deg=1.4), {})
    return _run_loop(cfg, sim.fdm, steps)


def _run_loop(cfg: DictConfig, fdm, steps: int) -> float:
    """Control steps/s of ``steps`` × (sim_hz / control_hz) bare ``fdm.run()`` calls."""
    run = fdm.run
    start = time.perf_counter()
    for _ in range(steps * (cfg.task.sim_hz // cfg.task.control_hz)):
        run()
    return steps / (time.perf_counter() - start)


def raw_in_wind_control_steps_per_s(cfg: DictConfig, wind: str, steps: int) -> float:
    """The same bare ``run()`` loop on the FDM of an env reset in ``wind``: the simulator's own
    speed in that air (JSBSim integrates the Dryden filters in every ``run()``), commands held at
    their trim, no Python between the runs."""
    env = make_env(config.env_kwargs(cfg), wind=wind)
    env.reset(seed=cfg.seed)
    rate = _run_loop(cfg, env.unwrapped.sim.fdm, steps)
    env.close()
    return rate


def env_steps_per_s(cfg: DictConfig, wind: str, n_envs: int, steps: int) -> float:
    """Random actions through the registered env (with its wrappers), envs stepped round-robin."""
    envs = [make_env(config.env_kwargs(cfg), wind=wind) for _ in range(n_envs)]
    for i, env in enumerate(envs):
        env.reset(seed=cfg.seed + i)
    actions = np.random.default_rng(cfg.seed).uniform(-1, 1, (1024, envs[0].action_space.shape[0]))
    start = time.perf_counter()
    for k in range(steps):
        env = envs[k % n_envs]
        _, _, terminated, truncated, _ = env.step(actions[k % 1024])
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    for env in envs:
        env.close()
    return rate


def reset_ms(cfg: DictConfig, wind: str, resets: int = 20) -> float:
    """Mean cost of one reset: a fresh FGFDMExec, the initial condition, actuator settling
    and, in turbulence, the Dryden warm-up."""
    env = make_env(config.env_kwargs(cfg), wind=wind)
    start = time.perf_counter()
    for seed in range(resets):
        env.reset(seed=seed)
    return (time.perf_counter() - start) / resets * 1e3


def memory_per_env_mb(cfg: DictConfig, n_envs: int = 16) -> float:
    """Growth of peak RSS when ``n_envs`` more envs exist and have flown, per env."""
    before_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    envs = [make_env(config.env_kwargs(cfg)) for _ in range(n_envs)]
    for env in envs:
        env.reset(seed=0)
        for _ in range(50):
            env.step(env.action_space.sample())
    after_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return (after_kb - before_kb) / 1024.0 / n_envs


def measure(cfg: DictConfig) -> dict:
    """The figures of :func:`run`."""
    steps, repeats = int(cfg.bench.steps), int(cfg.bench.repeats)
    memory_mb = memory_per_env_mb(cfg)  # first: peak RSS only grows
    raws, rates, same_wind = [], {w: [] for w in cfg.bench.wind}, {w: [] for w in cfg.bench.wind}
    for _ in range(repeats):
        for wind in cfg.bench.wind:  # each ratio in one breath: raw, env, raw in the env's air
            raws.append(raw_control_steps_per_s(cfg, steps))
            env_rate = env_steps_per_s(cfg, wind, 1, steps)
            rates[wind].append(env_rate / raws[-1])
            same_wind[wind].append(env_rate / raw_in_wind_control_steps_per_s(cfg, wind, steps))
    raw = float(np.median(raws))
    result = {"aircraft": cfg.aircraft.name, "sim_hz": cfg.task.sim_hz, "control_hz": cfg.task.control_hz,
              "raw_jsbsim_control_steps_per_s": raw, "memory_per_env_mb": memory_mb, "env": {}}
    for wind, ratios in rates.items():
        ratio = float(np.median(ratios))
        result["env"][wind] = {"steps_per_s": ratio * raw, "ratio_to_raw": ratio,
                               "ratio_to_raw_same_wind": float(np.median(same_wind[wind])),
                               "reset_ms": reset_ms(cfg, wind)}
    result["envs_per_process"] = {
        str(n): env_steps_per_s(cfg, "calm", int(n), steps) for n in cfg.bench.env_counts}
    return result


# --------------------------------------------------------------------------- training speed


class Stopwatch:
    """Sums the wall time spent inside the methods it wraps (on one instance each)."""

    def __init__(self):
        self.seconds = 0.0

    def wrap(self, obj, name: str) -> None:
        """Replace ``obj.name`` by a timed call of itself (an instance attribute, so only ``obj``)."""
        method = getattr(obj, name)

        @functools.wraps(method)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        setattr(obj, name, timed)


def timed_learn(model, samples: int) -> dict:
    """``model.learn(samples)`` timed as a whole, inside the innermost VecEnv (``reset``,
    ``step_async``, ``step_wait``: the envs with their wrappers and resets, and SB3's copying of
    their outputs; a SubprocVecEnv's wait for its workers) and inside PPO's update (``train``).

    :param model: an SB3 on-policy model with its VecEnv, not yet trained.
    :param samples: timesteps to learn; PPO stops at the first rollout boundary at or past it.
    """
    env_clock, update_clock = Stopwatch(), Stopwatch()
    base = model.get_env().unwrapped  # below VecNormalize, if any
    for name in ("reset", "step_async", "step_wait"):
        env_clock.wrap(base, name)
    update_clock.wrap(model, "train")
    start = time.perf_counter()
    model.learn(samples, progress_bar=False)
    learn_s = time.perf_counter() - start
    return {"samples": int(model.num_timesteps), "learn_s": learn_s,
            "samples_per_s": model.num_timesteps / learn_s,
            "env_share": env_clock.seconds / learn_s, "update_share": update_clock.seconds / learn_s}


def policy_config(cfg: DictConfig, policy: str) -> DictConfig:
    """The bench config with ``conf/policy/<policy>`` applied as Hydra applies it (a ``_global_``
    option: ``policy.*`` and ``task.flatten``) and ``bench.train_wind`` as the wind."""
    out = OmegaConf.merge(cfg, load_option("policy", policy))
    out.wind = load_option("wind", cfg.bench.train_wind)  # replaced, not merged into the calm one
    return out


def train_samples(cfg: DictConfig) -> int:
    """``bench.train_steps`` rounded up to whole rollouts, where PPO stops."""
    return whole_rollouts(cfg, cfg.bench.train_steps)


def train_once(cfg: DictConfig, policy: str) -> dict:
    """One timed PPO training of ``policy`` from a fresh model and fresh envs (building them is not
    timed), then the same envs' config stepped bare (:func:`bare_env_steps_per_s`) right after."""
    run_cfg = policy_config(cfg, policy)
    torch.set_num_threads(int(cfg.algo.torch_threads))
    venv, _ = make_venv(run_cfg, int(cfg.seed))
    try:
        result = timed_learn(build_model(run_cfg, venv), train_samples(cfg))
    finally:
        venv.close()
    result["bare_env_steps_per_s"] = bare_env_steps_per_s(run_cfg)
    result["ratio_to_bare_env"] = result["samples_per_s"] / result["bare_env_steps_per_s"]
    return result


def bare_env_steps_per_s(run_cfg: DictConfig) -> float:
    """The training's envs without a learner: ``algo.n_envs`` of them built as training builds
    them (train wind), random actions, stepped in turn for ``bench.steps`` steps."""
    return env_steps_per_s(run_cfg, run_cfg.wind, int(run_cfg.algo.n_envs), int(run_cfg.bench.steps))


def measure_training(cfg: DictConfig) -> dict:
    """The figures of ``bench.target=train``: the policies trained in alternation ``repeats``
    times; per policy the medians of samples/s, of its ratio to the first policy's rate in the
    same repeat, and of the env's and the update's shares of the wall time."""
    names, repeats = list(cfg.bench.policies), int(cfg.bench.repeats)
    load_before = os.getloadavg()[0]
    runs = {name: [] for name in names}
    for _ in range(repeats):
        for name in names:
            runs[name].append(train_once(cfg, name))
    reference = runs[names[0]]
    policies = {}
    for name, measured in runs.items():
        policies[name] = {
            "samples": measured[0]["samples"],
            "samples_per_s": float(np.median([m["samples_per_s"] for m in measured])),
            "speed_ratio": float(np.median([m["samples_per_s"] / r["samples_per_s"]
                                            for m, r in zip(measured, reference)])),
            "env_share": float(np.median([m["env_share"] for m in measured])),
            "update_share": float(np.median([m["update_share"] for m in measured])),
            "bare_env_steps_per_s": float(np.median([m["bare_env_steps_per_s"] for m in measured])),
            "ratio_to_bare_env": float(np.median([m["ratio_to_bare_env"] for m in measured])),
            "runs": measured}
    a = cfg.algo
    return {"target": "train", "aircraft": cfg.aircraft.name, "wind": cfg.bench.train_wind,
            "n_envs": int(a.n_envs), "vec_env": a.vec_env, "torch_threads": int(a.torch_threads),
            "n_steps": int(a.ppo.n_steps), "batch_size": int(a.ppo.batch_size), "n_epochs": int(a.ppo.n_epochs),
            "samples_per_run": train_samples(cfg), "repeats": repeats, "reference_policy": names[0],
            "cpus": os.cpu_count(), "load_avg_1min": [load_before, os.getloadavg()[0]], "policies": policies}


# --------------------------------------------------------------------------- evaluation speed


def evaluation_sides(policy_file: str) -> dict[str, dict]:
    """label -> controller config: the PID train's final evaluation flies beside the policy, the
    policy as evaluate flies it (the numpy actor), and through SB3's ``predict`` (as before it)."""
    return {"pid_tuned": config.compose_option("controller", "pid_tuned"),
            "ppo": {"type": "ppo", "file": policy_file},
            "ppo_sb3_predict": {"type": "ppo", "file": policy_file, "actor": "sb3"}}


def evaluation_env(cfg: DictConfig, policy_file: str) -> dict:
    """The env's arguments: bench's aircraft and task with the policy's trained observation
    (``trained_with``: history, features, flatten, error_avg_s), in ``bench.eval.wind``."""
    trained = load_file(policy_file).get("trained_with") or {}
    kwargs = config.env_kwargs(cfg)
    kwargs.update({k: trained[k] for k in TRAINED_TASK_KEYS if k in trained})
    kwargs["wind"] = load_option("wind", cfg.bench.eval.wind)
    return kwargs


def build_each(env_kwargs: dict, sides: dict) -> None:
    """Each controller built once here, as evaluate's check and train have before they fly: the
    same modules loaded in this process, so the workers start as theirs do."""
    env = make_env(env_kwargs)
    try:
        for controller_cfg in sides.values():
            build_controller(controller_cfg, env)
    finally:
        env.close()


def timed_flights(env_kwargs: dict, controller_cfg: dict, flights: list, workers: int, seed: int) -> tuple:
    """(wall s, results) of :func:`fwexp.eval.rollout.fly_many`: the workers' start, the
    controller's build in each (a policy: its model from the zip), the flights."""
    start = time.perf_counter()
    results = rollout.fly_many(env_kwargs, functools.partial(build_controller, controller_cfg), flights,
                               workers=workers, seed=seed)
    return time.perf_counter() - start, results


def measure_evaluation(cfg: DictConfig) -> dict:
    """The figures of ``bench.target=eval``: each side of :func:`evaluation_sides` flies the
    flights in alternation ``repeats`` times; per side the median wall time and the median of
    its ratio to the PID's in the same repeat, and the steps flown (the same flights: a policy
    that ends flights early flies fewer)."""
    e, repeats = cfg.bench.eval, int(cfg.bench.repeats)
    policy_file = str(Path(e.policy).expanduser().resolve())
    name, flights = named_set(e.scenarios, cfg.aircraft.airspeed_mps, e.episodes)
    env_kwargs, sides = evaluation_env(cfg, policy_file), evaluation_sides(policy_file)
    build_each(env_kwargs, sides)
    timed_flights(env_kwargs, sides["pid_tuned"], flights[:1], int(e.workers), int(e.seed))  # the process server starts
    load_before = os.getloadavg()[0]
    walls, flown = {label: [] for label in sides}, {}
    for _ in range(repeats):
        for label, controller_cfg in sides.items():
            wall_s, flown[label] = timed_flights(env_kwargs, controller_cfg, flights, int(e.workers), int(e.seed))
            walls[label].append(wall_s)
    pid = walls["pid_tuned"]
    result = {label: {"wall_s": float(np.median(w)),
                      "ratio_to_pid": float(np.median([a / b for a, b in zip(w, pid)])),
                      "steps": int(sum(len(r.actions) for r in flown[label])),
                      "early_ends": sum(r.termination is not None for r in flown[label]), "runs_s": w}
              for label, w in walls.items()}
    return {"target": "eval", "aircraft": cfg.aircraft.name, "wind": e.wind, "scenarios": name,
            "flights": len(flights), "workers": int(e.workers), "policy": policy_file, "repeats": repeats,
            "actor_max_abs_diff": max_action_difference(flown["ppo"], flown["ppo_sb3_predict"]),
            "cpus": os.cpu_count(), "load_avg_1min": [load_before, os.getloadavg()[0]], "sides": result}


def max_action_difference(a: list, b: list) -> float:
    """The largest difference of an applied action between two flyings of the same flights
    (inf when a flight ended at another step)."""
    if any(len(x.actions) != len(y.actions) for x, y in zip(a, b)):
        return float("inf")
    return float(max(np.max(np.abs(x.actions - y.actions), initial=0.0) for x, y in zip(a, b)))


