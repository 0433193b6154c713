# The training task of `python -m fwexp train`: the paper's (attitude.yaml, composed) with the training
# distribution, like Bøhn et al.'s (their steps set): the env draws these, resampled into the aircraft's
# envelope (setpoint.envelope).
defaults:
  - attitude
  - _self_

episode_s: 15.0
initial:
  roll_deg: [-60.0, 60.0]
  pitch_deg: [-25.0, 25.0]
setpoint:
  roll_deg: [-15.0, 15.0]
  pitch_deg: [-10.0, 10.0]
