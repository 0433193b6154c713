# Cascaded PID autopilot (PX4 / ArduPlane fixed-wing style), fwexp.controllers.pid; see docs/PID.md.
# Plain data, no _target_: fwexp.controllers.build_controller dispatches on `type`.
# Units: loop outputs are normalised actions (-1..1; throttle -1..1 = 0..100 %) in "moment sense"
# (positive = positive roll / pitch / yaw moment) at the reference airspeed; rate errors in rad/s.
#   python -m fwexp evaluate controller=pid wind=moderate
#   python -m fwexp evaluate controller=pid controller.gains.default.roll.tc_s=0.4     # every aircraft
#   python -m fwexp evaluate controller=pid +controller.gains.x8.roll.tc_s=0.4         # the X8 only (+: x8 lists no keys)
type: pid
file: null                    # a YAML merged over these keys, e.g. best_pid.yaml from `fwexp tune`
trim_feedforward: true          # start surfaces and throttle from the trim table (PX4's airspeed-dependent trim)
gains:
  # `default` applies to every aircraft; the section named after the aircraft (aircraft.name) is
  # deep-merged over it and lists only the keys that differ. `default` holds the X8 tuning (hand-tuned
  # on conf/scenarios/tuning.yaml-style flights, docs/PID.md).
  default:
    airspeed_ref_mps: null      # V_ref of the gain scaler s = V_ref/V; null: middle of the aircraft's airspeed range
    scaler_airspeed_mps: null   # [min, max] airspeed the scaler sees; null: the aircraft's airspeed range
    turn_compensation: true     # add the coordinated-turn yaw rate g tan(phi) cos(theta)/V to the p, q setpoints
    turn_roll_max_deg: 60.0     # |roll| clipped to this in the turn terms (tan(phi) grows without bound)
    airspeed_filter_s: 0.3      # low-pass time constant on the airspeed the throttle and scaler see, s (turbulence)
    climb_ff: 5.0               # throttle per unit sin(pitch_sp - alpha_trim): X8 weight / thrust slope ~ 33 N / 6.3 N
    signs: {aileron: 1.0, elevator: -1.0, rudder: -1.0}  # action per positive body moment (+elevator = nose down)
    roll:
      tc_s: 0.3                 # angle loop: roll-rate setpoint = roll error / tc_s
      rate_max_dps: 90.0        # limit of the roll-rate setpoint, deg/s (faster rolls pitch the X8 up: Ixz coupling)
      # rate loop: p per rad/s of rate error, i per rad of its integral, ff per rad/s of rate setpoint,
      # i_max = limit of the integrator's output; P and I scale with s^2, FF with s
      rate: {p: 0.4, i: 0.2, ff: 0.4, i_max: 0.2}
    pitch:
      tc_s: 0.2                 # angle loop: pitch-rate setpoint = pitch error / tc_s
      rate_max_dps: 90.0        # limit of the pitch-rate setpoint, deg/s
      rate: {p: 0.4, i: 1.0, ff: 1.2, i_max: 0.3}
    yaw:
      mode: "off"               # off (rudder at trim) | damper (r -> 0) | coordinated (r -> g tan(phi) cos(theta)/V, Euler->body)
      beta_gain: 0.0            # rad/s of yaw-rate setpoint per rad of sideslip (coordinated: drives beta -> 0)
      rate_max_dps: 30.0        # limit of the yaw-rate setpoint, deg/s
      rate: {p: 0.0, i: 0.0, ff: 0.0, i_max: 0.2}
    airspeed: {p: 0.4, i: 0.2, ff: 0.0, i_max: 0.5}  # throttle per m/s of error, per m of its integral; ff unused
  x8: {}                        # the X8 flies `default`
  c172p:                        # slower rolls and pitch, a rudder, a heavy airframe
    airspeed_filter_s: 0.1      # the engine already lags; more filtering made the airspeed overshoot
    climb_ff: 8.0               # ~ weight / thrust slope of the C172
    roll: {tc_s: 0.5, rate_max_dps: 30.0, rate: {p: 0.5, i: 0.3, ff: 1.5, i_max: 0.3}}
    pitch: {tc_s: 0.5, rate_max_dps: 20.0, rate: {p: 0.5, i: 0.5, ff: 1.0, i_max: 0.3}}
    yaw: {mode: coordinated, beta_gain: 2.0, rate_max_dps: 30.0, rate: {p: 1.5, i: 0.5, ff: 1.0, i_max: 0.3}}
    airspeed: {p: 0.3, i: 0.05}
