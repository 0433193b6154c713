# Moderate turbulence plus discrete 1-cos gusts at Poisson-distributed times.
_target_: fwexp.sim.wind.Gusty
turbulence:  # the continuous part (same as moderate.yaml)
  _target_: fwexp.sim.wind.Turbulence
  windspeed_20ft_kt: 30.0  # wind at 20 ft AGL, kt (low-altitude intensity)
  severity: moderate       # high-altitude POE curve 1e-3 -> JSBSim index 4
  mean: null               # optional ConstantWind mean wind
gust_rate_per_min: 4.0     # mean number of gust starts per minute (Poisson process)
gust_speed_mps: [2.0, 6.0] # peak gust speed, m/s, uniform per gust
gust_duration_s: [1.0, 4.0] # total gust length (rise + fall), s, uniform per gust
gust_direction: 3d         # 3d: uniform on the sphere | horizontal | vertical (up or down)
