# Eq. (9) of Zhen et al. 2020 with the paper's starting values: R = -sum clip(|e|/mu, 0, lambda).
mu:                # error scale: roll and pitch in deg, airspeed in m/s
  roll: 50.0
  pitch: 25.0
  airspeed: 40.0
lam:               # cap per channel; the caps sum to 1, so R is in [-1, 0]
  roll: 0.5
  pitch: 0.25
  airspeed: 0.25
