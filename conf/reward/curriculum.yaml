# Eq. (9) with the paper's curriculum: μ starts at the paper's values (conf/reward/paper.yaml) and
# shrinks during training, raising the precision the reward asks for; λ may adapt (fwexp/rl/curriculum.py).
#   python -m fwexp train reward.schedule.name=linear reward.schedule.end_mu.roll=5
defaults:
  - paper                # mu, lam (start values) and smoothness
  - _self_

alive: 1.0               # per-step bonus for flying on: eq. (9) alone is <= 0, so crashing early would pay
smoothness:              # Bøhn et al.'s action-change penalty -min(sum_k |Δa_k| / mu, lam) (see paper.yaml)
  mu: 3.0                # sum over 3 channels / 3: the mean action change per step, as Bøhn's weight 1
  lam: 2.0               # above the largest possible sum/3 (2): never saturates, always a gradient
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
