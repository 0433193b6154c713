# @package _global_
# An MLP on the flat history (SB3's FlattenExtractor), the usual PPO baseline.
policy:
  name: mlp
  squash: tanh_mean          # tanh_mean | clip | sde; see fwexp/rl/policies.py
  activation: tanh           # between hidden layers
  net_arch:                  # hidden layers of the actor (pi) and value (vf) networks
    pi: [64, 64]
    vf: [64, 64]
  log_std_init: -0.5         # initial exploration std e^-0.5 = 0.61 of the [-1, 1] action range
  ortho_init: true           # SB3's orthogonal initialisation
  share_features_extractor: true  # the flatten extractor has no weights to share
  extractor: null            # no extractor of ours: SB3 flattens the observation
task:
  flatten: true              # the flat (history * N) vector
