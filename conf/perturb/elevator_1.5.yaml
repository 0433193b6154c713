# @package aircraft.perturb
# 1.5 x the pitch moment per unit elevator (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
elevator: 1.5
