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
# JSBSim's own model: mass, inertia, CG, control power and thrust are refused here (no ballast
# points or scale properties in it); every key must stay at its default.
perturb:                    # model perturbation for robustness tests (docs/ROBUSTNESS.md); the defaults fly the model itself
  mass: 1.0                 # total mass factor, added or removed at the CG
  inertia: 1.0              # factor of the inertia tensor about the CG (all axes, Ixz too)
  aileron: 1.0              # factor of the roll/yaw moment per unit aileron
  elevator: 1.0             # factor of the pitch moment per unit elevator
  thrust: 1.0               # factor of the thrust at every throttle and airspeed
  cg_aft_m: 0.0             # CG moved aft (negative: forward), m
  random_pct: 0.0           # each reset draws every factor within ±random_pct % (seeded by the reset seed)
  random_cg_m: 0.0          # each reset draws the CG shift within ±random_cg_m of cg_aft_m, m
