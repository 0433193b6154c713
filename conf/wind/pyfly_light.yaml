# Turbulence as strong as PyFly's "light" (the simulator of Bøhn et al. 2019), for tables laid
# beside theirs. PyFly applies MIL-F-8785C's low-altitude Dryden model (W20 = 15 kt) at h = 100,
# weaker than the standard's own intensity at our 1000 m (wind=light); JSBSim's Milspec model
# at 1000 m reads only the severity table, so the index is the one whose measured 3-axis RMS
# matches PyFly's (1.17 m/s): see docs/WIND.md.
_target_: fwexp.sim.wind.Turbulence
windspeed_20ft_kt: 15.0   # below 1000 ft only (not reached at 1000 m)
severity: 2              # JSBSim probability-of-exceedance row (see fwexp/sim/wind.py)
mean: null
