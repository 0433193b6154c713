# @package _global_
# The smooth model-free recipe (model_free_smooth.yaml) with its surfaces low-pass filtered in place of CAPS'
# spatial term: roll steps as fast as the tuned PID's, about its control variation in moderate air and on
# changed aircraft, above it in calm air (docs/TRAINING_NOTES.md, "Filtered surfaces"; its figures in
# docs/RESULTS.md). Its airspeed terms (huber, λ, μ) are the smooth recipe's.
#   python -m fwexp train +experiment=model_free_filtered
defaults:
  - model_free_smooth        # everything of the smooth recipe (and of model_free under it), then:
  - _self_

algo:
  caps:
    spatial: 0.0             # no spatial term: it held the aileron at half deflection in a roll step (its
                             #   spatial_weights are then unread)
policy:
  lowpass_s:                 # s: first-order low-passes the policy is trained through and flies. The aileron's
    aileron: 0.05            #   takes out its gust jitter and leaves a roll step's rise to the policy: it reaches
    throttle: 0.1            #   0.8 where the spatial term held it at 0.5-0.6. The throttle's (model_free: 0.03)
                             #   cut its moderate-air variation by a third (0.76 to 0.53 /s, seed 0)
task:
  error_avg_s: 0.3           # s (model_free: 0.5): the throttle reads a quicker mean of the airspeed error, and
                             #   holds more airspeed setpoints to the end (strict success) for a busier throttle;
                             #   the integral's bound shrinks with it (±5 m/s × 0.3 s)
reward:
  lam:
    pitch: 0.4               # pitch's cap (model_free_smooth: 0.2), or the faster rolls cost pitch in their rise
                             #   (RMSE 2.7 against the PID's 2.0 in calm air)
