# python -m fwexp train: PPO learns a correction to the tuned PID (policy.residual; the policy flying alone: policy.residual=null),
# μ shrinking on airspeed (reward=curriculum_airspeed; fixed μ: reward=shaped; the paper's μ curriculum on every channel: reward=curriculum).
#   python -m fwexp train                                   # defaults below
#   python -m fwexp train reward=curriculum wind=gusty
#   python -m fwexp train policy=mlp algo.n_envs=8 train.timesteps=3000000
#   python -m fwexp train resume=outputs/train/<date>/<time>   # continue an interrupted run
# Writes tb/, checkpoints/, model.zip, policy.yaml and the final evaluation into the run dir.
defaults:
  - train_schema
  - aircraft: x8
  - task: train              # the training distribution (conf/task/train.yaml: the paper's task, wider starts)
  - wind: moderate             # the training wind; the final evaluation flies in it too
  - reward: curriculum_airspeed  # shaped (alive bonus + smoothness), μ shrinking on airspeed alone: measured best with
                               #   algo.caps (docs/TRAINING_NOTES.md); shaped: fixed μ; curriculum: μ shrinks on all; paper: eq. (9) alone
  - policy: mlp                # measured better and 1.5x faster than cnn_mlp here (docs/TRAINING_NOTES.md); after task: it sets task.flatten
  - algo: ppo
  - paths: default             # hydra run/sweep dirs (conf/paths/)
  - _self_

seed: 0                        # PPO, env and wind seeds derive from it: same seed, same learning curve
policy:
  residual:                    # the policy corrects the tuned PID with half of full scale on each channel, chosen on
    'on': pid_tuned            #   `select` (docs/TRAINING_NOTES.md, "A policy that corrects the tuned PID");
    scale: 0.5                 #   policy.residual=null: the policy flies alone, as the paper's does
resume: null                   # a train run dir: continue from its newest checkpoint with its own config
train:
  timesteps: 1200000           # budget, rounded up to whole rollouts; twice 600 k lifts held-out strict success from 39 to 68 %
                               #   (3 seeds, docs/RESULTS.md); timing in docs/BENCHMARKS.md
  progress: true               # tqdm bars (training, final evaluation) on stderr
  task_curriculum:             # Bøhn et al.'s: the task's initial and setpoint ranges widen from their midpoints
    start: 1.0                 #   first level, the fraction of each range's width drawn; 1: the full ranges, no curriculum
    step: 0.1                  #   level gained at each periodic evaluation (train.eval) that passes
    success: 0.8               #   the all-channel success it must reach
  eval:                        # periodic evaluation, logged as eval/* in TensorBoard; picks the best checkpoint
    every_steps: 50000         # period in timesteps (at the next rollout boundary); 0: none. 24 points in 1.2 M, each
                               #   ~2.4 s: about 6 % of the training (docs/TRAINING.md)
    scenarios: tuning          # conf/scenarios option; never `steps`, the set results are reported on
    episodes: 6                # its first N flights (flown in this process); null: all
    seed: 0                    # wind seed of flight i from (seed, i): every evaluation flies the same air
  checkpoint:
    every_steps: 200000        # period in timesteps (at the next rollout boundary); 0: only best and final
    keep_last: 3               # newest checkpoints kept; the best by eval success (then attitude RMSE) is kept as well
  final_eval:                  # after training, through the evaluate harness, in the training wind
    scenarios: steps           # conf/scenarios option (metrics.json etc. in the run dir)
    also: [heldout]            # further sets flown the same way, each in <run dir>/<set>/: heldout, flights never
                               #   trained, tuned or selected on (conf/scenarios/heldout.yaml)
    episodes: null             # first N flights; null: all
    compare: [pid_tuned]       # conf/controller options flown beside the policy (outputs in compare/<name>/)
    workers: 2                 # processes flying it (forkserver workers: safe once torch is loaded)
    plots: 4                   # tracking figures for the first N flights
    replays: 2                 # replays of the first N flights in replays/ (Tacview .acmi, browser .html), as evaluate's eval.replays
    seed: 0                    # eval seed, as evaluate's eval.seed
hydra:
  job:
    name: train                  # names its run dirs (outputs/train/..., conf/paths/default.yaml) and its --help
