# Claim C5 of the seed paper (docs/PAPER.md): does the CNN over the last m states help?
# policy=cnn_mlp over m = 5 rows against policy=mlp_m1 (the current state only); the third
# arm, policy=mlp on the flat m = 5 history, is the reward=shaped cell of paper_c4 (the same
# config: the report reads both grids). Same budget, seeds and reward (shaped).
#   python -m fwexp train grid=paper_c5
#   python -m fwexp report 'runs=[multirun/grid/paper_c4,multirun/grid/paper_c5]'
command: train
params:
  policy: cnn_mlp,mlp_m1
  seed: 0,1,2
fixed:
  policy.residual: null              # the paper's PPO drives the surfaces itself (no PID beneath it)
  reward: shaped                     # the recipe of docs/PAPER.md's runs (fixed μ), before curriculum_airspeed
  algo.caps.temporal: 0.0            # the recipe of docs/PAPER.md's runs, before CAPS became the default
  train.timesteps: 600000            # the budget of docs/PAPER.md's runs, as paper_c4's
  train.final_eval.compare: []
  train.eval.every_steps: 100000
