# Claim C5 of the seed paper on its literal setup: the CNN over the last m = 5 states (the
# reward.schedule.name=exponential cells of paper_literal_c4, the experiment as composed) against an
# MLP on the flat history and on the current state alone, 3 seeds each (the experiment's
# tanh squash and exploration apply to every arm: they differ in the network alone). Everything else is the
# experiment's (conf/experiment/paper.yaml), the budget included.
#   python -m fwexp train grid=paper_literal_c5 hydra/launcher=joblib
#   python -m fwexp report 'runs=[multirun/grid/paper_literal_c4,multirun/grid/paper_literal_c5]'
command: train
params:
  policy: mlp,mlp_m1
  seed: 0,1,2
fixed:
  +experiment: paper
  train.final_eval.also: [heldout]
  train.final_eval.compare: []
