# @package aircraft.perturb
# 20 % heavier, added at the CG: trim alpha and stall speed up (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
mass: 1.2
