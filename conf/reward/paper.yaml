# Eq. (9) of Zhen et al. 2020 with the paper's starting values: R = -sum clip(|e|/mu, 0, lambda).
mu:                # error scale: roll and pitch in deg, airspeed in m/s
  roll: 50.0
  pitch: 25.0
  airspeed: 40.0
lam:               # cap per channel; the caps sum to 1, so R is in [-1, 0]
  roll: 0.5
  pitch: 0.25
  airspeed: 0.25
smoothness:        # Bøhn et al.'s action-change penalty -min(sum_k |a_k,t - a_k,t-1| / mu, lam) (fwexp/rewards.py)
  mu: 1.0          # summed change of the normalised actions in one 10 ms step at which it saturates
                   #   (about the exploration noise of a fresh policy: a smaller mu saturates and gives no gradient)
  lam: 0.0         # its cap; 0: off, the paper's reward
  charge: flown    # the change charged: flown, of the action applied (clipped to [-1, 1]); sample, of the
                   #   learner's sample before its clip, so that a mean beyond a bound does not hide the noise (LeanPPO)
  weights: null    # {action channel: factor >= 0} of its change in the sum, unnamed ones 1:
                   #   'reward.smoothness.weights={elevator: 0.5}'; null: every channel's change counts once
band: 0.0          # charge for an error beyond the channel's success band (5 deg, 5 deg, 2 m/s): -band *
                   #   min(|e| / band_c - 1, 1) per channel, in its part; 0: off, eq. (9) as published
mean_s: null       # {channel: s}: that channel's term reads its error's exponential mean over that time, not
                   #   the error: 'reward.mean_s={airspeed: 0.5}'; null: every term reads its error, eq. (9)
huber: null        # {channel: h, in its unit}: that channel's term charges e^2 / 2h within h of zero, |e| - h/2
                   #   beyond: 'reward.huber={airspeed: 1.0}'; null: |e| everywhere, eq. (9)
alive: 0.0         # added to every step that does not end the episode; 0: the paper's reward
