# Steady horizontal mean wind, drawn once per episode (no turbulence).
_target_: fwexp.sim.wind.ConstantWind
speed_mps: [0.0, 10.0]       # wind speed, m/s, uniform in [min, max] (a scalar fixes it)
direction_deg: [0.0, 360.0]  # where the wind blows FROM, deg clockwise from north, uniform
