# The design card's example (docs/PAPER.md, "Gusts"): the μ curriculum trained in gusty air, 3 seeds,
# on paper_c4's pins; make paper flies each cell in four winds beside the moderate-trained policy.
#   python -m fwexp train grid=paper_gusty hydra/launcher=joblib
command: train
params:
  seed: 0,1,2
fixed:
  reward: curriculum                 # μ shrinking on every channel (paper_c4's curriculum arm)
  wind: gusty                        # 1-cosine gusts over moderate turbulence (docs/WIND.md)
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
