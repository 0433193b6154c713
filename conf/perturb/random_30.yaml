# @package aircraft.perturb
# every factor drawn within ±30 % at each reset (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
random_pct: 30.0
