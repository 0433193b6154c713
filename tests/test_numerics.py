"""Why the X8 flies at 500 Hz in JSBSim: the trajectory has converged there."""
import numpy as np

from fwexp.sim.aircraft import load_aircraft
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


def test_500_hz_has_converged_and_250_hz_has_not():
    reference = doublet_roll_deg(4000)
    err_500 = np.abs(doublet_roll_deg(500) - reference).max()
    err_250 = np.abs(doublet_roll_deg(250) - reference).max()
    assert err_500 < 1.5          # degrees, over a doublet reaching tens of degrees
    assert err_250 > 3 * err_500  # the lateral mode is stiff: 250 Hz is not yet numerically sound
