# python -m fwexp bench: env speed against a bare JSBSim run() loop, same aircraft and rate.
#   python -m fwexp bench                        # bench.target=env, the env measurement
#   python -m fwexp bench train                  # same as bench.target=train: PPO training samples/s
#   python -m fwexp bench train algo.n_envs=8 bench.train_steps=32768
#   python -m fwexp bench eval bench.eval.policy=outputs/train/<date>/<time>/policy.yaml   # a policy's flights against the PID's
defaults:
  - bench_schema
  - aircraft: x8
  - task: attitude
  - wind: calm
  - reward: paper
  - algo: ppo                 # the PPO trained by bench.target=train (n_envs, vec_env, torch threads, ppo.*)
  - paths: default            # hydra run/sweep dirs (conf/paths/)
  - _self_

seed: 0
bench:
  target: env               # env: env and raw JSBSim steps/s | train: end-to-end PPO samples/s per policy
  steps: 20000              # env steps per measurement (target env; target train: the bare-env side of each run)
  repeats: 3                # measurements alternated this many times (raw/env, or the policies); medians reported
  env_counts: [1, 4, 16]    # envs stepped round-robin in one process (target env)
  wind: [calm, moderate]    # wind options measured (target env)
  train_steps: 16384        # PPO samples per training run (target train), rounded up to whole rollouts: 2 by default
  policies: [mlp, cnn_mlp]  # conf/policy options trained (target train); ratios are to the first
  train_wind: moderate      # conf/wind option the training envs fly in (target train), as train's default
  eval:                     # target eval: the final evaluation's flights, flown by the PID and the policy in alternation
    policy: null            # a policy.yaml written by train; required
    scenarios: steps        # conf/scenarios option, as train.final_eval
    episodes: null          # its first N flights; null: all
    workers: 2              # processes, as train.final_eval.workers
    wind: moderate          # conf/wind option, as train's default
    seed: 0                 # eval seed, as train.final_eval.seed
hydra:
  job:
    name: bench                  # names its run dirs (outputs/bench/..., conf/paths/default.yaml) and its --help
