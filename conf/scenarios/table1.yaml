# The paper's Table I ranges (Zhen et al.): initial state and targets as the training task draws them, 20 s.
name: table1
generator: random_steps
purpose: test
count: 100
seed: 1
duration_s: 20.0
segments: 1
initial:                 # Table I initial-state ranges
  roll_deg: [-30.0, 30.0]
  pitch_deg: [-20.0, 20.0]
  airspeed_mps: null     # the aircraft's range
  p_dps: [-30.0, 30.0]
  q_dps: [-30.0, 30.0]
  r_dps: [-30.0, 30.0]
setpoint:                # Table I target ranges
  roll_deg: [-30.0, 30.0]
  pitch_deg: [-30.0, 30.0]
  airspeed_mps: null     # the aircraft's range (X8: 15-25 m/s)
