# Skywalker X8 flying wing (Gryte et al. 2018, as in PyFly); model written for fwexp.
name: x8
model: x8                   # JSBSim model name (aircraft/<model>/<model>.xml)
root: fwexp                 # fwexp: our bundled models; jsbsim: the models shipped with the jsbsim package
airspeed_mps: [15.0, 25.0]  # trim range, and the default setpoint / initial airspeed range
start_engines: false        # X8 motor is a thrust law, nothing to start
channels:                   # normalised action [-1, 1] maps linearly onto [min, max] of each property
  - {name: aileron, property: fcs/aileron-cmd-norm, min: -1.0, max: 1.0}    # +: right wing down
  - {name: elevator, property: fcs/elevator-cmd-norm, min: -1.0, max: 1.0}  # +: trailing edge down, nose down
  - {name: throttle, property: fcs/throttle-cmd-norm, min: 0.0, max: 1.0}
