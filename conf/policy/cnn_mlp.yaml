# @package _global_
# The paper's CnnMlpPolicy: two Conv1d over the time axis of the (history, N) observation, two fully
# connected layers (fwexp.rl.policies.CnnMlpExtractor), then SB3's actor and value heads.
policy:
  name: cnn_mlp
  squash: tanh_mean          # tanh_mean (tanh on the Gaussian's mean) | clip (SB3 default) | sde (gSDE + tanh); see policies.py
  activation: tanh           # in the heads (net_arch)
  net_arch:                  # hidden layers of the heads after the extractor; empty: linear heads
    pi: []
    vf: []
  log_std_init: -0.5         # initial exploration std e^-0.5 = 0.61 of the [-1, 1] action range
  ortho_init: true           # SB3's orthogonal initialisation
  share_features_extractor: false  # actor and critic each have their own extractor
  extractor:                 # CnnMlpExtractor sizes
    conv_channels: [32, 32]  # output channels of the two convolutions
    kernel_sizes: [3, 3]     # time steps each kernel spans (history 5 -> 3 -> 1 rows)
    linear: [64, 64]         # the two fully connected layers; the last is the feature size
    activation: relu         # after every extractor layer
task:
  flatten: false             # the extractor convolves the (history, N) matrix
