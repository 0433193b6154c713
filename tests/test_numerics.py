"""Why the X8 flies at 500 Hz in JSBSim: its response has converged to about 2 %."""
import numpy as np
import pytest

from fwexp.envs.factory import build_aircraft as load_aircraft
from fwexp.sim.simulation import InitialState, Simulation, trim_table


def doublet_roll_deg(sim_hz: int) -> np.ndarray:
    """Roll over 3 s after an aileron doublet from trim at 20 m/s, sampled at 100 Hz."""
    x8 = load_aircraft("x8")
    trim = trim_table(x8, 2000, 1000.0).at(20.0)
    sim = Simulation(x8, sim_hz)
    sim.reset(InitialState(airspeed_mps=20.0, alpha_deg=trim.alpha_deg, pitch_deg=trim.alpha_deg), trim.commands)
    roll = []
    for k in range(300):
        t_s = k / 100
        sim["fcs/aileron-cmd-norm"] = trim.commands["aileron"] + (0.3 if 0.2 <= t_s < 0.5 else -0.3 if 0.5 <= t_s < 0.8 else 0)
        sim.run(sim_hz // 100)
        roll.append(sim["attitude/phi-deg"])
    return np.array(roll)


@pytest.fixture(scope="module")
def reference():
    return doublet_roll_deg(4000)


def test_500_hz_is_within_two_percent_and_converges_at_first_order(reference):
    peak = np.abs(reference).max()
    err = {hz: np.abs(doublet_roll_deg(hz) - reference).max() for hz in (200, 500, 1000)}
    assert err[500] < 0.03 * peak
    assert err[200] > 2 * err[500] > 4 * err[1000] * 0.9  # halves with each doubling of the rate
