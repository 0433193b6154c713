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
perturb:                    # model perturbation for robustness tests (docs/ROBUSTNESS.md); the defaults fly the model itself
  mass: 1.0                 # total mass factor, added or removed at the CG
  inertia: 1.0              # factor of the inertia tensor about the CG (all axes, Ixz too)
  aileron: 1.0              # factor of the roll/yaw moment per unit aileron
  elevator: 1.0             # factor of the pitch moment per unit elevator
  thrust: 1.0               # factor of the thrust at every throttle and airspeed
  cg_aft_m: 0.0             # CG moved aft (negative: forward), m
  random_pct: 0.0           # each reset draws every factor within ±random_pct % (seeded by the reset seed)
  random_cg_m: 0.0          # each reset draws the CG shift within ±random_cg_m of cg_aft_m, m
