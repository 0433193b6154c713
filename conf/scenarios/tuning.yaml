# Like steps.yaml but seeded apart: the PID tuner's objective. Never a test result.
name: tuning             # label in metrics.json and the report
generator: random_steps  # fwexp.eval.scenarios.GENERATORS
purpose: tuning          # the report leaves these runs out (report.include_tuning=true keeps them)
count: 30                # small: the tuner flies the set once per trial
seed: 1000               # not steps.yaml's seed, so tuned gains are not fitted to the test set
duration_s: 15.0         # per flight
segments: 1              # setpoint steps per flight, evenly spaced in time
initial:                 # uniform [min, max], as steps.yaml
  roll_deg: [-60.0, 60.0]
  pitch_deg: [-25.0, 25.0]
  airspeed_mps: null     # null: the aircraft's airspeed range
setpoint:                # uniform [min, max], as steps.yaml
  roll_deg: [-15.0, 15.0]
  pitch_deg: [-10.0, 10.0]
  airspeed_delta_mps: [-3.0, 3.0]  # relative to the initial airspeed, clamped to the aircraft range
