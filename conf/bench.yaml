# python -m fwexp bench: env speed against a bare JSBSim run() loop, same aircraft and rate.
defaults:
  - bench_schema
  - aircraft: x8
  - task: attitude
  - wind: calm
  - reward: paper
  - paths: default            # hydra run/sweep dirs (conf/paths/)
  - _self_

seed: 0
bench:
  steps: 20000              # env steps per measurement
  repeats: 3                # raw and env measured in alternation this many times; medians reported
  env_counts: [1, 4, 16]    # envs stepped round-robin in one process
  wind: [calm, moderate]    # wind options measured
