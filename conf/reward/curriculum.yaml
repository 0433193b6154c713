# Eq. (9) with the paper's curriculum: μ starts at the paper's values (conf/reward/paper.yaml) and
# shrinks during training, raising the precision the reward asks for; λ may adapt (fwexp/rl/curriculum.py).
#   python -m fwexp train reward.schedule.name=linear reward.schedule.end_mu.roll=5
defaults:
  - shaped               # mu, lam (start values), alive bonus and smoothness
  - _self_

schedule:
  name: exponential      # constant | linear | exponential (in timesteps) | gated (by the periodic evaluation)
  end_mu:                # linear/exponential: μ at the end of the span; gated: the floor
    roll: 10.0           # deg
    pitch: 5.0           # deg
    airspeed: 8.0        # m/s
  span: [0.0, 0.7]       # linear/exponential: fractions of train.timesteps over which μ moves
  gate:                  # gated: each evaluation, a channel whose RMSE < fraction * μ gets μ *= factor
    fraction: 0.5
    factor: 0.8
  lam_adapt:             # the paper's λ rule: each evaluation, the channel worst tracked relative to its
    step: 0.0            #   success band takes `step` of λ from the others (Σλ fixed); 0: off
    min: 0.1             #   no λ goes below this
    above: 0.0           #   only when that channel's RMSE exceeds this many success bands; 0: every evaluation
