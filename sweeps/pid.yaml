# Optuna search space of `python -m fwexp tune target=pid`.
# Each key is a dotted path into the controller config (conf/controller/pid.yaml); each value
# a float range {low, high, log} or {choices: [...]}. Log scales for gains and time constants:
# what matters is their ratio, not their difference. The keys tune `gains.default`, the X8's
# gains; for another aircraft point them at its own section (e.g. gains.c172p.roll.tc_s,
# which must then exist in pid.yaml). Ranges bracket the hand-set values by about 4x.
params:
  gains.default.roll.tc_s: {low: 0.1, high: 1.0, log: true}
  gains.default.roll.rate_max_dps: {low: 30.0, high: 180.0, log: true}
  gains.default.roll.rate.p: {low: 0.1, high: 1.6, log: true}
  gains.default.roll.rate.i: {low: 0.05, high: 0.8, log: true}
  gains.default.roll.rate.ff: {low: 0.1, high: 1.6, log: true}
  gains.default.pitch.tc_s: {low: 0.07, high: 0.8, log: true}
  gains.default.pitch.rate_max_dps: {low: 30.0, high: 180.0, log: true}
  gains.default.pitch.rate.p: {low: 0.1, high: 1.6, log: true}
  gains.default.pitch.rate.i: {low: 0.25, high: 4.0, log: true}
  gains.default.pitch.rate.ff: {low: 0.3, high: 3.0, log: true}
  gains.default.airspeed.p: {low: 0.1, high: 1.6, log: true}
  gains.default.airspeed.i: {low: 0.05, high: 0.8, log: true}
  gains.default.airspeed_filter_s: {low: 0.05, high: 1.0, log: true}
  gains.default.climb_ff: {low: 1.0, high: 10.0, log: true}
