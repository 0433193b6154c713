# @package aircraft.perturb
# 20 % less thrust at every throttle and airspeed (docs/ROBUSTNESS.md); the keys left out keep the aircraft's own perturb values.
thrust: 0.8
