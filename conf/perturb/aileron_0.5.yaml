# @package aircraft.perturb
# half the roll (and yaw) moment per unit aileron (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
aileron: 0.5
