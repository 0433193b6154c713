# @package _global_
# The paper's literal setup (Zhen, Hao & Sun 2020): eq. (9) alone with fixed μ and λ, the CNN over
# the last m = 5 states, 20 s episodes from 1000 m, the Table I ranges drawn independently
# (holdable or not: docs/ENVELOPE.md, most are not on the X8), and no early end but the ground:
# the paper lets the aircraft "fly randomly without crashing".
#   python -m fwexp train +experiment=paper
defaults:
  - override /reward: paper     # fixed μ = 50°, 25°, 40 m/s and λ = 0.5, 0.25, 0.25; no alive bonus, no smoothness
  - override /policy: cnn_mlp   # two Conv1d over the history, two dense layers
  - _self_

policy:
  residual: null                # the policy drives the surfaces directly
algo:
  caps:
    temporal: 0.0               # no smoothness term of fwexp's: the paper's PPO loss
task:
  episode_s: 20.0               # Table I's episode (train.yaml shortens it)
  termination: none             # only the ground or a non-finite state end a flight (with the penalty: never pays)
  initial:                      # Table I initial ranges
    roll_deg: [-30.0, 30.0]
    pitch_deg: [-20.0, 20.0]
    airspeed_mps: null          # the aircraft's range (X8: 15-25 m/s)
    p_dps: [-30.0, 30.0]
    q_dps: [-30.0, 30.0]
    r_dps: [-30.0, 30.0]
  setpoint:                     # Table I targets, one per episode
    roll_deg: [-30.0, 30.0]
    pitch_deg: [-30.0, 30.0]
    airspeed_mps: null          # the aircraft's range
    envelope: ignore            # the literal independent draws
    changes: [0, 0]
