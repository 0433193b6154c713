# The issue's example grid: seeds x training wind x reward schedule (18 cells, ~2 h on 2 cores).
#   python -m fwexp train grid=winds hydra/launcher=joblib
#   python -m fwexp report runs=[multirun/grid/winds]
command: train
params:
  wind: calm,moderate,severe
  reward: paper,curriculum
  seed: 0,1,2
fixed:
  policy.residual: null    # the paper's PPO drives the surfaces itself (no PID beneath it)
