# No wind, no gusts, turbulence off.
_target_: fwexp.sim.wind.Calm
