# @package aircraft.perturb
# the model itself: every factor 1, no shift, no random draw (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
mass: 1.0
inertia: 1.0
aileron: 1.0
elevator: 1.0
thrust: 1.0
cg_aft_m: 0.0
random_pct: 0.0
random_cg_m: 0.0
