# Sinusoidal commands like the paper's sine-tracking figures: one flight per channel, plus all at once.
name: paper_sines
generator: channel_sines
purpose: test
duration_s: 20.0
airspeed_mps: null    # start: null = middle of the aircraft range
combined: true        # add a flight with every sine at once
sines:                # per channel: amplitude (deg or m/s), period_s, phase_deg; offset defaults to the start
  roll_deg: {amplitude: 20.0, period_s: 10.0, phase_deg: 0.0}
  pitch_deg: {amplitude: 10.0, period_s: 10.0, phase_deg: 0.0}
  airspeed_mps: {amplitude: 3.0, period_s: 10.0, phase_deg: 0.0}
