# @package _global_
# The model-free recipe (model_free.yaml) made smoother than the tuned PID: below its control variation
# in calm and moderate air and on changed aircraft, at some cost in roll RMSE and strict success
# (docs/TRAINING_NOTES.md, "Below the PID's control variation"; its figures against the PID in docs/RESULTS.md).
#   python -m fwexp train +experiment=model_free_smooth
defaults:
  - model_free               # everything of the model-free recipe, then:
  - _self_

algo:
  caps:
    spatial: 0.25            # CAPS' spatial term: the aileron answers gusts less sharply (0.80 against the PID's
    spatial_weights:         #   0.90 /s in moderate air at seed 0), on the aileron alone: on the elevator it cost
      elevator: 0.0          #   pitch (model_free.yaml's 6x elevator factor would multiply it)
reward:
  huber:
    airspeed: 1.0            # m/s: airspeed's term quadratic within 1 m/s of the setpoint; eq. (9)'s |e| pays the
                             #   throttle to jump at any offset, and it cycled about the setpoint in calm air
  lam:                       # airspeed's share of the reward 0.4 (from 0.25), its μ to 5 m/s (from 8): a slope
    roll: 0.4                #   1.6x steeper, its cap still at the 2 m/s band (+ huber's 0.5); the caps sum to 1
    pitch: 0.2
    airspeed: 0.4
  schedule:
    end_mu:
      roll: 10.0             # deg (model_free: 15): the spatial term slows the roll steps; this takes some back
      airspeed: 5.0          # m/s
