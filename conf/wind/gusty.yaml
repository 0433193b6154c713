# Moderate turbulence (conf/wind/moderate.yaml, composed) plus discrete 1-cos gusts at Poisson-distributed times.
defaults:
  - moderate@turbulence    # the continuous part: turbulence.* as moderate.yaml sets it
  - _self_

_target_: fwexp.sim.wind.Gusty
gust_rate_per_min: 4.0     # mean number of gust starts per minute (Poisson process)
gust_speed_mps: [2.0, 6.0] # peak gust speed, m/s, uniform per gust
gust_duration_s: [1.0, 4.0] # total gust length (rise + fall), s, uniform per gust
gust_direction: 3d         # 3d: uniform on the sphere | horizontal | vertical (up or down)
