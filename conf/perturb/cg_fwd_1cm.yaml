# @package aircraft.perturb
# CG 1 cm forward: more static margin, more elevator to trim (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
cg_aft_m: -0.01
