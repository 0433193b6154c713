"""``python -m fwexp bench``: env throughput against a bare JSBSim loop, PPO training speed, or
the cost of flying a policy against the PID (:mod:`fwexp.speed`).

``bench.target=env`` (the default) steps the env against a bare JSBSim loop;
``bench.target=train`` (``python -m fwexp bench train``) runs real SB3 PPO training, built by
:mod:`fwexp.rl.trainer`, for each ``bench.policies`` option in turn, and splits its wall time into
the VecEnv (the envs), PPO's update and the rest (acting, buffering);
``bench.target=eval`` (``python -m fwexp bench eval bench.eval.policy=RUN/policy.yaml``) flies
the same flights with the same workers as train's final evaluation, with the tuned PID, the
policy as evaluate flies it and the policy through SB3's ``predict``. All figures of a run
come from the same process, so their ratios hold on a shared, noisy machine even when the
absolute numbers move.
"""
from __future__ import annotations

import json
from pathlib import Path

from omegaconf import DictConfig

from fwexp import config, speed
from fwexp.controllers import load_file
from fwexp.resources import group_file, group_options


TARGETS = ("env", "train", "eval")  # what bench.target measures


def check(cfg: DictConfig, env=None) -> None:
    """A known target, positive counts, existing options."""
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
    config.check_vec_env(cfg.algo.vec_env)


def check_evaluation(cfg: DictConfig) -> None:
    """``bench.target=eval``: a policy file, a known scenario set and wind, positive counts."""
    e = cfg.bench.eval
    if not e.policy or not Path(e.policy).expanduser().is_file():
        raise config.ConfigError(f"bench.eval.policy: a policy.yaml written by train is needed "
                                 f"(got {e.policy}): bench eval flies it beside the PID")
    try:
        load_file(e.policy, key="bench.eval.policy")
    except ValueError as exc:
        raise config.ConfigError(str(exc)) from None
    config.require_counts(e, "bench.eval", {"episodes": True, "workers": False})
    for key, group, name in (("bench.eval.scenarios", "scenarios", e.scenarios), ("bench.eval.wind", "wind", e.wind)):
        try:
            group_file(group, name)
        except ValueError as exc:
            raise config.ConfigError(f"{key}: {exc}") from None


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """The measurement of ``bench.target`` (:mod:`fwexp.speed`); prints it and writes
    ``bench.json`` into ``out_dir``."""
    measure, show = {"train": (speed.measure_training, print_training), "eval": (speed.measure_evaluation,
                     print_evaluation)}.get(cfg.bench.target, (speed.measure, print_result))
    result = measure(cfg)
    show(result)
    (out_dir / "bench.json").write_text(json.dumps(result, indent=2))
    return result


def print_result(r: dict) -> None:
    print(f"aircraft {r['aircraft']}, JSBSim {r['sim_hz']} Hz, control {r['control_hz']} Hz")
    print(f"  raw JSBSim run() loop      {r['raw_jsbsim_control_steps_per_s']:10.0f} control steps/s (the limit)")
    for wind, e in r["env"].items():
        print(f"  env, random actions, {wind:9s}{e['steps_per_s']:8.0f} steps/s   ratio to raw {e['ratio_to_raw']:.2f}"
              f" (to raw in the same air {e['ratio_to_raw_same_wind']:.2f})   reset {e['reset_ms']:.1f} ms")
    for n, rate in r["envs_per_process"].items():
        print(f"  {n:>3s} envs in one process    {rate:10.0f} steps/s (calm)")
    print(f"  memory per env             {r['memory_per_env_mb']:10.2f} MB (peak RSS growth, 16 envs)")


def print_training(r: dict) -> None:
    print(f"PPO training, {r['aircraft']}, wind {r['wind']}, {r['n_envs']} envs ({r['vec_env']}), "
          f"{r['torch_threads']} torch thread(s), {r['samples_per_run']} samples per run, medians of {r['repeats']}")
    print(f"  {'policy':10s}{'samples/s':>10s}{'vs ' + r['reference_policy']:>12s}{'env':>8s}{'update':>8s}"
          f"{'other':>8s}{'bare env':>10s}{'vs bare':>9s}   (shares of the wall time; other: acting, buffer;"
          f" bare env: steps/s of the same envs without a learner)")
    for name, p in r["policies"].items():
        other = 1.0 - p["env_share"] - p["update_share"]
        print(f"  {name:10s}{p['samples_per_s']:10.0f}{p['speed_ratio']:12.2f}{p['env_share']:8.0%}"
              f"{p['update_share']:8.0%}{other:8.0%}{p['bare_env_steps_per_s']:10.0f}{p['ratio_to_bare_env']:9.2f}")
    print(f"  load average (1 min) {r['load_avg_1min'][0]:.1f} before, {r['load_avg_1min'][1]:.1f} after, "
          f"{r['cpus']} CPUs")


def print_evaluation(r: dict) -> None:
    print(f"flying {r['flights']} {r['scenarios']} flights, {r['aircraft']}, wind {r['wind']}, {r['workers']} workers, "
          f"medians of {r['repeats']}; policy {r['policy']}")
    print(f"  {'controller':18s}{'wall s':>8s}{'vs PID':>8s}{'steps':>9s}{'early ends':>12s}")
    for label, s in r["sides"].items():
        print(f"  {label:18s}{s['wall_s']:8.1f}{s['ratio_to_pid']:8.2f}{s['steps']:9d}{s['early_ends']:12d}")
    print(f"  numpy actor against SB3 predict: largest action difference {r['actor_max_abs_diff']:.2g}")
    print(f"  load average (1 min) {r['load_avg_1min'][0]:.1f} before, {r['load_avg_1min'][1]:.1f} after, "
          f"{r['cpus']} CPUs")
