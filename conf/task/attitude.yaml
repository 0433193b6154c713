# The paper's tracking task (Zhen et al. 2020, Table I), at 100 Hz control.
control_hz: 100         # agent rate (Hz), the paper's
sim_hz: 500             # JSBSim rate (Hz), a multiple of control_hz; X8 doublet within 0.34 deg of 4 kHz (0.9 at 200 Hz)
episode_s: 20.0         # 2000 steps at 100 Hz
history: 5              # m: rows of past states in the observation
features: [roll_deg, pitch_deg, airspeed_mps, p_dps, q_dps, r_dps, alpha_deg, beta_deg,
           roll_err_deg, pitch_err_deg, airspeed_err_mps, action]  # N columns; action = previous action per channel
flatten: false          # true: a flat (history * N) vector for MLP policies
error_avg_s: 2.0        # time constant (s) of the features <channel>_err_avg_<unit>: each error's exponential mean
action_delay_s: 0.0     # s: each action reaches the surfaces this much later, in whole control steps (an
                        #   actuator's and a link's delay); [min, max]: drawn per reset (training for one)
altitude_m: 1000.0      # initial altitude, as the paper
altitude_floor_m: 100.0 # terminate below this height above ground
max_pitch_deg: 85.0     # Table I constraint
max_rate_dps: 720.0     # Table I constraint on p, q, r
termination: end        # what an early end (the limits above) does: end: the episode just ends; penalty: the
                        #   ending step also costs the worst the steps left could have cost, so ending never
                        #   pays, whatever the reward; none: the paper's, only the ground or a non-finite
                        #   state end a flight (with that penalty), the limits above are not checked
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
  # Drawn independently, most Table I pairs cannot be held in steady flight (docs/ENVELOPE.md).
  # ignore: independent draws (the paper's); clamp: move the airspeed to the nearest holdable
  # one for the drawn pitch; resample: draw the whole setpoint again until pitch and airspeed
  # lie inside the envelope. resample is the default: every target can be reached, the
  # targets stay uniform over what can be held, and none piles up on the envelope's edge
  # (clamp puts every unholdable draw there, and keeps pitches no airspeed can hold).
  envelope: resample
  margin_deg: 1.0       # pitch inside the envelope by at least this, leaving the throttle room against turbulence
  changes: [0, 0]       # [min, max] further setpoints per episode, at random times (a flight as users fly it)
  min_hold_s: 3.0       # each setpoint is held this long at least
