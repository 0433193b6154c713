"""``python -m fwexp bench``: env throughput against a bare JSBSim loop, in one run.

All figures come from the same process, aircraft and JSBSim rate, so their ratios hold
on a shared, noisy machine even when the absolute numbers move.
"""
from __future__ import annotations

import json
import resource
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from fwexp import config
from fwexp.envs import make_env
from fwexp.envs.factory import build_aircraft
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


def check(cfg: DictConfig) -> None:
    """Run by the CLI before Hydra starts: counts must be positive, winds must exist."""
    from fwexp.resources import group_options

    config.require_counts(cfg.bench, "bench", {"steps": False, "repeats": False})
    if not cfg.bench.env_counts or min(cfg.bench.env_counts) < 1:
        raise config.ConfigError(f"bench.env_counts must be counts >= 1 (got {list(cfg.bench.env_counts)})")
    unknown = [w for w in cfg.bench.wind if w not in group_options("wind")]
    if unknown:
        raise config.ConfigError(f"bench.wind: unknown {unknown} (allowed: {', '.join(group_options('wind'))})")


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """Raw and env rates measured in alternation, ``repeats`` times; medians of rates and ratios,
    so a load change on a shared machine hits both sides of a ratio alike. Prints them and
    writes ``bench.json`` into ``out_dir``."""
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
