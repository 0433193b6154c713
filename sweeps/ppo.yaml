# Optuna search space of `python -m fwexp tune target=ppo`, and each trial's budget.
# Each key of `params` is a dotted key of the train config (conf/train.yaml, conf/algo/ppo.yaml,
# conf/policy/mlp.yaml); each value a distribution in well-conditioned form (fwexp/tuning/space.py):
# log scales for rates, the exponent of powers of two, 1 - x on a log scale for discounts near 1,
# named sizes for networks. The ranges hold the defaults, which are enqueued as trial 0.
budget:                          # every trial: a short train run (the winner is then trained in full)
  timesteps: 100000              # train.timesteps of a trial (rounded up to whole rollouts)
  eval_every_steps: 25000        # train.eval.every_steps: each evaluation reports to the pruner
  eval_episodes: 6               # train.eval.episodes: first N flights of train.eval.scenarios (tuning)
objective:                       # cost = (1 - success_all) + settle_weight_per_s * min(settle_s, settle_cap_s)
  settle_weight_per_s: 0.005     # a tie-breaker: at most 0.075, less than one flight's success out of <= 13
  settle_cap_s: 15.0             # the flight length: the settle time of a set with no success
trial_overrides:                 # train overrides of every trial, never in best_ppo.yaml
  - train.checkpoint.every_steps=0   # only the best and the final checkpoint
  - train.checkpoint.keep_last=1
params:
  algo.ppo.learning_rate: {low: 3.0e-5, high: 3.0e-3, log: true}
  algo.ppo.n_steps: {pow2: [8, 12]}        # 256 .. 4096 steps per env per rollout
  algo.ppo.batch_size: {pow2: [6, 10]}     # 64 .. 1024; larger than the rollout: pruned untrained
  algo.ppo.gamma: {one_minus: {low: 0.002, high: 0.05}}   # horizons of 20 .. 500 steps (0.2 .. 5 s)
  algo.ppo.gae_lambda: {one_minus: {low: 0.01, high: 0.2}}
  algo.ppo.n_epochs: {int: [3, 10]}
  algo.ppo.clip_range: {choices: [0.1, 0.2, 0.3]}
  algo.ppo.ent_coef: {choices: [0.0, 0.001, 0.01]}      # 0 is the default: no log range can hold it
  policy.net_arch:
    named:
      small: {pi: [64, 64], vf: [64, 64]}      # the default (conf/policy/mlp.yaml)
      medium: {pi: [128, 128], vf: [128, 128]}
      large: {pi: [256, 256], vf: [256, 256]}
