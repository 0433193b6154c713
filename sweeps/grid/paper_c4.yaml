# Claim C4 of the seed paper (docs/PAPER.md): does the shrinking μ curriculum help?
# reward=shaped (fixed μ) against reward=curriculum (the same reward, μ shrinks), 3 seeds each,
# at 600 k samples (the default budget of those runs), the default MLP, in moderate wind.
#   python -m fwexp train grid=paper_c4                       # cells one after another
#   python -m fwexp train grid=paper_c4 hydra/launcher=joblib # two at a time on 2 cores
#   python -m fwexp report runs=[multirun/grid/paper_c4]      # mean ± std over the seeds
command: train
params:                              # the grid is the product of these Hydra sweep values
  reward: shaped,curriculum
  seed: 0,1,2
fixed:                               # the same in every cell, left out of the cell's dir name
  policy.residual: null              # the paper's PPO drives the surfaces itself (no PID beneath it)
  algo.caps.temporal: 0.0            # the recipe of docs/PAPER.md's runs, before CAPS became the default
  train.timesteps: 600000            # the budget of docs/PAPER.md's runs (the default was 600 k then)
  train.final_eval.compare: []       # the PID is flown once, not in every cell (docs/PAPER.md C2)
  train.eval.every_steps: 100000     # learning curves: 6 points on the tuning set
