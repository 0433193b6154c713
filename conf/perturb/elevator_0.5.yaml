# @package aircraft.perturb
# half the pitch moment per unit elevator (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
elevator: 0.5
