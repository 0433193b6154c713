# @package _global_
# An MLP on the flat history (SB3's FlattenExtractor), the usual PPO baseline.
policy:
  name: mlp
  squash: clip               # clip (SB3's Gaussian, actions clipped) | tanh_mean | sde; see fwexp/nets/policies.py
  activation: tanh           # between hidden layers
  net_arch:                  # hidden layers of the actor (pi) and value (vf) networks
    pi: [64, 64]
    vf: [64, 64]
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
  share_features_extractor: true  # the flatten extractor has no weights to share
  extractor: null            # no extractor of ours: SB3 flattens the observation
task:
  flatten: true              # the flat (history * N) vector
