# fwexp's default training, the residual (docs/PAPER.md, C2): a correction to the tuned PID with half of full
# scale on each channel, μ shrinking on airspeed, CAPS on the surfaces, 1.2 M samples, 3 seeds. Not the
# paper's system (that flies alone: policy.residual=null); C2 flies it beside the PID in five winds, so the page
# gives a verdict for what `python -m fwexp train` trains as well.
#   python -m fwexp train grid=paper_residual hydra/launcher=joblib
command: train
params:
  seed: 0,1,2
fixed:                               # today's defaults, pinned: a later default does not move the cells
  policy.residual: {'on': pid_tuned, scale: 0.5}
  reward: curriculum_airspeed
  policy.log_std_init: {default: -1.0, throttle: -0.5}
  algo.ppo._target_: fwexp.rl.lean_ppo.LeanPPO
  algo.vec_env: sharded
  algo.n_envs: 4
  algo.n_procs: 2
  algo.caps.temporal: 0.5
  algo.caps.spatial: 0.0
  algo.caps.channels: [aileron, elevator]
  train.timesteps: 1200000           # the default's budget, not the paper grids' 600 k
  train.final_eval.also: [heldout]
  train.final_eval.compare: []
  train.eval.every_steps: 100000
