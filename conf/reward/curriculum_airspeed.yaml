# The shaped reward with the paper's μ curriculum on airspeed alone: airspeed's μ shrinks from 40
# to 8 m/s over the first 70 % of the budget, roll and pitch keep the paper's fixed μ. It holds
# airspeed where the fixed μ lets it settle 1 m/s off (docs/TRAINING_NOTES.md, "μ on airspeed alone").
#   python -m fwexp train reward=curriculum_airspeed reward.schedule.end_mu.airspeed=10
defaults:
  - curriculum           # shaped (fixed μ, alive bonus, smoothness) with an exponential schedule
  - _self_

schedule:
  end_mu:
    roll: 50.0           # deg: the start value, held
    pitch: 25.0          # deg: the start value, held
    airspeed: 8.0        # m/s: from 40
