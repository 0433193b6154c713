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
fixed:                               # paper_c4's pins: its reward=shaped cells are this grid's third arm
  reward: shaped                     # fixed μ, alive bonus and smoothness: fwexp's recipe of the paper's reward
  policy.residual: null              # the paper's PPO drives the surfaces itself (no PID beneath it)
  policy.log_std_init: {default: -1.0, throttle: -0.5}  # today's exploration, pinned: a later default does not move the cells
  algo.ppo._target_: fwexp.rl.lean_ppo.LeanPPO  # the learner, pinned (SB3's PPO update bit for bit)
  algo.vec_env: sharded              # pinned: the envs' process layout (learning alike over 3 seeds, docs/BENCHMARKS.md)
  algo.n_envs: 4
  algo.n_procs: 2
  algo.caps.temporal: 0.0            # no CAPS: the paper's PPO loss
  train.timesteps: 600000            # the budget of every docs/PAPER.md grid
  train.final_eval.also: [heldout]
  train.final_eval.compare: []
  train.eval.every_steps: 100000
