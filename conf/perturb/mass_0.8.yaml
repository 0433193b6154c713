# @package aircraft.perturb
# 20 % lighter, removed at the CG (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
mass: 0.8
