# @package aircraft.perturb
# CG 1 cm aft: the static margin (2.2 cm on the X8) halved (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
cg_aft_m: 0.01
