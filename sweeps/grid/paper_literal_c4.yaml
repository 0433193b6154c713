# Claim C4 of the seed paper on its literal setup (+experiment=paper: eq. (9) alone, μ shrinking and λ
# adapting by the paper's rules, Table I's targets, 20 s episodes, the CNN, no early end but the ground):
# the paper's shrinking μ against the ablation that holds μ at its start (λ adapts in both), 3 seeds.
# Everything else, the budget included, is the experiment's (conf/experiment/paper.yaml): the grid pins
# only what it sweeps and what the final evaluation flies.
#   python -m fwexp train grid=paper_literal_c4 hydra/launcher=joblib
#   python -m fwexp report runs=[multirun/grid/paper_literal_c4]
command: train
params:
  reward.schedule.name: exponential,constant  # the paper's μ curriculum | μ fixed at (50°, 25°, 40 m/s)
  seed: 0,1,2
fixed:
  +experiment: paper
  train.final_eval.also: [heldout]   # judged on flights never trained on, beside steps
  train.final_eval.compare: []       # the PID is flown once (docs/RESULTS.md), not in every cell
