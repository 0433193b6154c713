# MIL-F-8785C severe turbulence: JSBSim Milspec Dryden (atmosphere/turb-type 3).
_target_: fwexp.sim.wind.Turbulence
# Wind at 20 ft AGL, kt; sets the intensity below 1000-2000 ft (sigma_w = 0.1 * W20).
windspeed_20ft_kt: 45.0
# High-altitude (> 2000 ft) probability-of-exceedance curve: 1e-5 -> JSBSim index 6.
# A level name (light/moderate/severe) or a raw JSBSim index 0..7.
severity: severe
# Optional mean wind, e.g.
# {_target_: fwexp.sim.wind.ConstantWind, speed_mps: [0, 8], direction_deg: [0, 360]}
mean: null
