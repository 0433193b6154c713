# @package aircraft.perturb
# inertia tensor x1.5: slower rotation for the same moment (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
inertia: 1.5
