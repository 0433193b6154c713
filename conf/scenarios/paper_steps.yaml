# Step commands like the paper's Figs. 4-6: one flight per channel, the others hold level flight.
name: paper_steps
generator: channel_steps
purpose: test
duration_s: 20.0
airspeed_mps: null          # start (and airspeed base): null = middle of the aircraft range (X8: 20 m/s)
step_times_s: [0.0, 7.0, 14.0]  # when each level is commanded
levels:
  roll_deg: [20.0, -20.0, 0.0]        # 0 -> 20 -> -20 -> 0 deg
  pitch_deg: [10.0, -10.0, 0.0]       # level -> 10 -> -10 -> 0 deg
  airspeed_delta_mps: [3.0, -3.0, 0.0]  # relative to the start airspeed
