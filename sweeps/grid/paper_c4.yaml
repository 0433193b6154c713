# Claim C4 of the seed paper (docs/PAPER.md): does the shrinking μ curriculum help?
# reward=shaped (fixed μ) against reward=curriculum (the same reward, μ shrinks), 3 seeds each,
# at 600 k samples, the MLP on the flat history, in moderate wind.
#   python -m fwexp train grid=paper_c4                       # cells one after another
#   python -m fwexp train grid=paper_c4 hydra/launcher=joblib # two at a time on 2 cores
#   python -m fwexp report runs=[multirun/grid/paper_c4]      # mean ± std over the seeds
command: train
params:                              # the grid is the product of these Hydra sweep values
  reward: shaped,curriculum
  seed: 0,1,2
fixed:                               # the same in every cell, left out of the cell's dir name; every
                                     #   setting that defaults may move is pinned here (make paper reproduces it)
  policy.residual: null              # the paper's PPO drives the surfaces itself (no PID beneath it)
  policy.log_std_init: {default: -1.0, throttle: -0.5}  # today's exploration, pinned: a later default does not move the cells
  algo.ppo._target_: fwexp.rl.lean_ppo.LeanPPO  # the learner, pinned (SB3's PPO update bit for bit)
  algo.vec_env: sharded              # pinned: the envs' process layout (learning alike over 3 seeds, docs/BENCHMARKS.md)
  algo.n_envs: 4
  algo.n_procs: 2
  algo.caps.temporal: 0.0            # no CAPS: the paper's PPO loss
  train.timesteps: 600000            # the budget of every docs/PAPER.md grid
  train.final_eval.also: [heldout]   # judged on flights never trained on, beside steps
  train.final_eval.compare: []       # the PID is flown once, not in every cell (docs/PAPER.md C2)
  train.eval.every_steps: 100000     # learning curves: 6 points on the tuning set
