# Eq. (9) with the paper's fixed μ and λ, shaped for PPO: an alive bonus and Bøhn et al.'s
# action-change penalty. The default of `train`: measured the best of the options here
# (docs/TRAINING_NOTES.md: 89 % on `steps` in moderate wind, control variation 2.6 /s).
#   python -m fwexp train reward=shaped reward.smoothness.mu=6
defaults:
  - paper                # mu, lam: the paper's values, held fixed
  - _self_

alive: 1.0               # per-step bonus for flying on: eq. (9) alone is <= 0, so crashing early would pay
smoothness:              # Bøhn et al.'s action-change penalty -min(sum_k |Δa_k| / mu, lam) (see paper.yaml)
  mu: 3.0                # sum over 3 channels / 3: the mean action change per step, as Bøhn's weight 1
  lam: 2.0               # above the largest possible sum/3 (2): never saturates, always a gradient
