# Claim C4 of the seed paper on its literal setup (+experiment=paper: eq. (9) alone, Table I draws,
# 20 s episodes, the CNN, no early end but the ground): fixed μ against the shrinking μ, 3 seeds.
#   python -m fwexp train grid=paper_literal_c4 hydra/launcher=joblib
#   python -m fwexp report runs=[multirun/grid/paper_literal_c4]
command: train
params:
  reward: paper,paper_curriculum
  seed: 0,1,2
fixed:
  +experiment: paper
  train.timesteps: 600000            # the budget of docs/PAPER.md's other grids
  train.final_eval.also: [heldout]   # judged on flights never trained on, beside steps
  train.final_eval.compare: []       # the PID is flown once (docs/RESULTS.md), not in every cell
  train.eval.every_steps: 100000     # learning curves: 6 points on the tuning set
