# @package _global_
# The paper's CnnMlpPolicy: two Conv1d over the time axis of the (history, N) observation, two fully
# connected layers (fwexp.nets.policies.CnnMlpExtractor), then SB3's actor and value heads.
policy:
  name: cnn_mlp
  squash: clip               # clip (SB3's Gaussian, actions clipped) | tanh_mean | sde; see fwexp/nets/policies.py
  activation: tanh           # in the heads (net_arch)
  net_arch:                  # hidden layers of the heads after the extractor; empty: linear heads
    pi: []
    vf: []
  log_std_init:              # initial log std of the Gaussian, by channel name (a number: one for all; a list: per channel)
    default: -1.0            #   the surfaces: std e^-1 = 0.37 (docs/TRAINING_NOTES.md)
    throttle: -0.5           #   a wider throttle reaches idle and full power: held-out airspeed success (docs/PAPER.md)
  ortho_init: true           # SB3's orthogonal initialisation
  lowpass_s: null            # {channel: s}: a first-order low-pass on the policy's actions, trained through and flown
                             #   by its controller, not the PID's (fwexp/envs/lowpass.py): 'policy.lowpass_s={throttle: 0.1}'
  rate_per_s: null           # {channel: 1/s}: the policy's action commands the channel's rate (full scale at |u| = 1), so 0
                             #   holds any setting (fwexp/envs/lowpass.py): 'policy.rate_per_s={throttle: 4}'
  slew_per_s: null           # {channel: 1/s}: the most the channel moves per second, after its low-pass (a servo's rate
                             #   limit; fwexp/envs/lowpass.py): 'policy.slew_per_s={throttle: 1.0}'
  residual: null             # {on: <conf/controller option>, scale: <authority>}: the policy's action corrects that
                             #   controller's (fwexp/controllers/residual.py): 'policy.residual={on: pid_tuned, scale: 0.3}'
  share_features_extractor: false  # actor and critic each have their own extractor
  extractor:                 # CnnMlpExtractor sizes
    conv_channels: [32, 32]  # output channels of the two convolutions
    kernel_sizes: [3, 3]     # time steps each kernel spans (history 5 -> 3 -> 1 rows)
    linear: [64, 64]         # the two fully connected layers; the last is the feature size
    activation: relu         # after every extractor layer
task:
  flatten: false             # the extractor convolves the (history, N) matrix
