# @package aircraft.perturb
# every factor drawn within ±10 % at each reset (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
random_pct: 10.0
