# Bøhn et al. 2019's test set: 100 random flights, one step command each, 15 s.
name: steps              # label in metrics.json and the report
generator: random_steps  # fwexp.eval.scenarios.GENERATORS
purpose: test            # test: report tables | tuning: the PID tuner only
count: 100               # flights
seed: 0                  # the same seed always gives the same flights
duration_s: 15.0         # per flight
segments: 1              # setpoint steps per flight, evenly spaced in time
initial:                 # uniform [min, max]; absent: trimmed level flight (rates 0)
  roll_deg: [-60.0, 60.0]
  pitch_deg: [-25.0, 25.0]
  airspeed_mps: null     # null: the aircraft's airspeed range (X8: 15-25 m/s)
setpoint:                # uniform [min, max]
  roll_deg: [-15.0, 15.0]
  pitch_deg: [-10.0, 10.0]
  airspeed_delta_mps: [-3.0, 3.0]  # relative to the initial airspeed, clamped to the aircraft range
