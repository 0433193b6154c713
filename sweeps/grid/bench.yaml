# Grid throughput (docs/BENCHMARKS.md, "Grid throughput"): four short trainings, run one after
# another and then on the joblib launcher, timed by the shell.
#   time python -m fwexp train grid=bench hydra.sweep.dir=multirun/bench/grid_seq
#   time python -m fwexp train grid=bench hydra.sweep.dir=multirun/bench/grid_par hydra/launcher=joblib
command: train
params:
  seed: 0,1,2,3
fixed:
  train.timesteps: 40000
  train.eval.every_steps: 0
  train.checkpoint.every_steps: 0
  train.final_eval.episodes: 10
  train.final_eval.compare: []
  train.final_eval.workers: 1
  train.final_eval.plots: 0
  train.progress: false
