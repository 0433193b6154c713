"""``python -m fwexp envelope``: the pitch an aircraft can hold in steady flight at each airspeed.

Writes ``envelope.json`` (the wings-level and banked envelopes, and how many of each scenario
set's setpoints lie outside) and ``envelope.png`` (pitch against airspeed, the holdable
region shaded, the scenario setpoints drawn over it). The method: :mod:`fwexp.sim.envelope`.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import yaml
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from omegaconf import DictConfig, OmegaConf

from fwexp.config import ConfigError
from fwexp.envs.factory import build_aircraft
from fwexp.eval.scenarios import Scenario, generate
from fwexp.resources import group_file, group_options
from fwexp.sim.envelope import Envelope, envelope

_MARKERS = ("o", "x", "^", "s")


def setpoint_pairs(scenarios: Sequence[Scenario]) -> list[tuple[float, float]]:
    """``(pitch_deg, airspeed_mps)`` of every step command; a key a step leaves out keeps its
    previous value (from the initial state at first). Steps before both are known, and
    sine scenarios, give none."""
    pairs = []
    for s in scenarios:
        held = {k: s.initial[k] for k in ("pitch_deg", "airspeed_mps") if k in s.initial}
        for point in s.setpoints:
            held.update({k: point[k] for k in ("pitch_deg", "airspeed_mps") if k in point})
            if len(held) == 2:
                pairs.append((held["pitch_deg"], held["airspeed_mps"]))
    return pairs


def outside(env: Envelope, pairs: Sequence[tuple[float, float]], margin_deg: float) -> dict:
    """How many ``pairs`` the envelope does not hold (by ``margin_deg``)."""
    n_out = sum(not env.holds(p, v, margin_deg) for p, v in pairs)
    return {"setpoints": len(pairs), "outside": n_out, "fraction": n_out / len(pairs) if pairs else float("nan")}


def figure(level: Envelope, banked: Sequence[Envelope], sets: dict, stats: dict) -> Figure:
    """Pitch against airspeed: the wings-level region shaded, banked limits dashed, setpoints over it."""
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    v = level.airspeeds_mps
    ax.fill_between(v, level.pitch_min_deg, level.pitch_max_deg, color="C0", alpha=0.25,
                    label="holdable, wings level")
    for k, env in enumerate(banked):
        style = dict(color=f"C{k + 1}", ls="--", lw=1.2)
        ax.plot(v, env.pitch_min_deg, label=f"limits at {env.bank_deg:g}° bank", **style)
        ax.plot(v, env.pitch_max_deg, **style)
    for k, (name, pairs) in enumerate(sets.items()):
        if pairs:
            p, s = zip(*pairs)
            ax.scatter(s, p, s=14, marker=_MARKERS[k % len(_MARKERS)], color=f"C{k + 3}", alpha=0.7,
                       label=f"{name}: {100 * stats[name]['fraction']:.0f} % of {len(pairs)} outside")
    ax.set_xlabel("airspeed Va [m/s]")
    ax.set_ylabel("pitch θ [deg]")
    ax.set_title(f"{level.aircraft}: steady pitch range at {level.altitude_m:g} m (throttle and elevator within limits)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return fig


def check(cfg: DictConfig, env=None) -> None:
    """Banks in range, scenario sets that exist."""
    bad = [b for b in cfg.envelope.bank_deg if not 0.0 < abs(b) < 80.0]
    if bad:
        raise ConfigError(f"envelope.bank_deg: {list(bad)} not within (0, 80) deg in magnitude")
    unknown = [s for s in cfg.envelope.scenarios if s not in group_options("scenarios")]
    if unknown:
        raise ConfigError(f"envelope.scenarios: unknown {unknown} (allowed: {', '.join(group_options('scenarios'))})")
    if not cfg.envelope.margin_deg >= 0.0:
        raise ConfigError(f"envelope.margin_deg must be >= 0 (got {cfg.envelope.margin_deg})")


def run(cfg: DictConfig, out_dir: Path) -> dict:
    """Compute (or read from the cache) the envelopes, count the setpoints outside, write
    ``envelope.json`` and ``envelope.png`` into ``out_dir`` and print the table."""
    spec = build_aircraft(OmegaConf.to_container(cfg.aircraft, resolve=True))
    alt_m, sim_hz = float(cfg.task.altitude_m), int(cfg.task.sim_hz)
    level = envelope(spec, alt_m, sim_hz)
    banked = [envelope(spec, alt_m, sim_hz, float(b)) for b in cfg.envelope.bank_deg]
    sets = {}
    for name in cfg.envelope.scenarios:
        path = group_file("scenarios", name)
        sets[name] = setpoint_pairs(generate(yaml.safe_load(path.read_text()), spec.airspeed_mps, str(path)))
    stats = {name: outside(level, pairs, float(cfg.envelope.margin_deg)) for name, pairs in sets.items()}
    result = {"aircraft": spec.name, "altitude_m": alt_m, "sim_hz": sim_hz, "margin_deg": float(cfg.envelope.margin_deg),
              "envelope": level.to_dict(), "banked": [e.to_dict() for e in banked], "outside": stats}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "envelope.json").write_text(json.dumps(result, indent=1))
    figure(level, banked, sets, stats).savefig(out_dir / "envelope.png", dpi=120)
    print_result(result)
    print(f"run dir: {out_dir} (envelope.json, envelope.png)")
    return result


def print_result(r: dict) -> None:
    env = Envelope.from_dict(r["envelope"])
    banked = [Envelope.from_dict(b) for b in r["banked"]]
    print(f"{r['aircraft']} at {r['altitude_m']:g} m, JSBSim {r['sim_hz']} Hz: steady pitch range [deg]")
    print("  airspeed  wings level" + "".join(f"   {b.bank_deg:g}° bank" for b in banked))
    for k, v in enumerate(env.airspeeds_mps):
        if k % 2 == 0 or len(env.airspeeds_mps) < 12:
            cols = [f"{e.pitch_min_deg[k]:+6.1f} {e.pitch_max_deg[k]:+6.1f}" for e in (env, *banked)]
            print(f"  {v:6.1f}    " + "   ".join(cols))
    for name, s in r["outside"].items():
        print(f"  {name}: {s['outside']} of {s['setpoints']} setpoints outside ({100 * s['fraction']:.0f} %), "
              f"margin {r['margin_deg']:g} deg")
