# Claim C5 of the seed paper on its literal setup: the CNN over the last m = 5 states (the
# reward-paper cells of paper_literal_c4) against an MLP on the flat history and on the current
# state alone, 3 seeds each.
#   python -m fwexp train grid=paper_literal_c5 hydra/launcher=joblib
#   python -m fwexp report 'runs=[multirun/grid/paper_literal_c4,multirun/grid/paper_literal_c5]'
command: train
params:
  policy: mlp,mlp_m1
  seed: 0,1,2
fixed:
  +experiment: paper
  train.timesteps: 600000
  train.final_eval.also: [heldout]
  train.final_eval.compare: []
  train.eval.every_steps: 100000
