# The paper's Table I target ranges (Zhen et al. 2020) from the initial states +experiment=paper draws, 20 s.
name: table1             # label in metrics.json and the report
generator: random_steps  # fwexp.eval.scenarios.GENERATORS
purpose: test            # test: report tables | tuning: the PID tuner only
count: 100               # flights
seed: 1                  # apart from steps (0) and tuning (1000)
duration_s: 20.0         # the paper's episode
segments: 1              # one target per flight, as in training
initial:                 # ours, uniform [min, max]: Table I gives no initial ranges (conf/experiment/paper.yaml)
  roll_deg: [-30.0, 30.0]
  pitch_deg: [-20.0, 20.0]
  airspeed_mps: null     # the aircraft's range
  p_dps: [-30.0, 30.0]
  q_dps: [-30.0, 30.0]
  r_dps: [-30.0, 30.0]
setpoint:                # Table I target ranges, uniform [min, max]
  roll_deg: [-30.0, 30.0]
  pitch_deg: [-30.0, 30.0]
  airspeed_mps: null     # the aircraft's range (X8: 15-25 m/s)
