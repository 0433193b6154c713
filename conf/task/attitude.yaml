# The paper's tracking task (Zhen et al. 2020, Table I), at 100 Hz control.
control_hz: 100         # agent rate (Hz), the paper's
sim_hz: 500             # JSBSim rate (Hz), a multiple of control_hz; X8 doublet within 0.34 deg of 4 kHz (0.9 at 200 Hz)
episode_s: 20.0         # 2000 steps at 100 Hz
history: 5              # m: rows of past states in the observation
features: [roll_deg, pitch_deg, airspeed_mps, p_dps, q_dps, r_dps, alpha_deg, beta_deg,
           roll_err_deg, pitch_err_deg, airspeed_err_mps, action]  # N columns; action = previous action per channel
flatten: false          # true: a flat (history * N) vector for MLP policies
altitude_m: 1000.0      # initial altitude, as the paper
altitude_floor_m: 100.0 # terminate below this height above ground
max_pitch_deg: 85.0     # Table I constraint
max_rate_dps: 720.0     # Table I constraint on p, q, r
initial:                # uniform ranges of the initial state [min, max]
  roll_deg: [-30.0, 30.0]
  pitch_deg: [-20.0, 20.0]
  airspeed_mps: null    # null: the aircraft's airspeed range
  p_dps: [-30.0, 30.0]
  q_dps: [-30.0, 30.0]
  r_dps: [-30.0, 30.0]
setpoint:               # Table I target ranges, one setpoint drawn per episode
  roll_deg: [-30.0, 30.0]
  pitch_deg: [-30.0, 30.0]
  airspeed_mps: null    # null: the aircraft's airspeed range (X8: 15-25 m/s)
