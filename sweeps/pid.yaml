# Optuna search space of `python -m fwexp tune target=pid`.
# Each key is a dotted path into the controller config (conf/controller/pid.yaml); each value
# a float range {low, high, log} or {choices: [...]}. Log scales for gains and time constants:
# what matters is their ratio, not their difference.
params:
  gains.default.roll.tc_s: {low: 0.15, high: 1.2, log: true}
  gains.default.roll.rate.p: {low: 0.05, high: 1.5, log: true}
  gains.default.roll.rate.i: {low: 0.01, high: 1.0, log: true}
  gains.default.roll.rate.ff: {low: 0.05, high: 1.0, log: true}
  gains.default.pitch.tc_s: {low: 0.1, high: 1.0, log: true}
  gains.default.pitch.rate.p: {low: 0.05, high: 1.5, log: true}
  gains.default.pitch.rate.i: {low: 0.01, high: 1.5, log: true}
  gains.default.pitch.rate.ff: {low: 0.05, high: 1.0, log: true}
  gains.default.airspeed.p: {low: 0.05, high: 1.5, log: true}
  gains.default.airspeed.i: {low: 0.01, high: 1.0, log: true}
