# @package aircraft.perturb
# every factor drawn within ±20 % at each reset (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
random_pct: 20.0
