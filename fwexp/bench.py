"""``python -m fwexp bench``: env throughput against a bare JSBSim loop, PPO training speed, or
the cost of flying a policy against the PID.

``bench.target=env`` (the default) steps the env against a bare JSBSim loop;
``bench.target=train`` (``python -m fwexp bench train``) runs real SB3 PPO training, built by
:mod:`fwexp.train`, for each ``bench.policies`` option in turn, and splits its wall time into
the VecEnv (the envs), PPO's update and the rest (acting, buffering);
``bench.target=eval`` (``python -m fwexp bench eval bench.eval.policy=RUN/policy.yaml``) flies
the same flights with the same workers as train's final evaluation, with the tuned PID, the
policy as evaluate flies it and the policy through SB3's ``predict``. All figures of a run
come from the same process, so their ratios hold on a shared, noisy machine even when the
absolute numbers move.
"""
from __future__ import annotations

import functools
import json
import os
import resource
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from fwexp import config
from fwexp.envs import make_env
from fwexp.envs.factory import build_aircraft
from fwexp.resources import group_file, group_options, load_option
from fwexp.sim.simulation import InitialState, Simulation


def raw_control_steps_per_s(cfg: DictConfig, steps: int) -> float:
    """A bare ``run()`` loop at ``sim_hz``, counted in control steps (sim_hz/control_hz runs each)."""
    sim = Simulation(build_aircraft(dict(cfg.aircraft)), cfg.task.sim_hz)
    sim.reset(InitialState(airspeed_mps=20.0, alpha_deg=1.4, pitch_deg=1.4), {})
    substeps = cfg.task.sim_hz // cfg.task.control_hz
    run = sim.fdm.run
    start = time.perf_counter()
    for _ in range(steps * substeps):
        run()
    return steps / (time.perf_counter() - start)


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


TARGETS = ("env", "train", "eval")  # what bench.target measures


def check(cfg: DictConfig) -> None:
    """Run by the CLI before Hydra starts: a known target, positive counts, existing options."""
    from fwexp.train import VEC_ENVS

    b = cfg.bench
    if b.target not in TARGETS:
        raise config.ConfigError(f"bench.target: unknown '{b.target}' (allowed: {', '.join(TARGETS)})")
    config.require_counts(b, "bench", {"steps": False, "repeats": False, "train_steps": False})
    if not b.env_counts or min(b.env_counts) < 1:
        raise config.ConfigError(f"bench.env_counts must be counts >= 1 (got {list(b.env_counts)})")
    unknown = [w for w in b.wind if w not in group_options("wind")]
    if unknown:
        raise config.ConfigError(f"bench.wind: unknown {unknown} (allowed: {', '.join(group_options('wind'))})")
    if not b.policies:
        raise config.ConfigError("bench.policies: name at least one conf/policy option")
    for key, group, names in (("bench.policies", "policy", b.policies), ("bench.train_wind", "wind", [b.train_wind])):
        for name in names:
            try:
                group_file(group, name)
            except ValueError as exc:
                raise config.ConfigError(f"{key}: {exc}") from None
    if b.target == "eval":
        check_evaluation(cfg)
    config.require_counts(cfg.algo, "algo", {"n_envs": False, "torch_threads": False})
    config.require_counts(cfg.algo.ppo, "algo.ppo", {"n_steps": False, "batch_size": False, "n_epochs": False})
    if cfg.algo.vec_env not in VEC_ENVS:
        raise config.ConfigError(f"algo.vec_env: unknown '{cfg.algo.vec_env}' (allowed: {', '.join(VEC_ENVS)})")


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """The measurement of ``bench.target`` (:func:`measure` or :func:`measure_training`), each
    side of a ratio measured in alternation ``repeats`` times, medians reported, so a load
    change on a shared machine hits both sides alike. Prints it and writes ``bench.json``
    into ``out_dir``."""
    if cfg.bench.target == "train":
        result = measure_training(cfg)
        print_training(result)
    elif cfg.bench.target == "eval":
        result = measure_evaluation(cfg)
        print_evaluation(result)
    else:
        result = measure(cfg)
        print_result(result)
    (out_dir / "bench.json").write_text(json.dumps(result, indent=2))
    return result


def measure(cfg: DictConfig) -> dict:
    """The figures of :func:`run`."""
    steps, repeats = int(cfg.bench.steps), int(cfg.bench.repeats)
    memory_mb = memory_per_env_mb(cfg)  # first: peak RSS only grows
    raws, rates = [], {w: [] for w in cfg.bench.wind}
    for _ in range(repeats):
        for wind in cfg.bench.wind:
            raws.append(raw_control_steps_per_s(cfg, steps))
            rates[wind].append(env_steps_per_s(cfg, wind, 1, steps) / raws[-1])  # a ratio in one breath
    raw = float(np.median(raws))
    result = {"aircraft": cfg.aircraft.name, "sim_hz": cfg.task.sim_hz, "control_hz": cfg.task.control_hz,
              "raw_jsbsim_control_steps_per_s": raw, "memory_per_env_mb": memory_mb, "env": {}}
    for wind, ratios in rates.items():
        ratio = float(np.median(ratios))
        result["env"][wind] = {"steps_per_s": ratio * raw, "ratio_to_raw": ratio, "reset_ms": reset_ms(cfg, wind)}
    result["envs_per_process"] = {
        str(n): env_steps_per_s(cfg, "calm", int(n), steps) for n in cfg.bench.env_counts}
    return result


def print_result(r: dict) -> None:
    print(f"aircraft {r['aircraft']}, JSBSim {r['sim_hz']} Hz, control {r['control_hz']} Hz")
    print(f"  raw JSBSim run() loop      {r['raw_jsbsim_control_steps_per_s']:10.0f} control steps/s (the limit)")
    for wind, e in r["env"].items():
        print(f"  env, random actions, {wind:9s}{e['steps_per_s']:8.0f} steps/s   ratio to raw {e['ratio_to_raw']:.2f}"
              f"   reset {e['reset_ms']:.1f} ms")
    for n, rate in r["envs_per_process"].items():
        print(f"  {n:>3s} envs in one process    {rate:10.0f} steps/s (calm)")
    print(f"  memory per env             {r['memory_per_env_mb']:10.2f} MB (peak RSS growth, 16 envs)")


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
    from fwexp.train import rollout_size

    size = rollout_size(cfg)
    return -(-int(cfg.bench.train_steps) // size) * size


def train_once(cfg: DictConfig, policy: str) -> dict:
    """One timed PPO training of ``policy`` from a fresh model and fresh envs (building them is not timed)."""
    import torch

    from fwexp.train import build_model, make_venv

    run_cfg = policy_config(cfg, policy)
    torch.set_num_threads(int(cfg.algo.torch_threads))
    venv, _ = make_venv(run_cfg, int(cfg.seed))
    try:
        return timed_learn(build_model(run_cfg, venv), train_samples(cfg))
    finally:
        venv.close()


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
            "runs": measured}
    a = cfg.algo
    return {"target": "train", "aircraft": cfg.aircraft.name, "wind": cfg.bench.train_wind,
            "n_envs": int(a.n_envs), "vec_env": a.vec_env, "torch_threads": int(a.torch_threads),
            "n_steps": int(a.ppo.n_steps), "batch_size": int(a.ppo.batch_size), "n_epochs": int(a.ppo.n_epochs),
            "samples_per_run": train_samples(cfg), "repeats": repeats, "reference_policy": names[0],
            "cpus": os.cpu_count(), "load_avg_1min": [load_before, os.getloadavg()[0]], "policies": policies}


def print_training(r: dict) -> None:
    print(f"PPO training, {r['aircraft']}, wind {r['wind']}, {r['n_envs']} envs ({r['vec_env']}), "
          f"{r['torch_threads']} torch thread(s), {r['samples_per_run']} samples per run, medians of {r['repeats']}")
    print(f"  {'policy':10s}{'samples/s':>10s}{'vs ' + r['reference_policy']:>12s}{'env':>8s}{'update':>8s}"
          f"{'other':>8s}   (shares of the wall time; other: acting, buffer)")
    for name, p in r["policies"].items():
        other = 1.0 - p["env_share"] - p["update_share"]
        print(f"  {name:10s}{p['samples_per_s']:10.0f}{p['speed_ratio']:12.2f}{p['env_share']:8.0%}"
              f"{p['update_share']:8.0%}{other:8.0%}")
    print(f"  load average (1 min) {r['load_avg_1min'][0]:.1f} before, {r['load_avg_1min'][1]:.1f} after, "
          f"{r['cpus']} CPUs")


# --------------------------------------------------------------------------- evaluation speed


def check_evaluation(cfg: DictConfig) -> None:
    """``bench.target=eval``: a policy file, a known scenario set and wind, positive counts."""
    e = cfg.bench.eval
    if not e.policy or not Path(e.policy).expanduser().is_file():
        raise config.ConfigError(f"bench.eval.policy: a policy.yaml written by train is needed "
                                 f"(got {e.policy}): bench eval flies it beside the PID")
    config.require_counts(e, "bench.eval", {"episodes": True, "workers": False})
    for key, group, name in (("bench.eval.scenarios", "scenarios", e.scenarios), ("bench.eval.wind", "wind", e.wind)):
        try:
            group_file(group, name)
        except ValueError as exc:
            raise config.ConfigError(f"{key}: {exc}") from None


def evaluation_sides(policy_file: str) -> dict[str, dict]:
    """label -> controller config: the PID train's final evaluation flies beside the policy, the
    policy as evaluate flies it (the numpy actor), and through SB3's ``predict`` (as before it)."""
    from fwexp.train import controller_config

    return {"pid_tuned": controller_config("pid_tuned"),
            "ppo": {"type": "ppo", "file": policy_file},
            "ppo_sb3_predict": {"type": "ppo", "file": policy_file, "actor": "sb3"}}


def evaluation_env(cfg: DictConfig, policy_file: str) -> dict:
    """The env's arguments: bench's aircraft and task with the policy's trained observation
    (``trained_with``: history, features, flatten), in ``bench.eval.wind``."""
    import yaml

    trained = (yaml.safe_load(Path(policy_file).read_text()) or {}).get("trained_with") or {}
    kwargs = config.env_kwargs(cfg)
    kwargs.update({k: trained[k] for k in ("history", "features", "flatten") if k in trained})
    kwargs["wind"] = load_option("wind", cfg.bench.eval.wind)
    return kwargs


def build_each(env_kwargs: dict, sides: dict) -> None:
    """Each controller built once here, as evaluate's check and train have before they fly: the
    same modules loaded in this process, so the workers start as theirs do."""
    from fwexp.controllers import build_controller

    env = make_env(env_kwargs)
    try:
        for controller_cfg in sides.values():
            build_controller(controller_cfg, env)
    finally:
        env.close()


def timed_flights(env_kwargs: dict, controller_cfg: dict, flights: list, workers: int, seed: int) -> tuple:
    """(wall s, results) of :func:`fwexp.eval.rollout.fly_many`: the workers' start, the
    controller's build in each (a policy: its model from the zip), the flights."""
    from fwexp.controllers import build_controller
    from fwexp.eval import rollout

    start = time.perf_counter()
    results = rollout.fly_many(env_kwargs, functools.partial(build_controller, controller_cfg), flights,
                               workers=workers, seed=seed)
    return time.perf_counter() - start, results


def measure_evaluation(cfg: DictConfig) -> dict:
    """The figures of ``bench.target=eval``: each side of :func:`evaluation_sides` flies the
    flights in alternation ``repeats`` times; per side the median wall time and the median of
    its ratio to the PID's in the same repeat, and the steps flown (the same flights: a policy
    that ends flights early flies fewer)."""
    from fwexp.eval.scenarios import load_set

    e, repeats = cfg.bench.eval, int(cfg.bench.repeats)
    policy_file = str(Path(e.policy).expanduser().resolve())
    name, flights = load_set(load_option("scenarios", e.scenarios), cfg.aircraft.airspeed_mps, episodes=e.episodes)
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


def print_evaluation(r: dict) -> None:
    print(f"flying {r['flights']} {r['scenarios']} flights, {r['aircraft']}, wind {r['wind']}, {r['workers']} workers, "
          f"medians of {r['repeats']}; policy {r['policy']}")
    print(f"  {'controller':18s}{'wall s':>8s}{'vs PID':>8s}{'steps':>9s}{'early ends':>12s}")
    for label, s in r["sides"].items():
        print(f"  {label:18s}{s['wall_s']:8.1f}{s['ratio_to_pid']:8.2f}{s['steps']:9d}{s['early_ends']:12d}")
    print(f"  numpy actor against SB3 predict: largest action difference {r['actor_max_abs_diff']:.2g}")
    print(f"  load average (1 min) {r['load_avg_1min'][0]:.1f} before, {r['load_avg_1min'][1]:.1f} after, "
          f"{r['cpus']} CPUs")
