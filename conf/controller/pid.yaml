# Cascaded PID autopilot (PX4 / ArduPlane fixed-wing style), fwexp.controllers.pid; see docs/PID.md.
# Plain data, no _target_: fwexp.controllers.build_controller dispatches on `type`.
# Units: loop outputs are normalised actions (-1..1, throttle -1..1 = 0..100 %) in "moment sense"
# (positive = positive roll/pitch/yaw moment), at the reference airspeed; rate errors in rad/s.
type: pid
trim_feedforward: true        # start surfaces and throttle from the trim table (PX4's airspeed-dependent trim)
gains:
  # `default` applies to every aircraft; a section named after the aircraft (aircraft.name)
  # is deep-merged over it, so it lists only the keys that differ.
  default:
    airspeed_ref_mps: null      # V_ref of the gain scaler (V_ref/V)^2; null: middle of the aircraft's airspeed range
    scaler_airspeed_mps: null   # [min, max] airspeed the scaler sees; null: the aircraft's airspeed range
    turn_compensation: true     # add the coordinated-turn yaw rate g tan(phi) cos(theta)/V to the p, q setpoints
    turn_roll_max_deg: 60.0     # |roll| clipped to this in the turn terms (tan(phi) grows without bound)
    signs: {aileron: 1.0, elevator: -1.0, rudder: -1.0}  # action per positive body moment (+elevator = nose down)
    roll:
      tc_s: 0.4                 # angle loop: roll-rate setpoint = roll error / tc_s
      rate_max_dps: 90.0        # limit of the roll-rate setpoint, deg/s
      rate: {p: 0.3, i: 0.2, ff: 0.3, i_max: 0.2}   # per rad/s of p error, per rad of its integral, per rad/s of setpoint
    pitch:
      tc_s: 0.25                # angle loop: pitch-rate setpoint = pitch error / tc_s
      rate_max_dps: 60.0        # limit of the pitch-rate setpoint, deg/s
      rate: {p: 0.4, i: 0.5, ff: 0.4, i_max: 0.3}
    yaw:
      mode: "off"               # off | damper (r -> 0) | coordinated (r -> g tan(phi) cos(theta)/V via Euler->body)
      beta_gain: 0.0            # rad/s of yaw-rate setpoint per rad of sideslip (coordinated: drives beta -> 0)
      rate_max_dps: 30.0        # limit of the yaw-rate setpoint, deg/s
      rate: {p: 0.0, i: 0.0, ff: 0.0, i_max: 0.2}
    airspeed: {p: 0.4, i: 0.2, ff: 0.0, i_max: 0.5}  # throttle per m/s of error, per m of its integral
  x8: {}
  c172p:
    yaw:
      mode: coordinated
      beta_gain: 1.0
      rate: {p: 0.5, i: 0.2, ff: 0.5, i_max: 0.2}
