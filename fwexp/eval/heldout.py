"""The project's own held-out flights, ``conf/scenarios/heldout.json``: never trained, tuned or selected on.

``python -m fwexp.eval.heldout`` writes the file again, the same bytes from the same seed;
``python -m fwexp.eval.heldout --select`` writes ``select.json``, flights drawn the same way from
a seed of their own, to choose variants on before they are judged on ``heldout``. Two
kinds of 20 s flight, each setpoint a pitch and airspeed pair the X8 holds in steady flight at
every bank up to 30° with a margin (:func:`fwexp.sim.envelope.envelope_for_roll`):

* ``steps``: from trimmed level flight at a random airspeed, two setpoints, the second at 10 s;
* ``upsets``: from a Table I upset (roll, pitch and body rates), three setpoints, the changes
  near 7 s and 13 s.

Roll setpoints lie in ±30°, pitch is drawn from ±30° and airspeed from the aircraft's range,
then drawn again until the pair holds: uniform over what the aircraft can hold.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fwexp.eval.scenarios import Scenario, write_file
from fwexp.resources import CONF_DIR, load_option
from fwexp.sim.aircraft import aircraft_spec
from fwexp.sim.envelope import envelope_for_roll

SEED = 20261218           # used by no other set or run: these flights are drawn apart from everything tuned
AIRCRAFT = "x8"
DURATION_S = 20.0
COUNT_PER_KIND = 30
ROLL_DEG, PITCH_DEG = (-30.0, 30.0), (-30.0, 30.0)
MARGIN_DEG = 2.0          # inside the envelope by this pitch: holdable in turbulence, with throttle to spare
UPSET = {"roll_deg": (-60.0, 60.0), "pitch_deg": (-25.0, 25.0), "p_dps": (-30.0, 30.0),
         "q_dps": (-30.0, 30.0), "r_dps": (-30.0, 30.0)}
UPSET_CHANGES_S = (20.0 / 3, 40.0 / 3)  # the two changes of an upset flight, each moved by up to ±1 s
PATH = CONF_DIR / "scenarios" / "heldout.json"
SELECT_SEED = 20261219    # the selection set's: heldout's kind of flight, none of its draws
SELECT_PATH = CONF_DIR / "scenarios" / "select.json"


def _draw(rng: np.random.Generator, lo_hi) -> float:
    return round(float(rng.uniform(*lo_hi)), 2)


def _setpoint(rng: np.random.Generator, holds, airspeed_mps) -> dict:
    """One holdable [roll, pitch, airspeed] setpoint, uniform over the holdable pairs."""
    while True:
        roll, pitch, speed = _draw(rng, ROLL_DEG), _draw(rng, PITCH_DEG), _draw(rng, airspeed_mps)
        if holds(pitch, speed, MARGIN_DEG):
            return {"roll_deg": roll, "pitch_deg": pitch, "airspeed_mps": speed}


def flights(seed: int = SEED, name: str = "heldout") -> list[Scenario]:
    """The held-out flights (or, with the selection set's seed and name, those): ``COUNT_PER_KIND``
    steps flights, then as many upsets, named ``<name>_steps_000`` ..."""
    rng = np.random.default_rng(seed)
    airspeed_mps = tuple(aircraft_spec(AIRCRAFT).airspeed_mps)
    task = load_option("task", "attitude")  # the start altitude and JSBSim rate the flights fly at
    holds = envelope_for_roll(AIRCRAFT, task["altitude_m"], task["sim_hz"], max(abs(r) for r in ROLL_DEG)).holds
    out = []
    for i in range(COUNT_PER_KIND):
        initial = {"roll_deg": 0.0, "airspeed_mps": _draw(rng, airspeed_mps)}  # pitch: the env's trim
        points = [{"t_s": t_s, **_setpoint(rng, holds, airspeed_mps)} for t_s in (0.0, DURATION_S / 2)]
        out.append(Scenario(f"{name}_steps_{i:03d}", DURATION_S, initial, setpoints=tuple(points)))
    for i in range(COUNT_PER_KIND):
        initial = {k: _draw(rng, r) for k, r in UPSET.items()}
        initial["airspeed_mps"] = _draw(rng, airspeed_mps)
        times = [0.0] + [round(t + float(rng.uniform(-1.0, 1.0)), 2) for t in UPSET_CHANGES_S]
        points = [{"t_s": t_s, **_setpoint(rng, holds, airspeed_mps)} for t_s in times]
        out.append(Scenario(f"{name}_upsets_{i:03d}", DURATION_S, initial, setpoints=tuple(points)))
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m fwexp.eval.heldout", description=__doc__.splitlines()[0])
    parser.add_argument("--select", action="store_true", help="the selection set (seed, names, file) instead")
    parser.add_argument("--out", type=Path, default=None, help=f"where to write (default {PATH}, or {SELECT_PATH})")
    args = parser.parse_args(argv)
    seed, name, path = (SELECT_SEED, "select", SELECT_PATH) if args.select else (SEED, "heldout", PATH)
    out = args.out or path
    write_file(flights(seed, name), out)
    print(f"wrote {COUNT_PER_KIND * 2} flights to {out}")


if __name__ == "__main__":
    main()
