# Cessna 172P from JSBSim's own aircraft collection: a conventional airframe with a rudder.
name: c172p
model: c172p
root: jsbsim
airspeed_mps: [30.0, 50.0]
start_engines: true         # the piston engine must be running before trim
channels:
  - {name: aileron, property: fcs/aileron-cmd-norm, min: -1.0, max: 1.0}
  - {name: elevator, property: fcs/elevator-cmd-norm, min: -1.0, max: 1.0}
  - {name: throttle, property: fcs/throttle-cmd-norm, min: 0.0, max: 1.0}
  - {name: rudder, property: fcs/rudder-cmd-norm, min: -1.0, max: 1.0}
