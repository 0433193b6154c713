# python -m fwexp tune target=pid|ppo: Optuna (TPE) tunes the PID gains or the PPO hyperparameters.
#   python -m fwexp tune target=pid wind=moderate tune.trials=60
#   python -m fwexp tune target=ppo tune.trials=16                  # each trial a short train run, pruned
#   python -m fwexp tune target=ppo tune.trials=4 tune.trial_budget.timesteps=20000   # shorter trials than sweeps/ppo.yaml's
#   python -m fwexp tune tune.storage=outputs/tune/<date>/<time>/study.journal   # resume that study
#   python -m fwexp tune target=ppo tune.processes=2                # two worker processes on one study
#   python -m fwexp tune target=ppo tune.storage=postgresql+psycopg2://u:p@host/db tune.study_trials=200   # on each machine
# Writes best_pid.yaml (python -m fwexp evaluate controller.file=PATH/best_pid.yaml) or best_ppo.yaml
# (python -m fwexp train overrides_file=PATH/best_ppo.yaml), tune.json, trials.csv, trials.md and,
# by default, the study as an Optuna journal file (optuna-dashboard PATH/study.journal).
# Storages: the journal serves the processes of ONE machine and has no heartbeat (a killed worker's
# trial stays RUNNING); PostgreSQL serves many machines, with heartbeats: a killed worker's trial is
# failed after tune.grace_s and run again by another worker. docs/SWEEPS.md says more.
defaults:
  - tune_schema
  - aircraft: x8
  - task: attitude
  - wind: moderate              # the tuning flights' wind (ppo: the trials' training wind too)
  - reward: paper               # pid: the env needs one, the objective does not use it (ppo trials train with train.yaml's)
  - controller: pid             # pid: the starting gains (trial 0) and every key the search does not touch
  - scenarios: tuning           # pid: the flights of each trial; never the set of the final report (steps)
  - paths: default            # hydra run/sweep dirs (conf/paths/)
  - _self_

hydra:
  job:
    name: tune                        # names its run dirs (outputs/tune/..., conf/paths/default.yaml) and its --help
  sweep:
    subdir: worker_${hydra:job.num}   # `tune -m` starts workers (docs/SWEEPS.md): never name dirs after tune.storage, which may hold a password

seed: 0
target: pid                     # what is tuned: pid (gains, sweeps/pid.yaml) | ppo (hyperparameters, sweeps/ppo.yaml)
tune:
  trials: 40                    # trials this invocation adds to the study (all its processes together)
  study_trials: null            # or: stop once the study holds this many COMPLETE+PRUNED trials (set it on every machine)
  seed: 0                       # TPE sampler seed (a local worker i uses seed + i; give each machine its own)
  space: sweeps/${target}.yaml  # search space (and, for ppo, the trial budget), relative to the repository or absolute
  storage: null                 # null: a journal file study.journal in the run dir; a path: that journal file;
                                # a URL: an Optuna RDB storage, postgresql+psycopg2://user:pass@host/db for many
                                # machines (never sqlite:/// with several processes: it locks the whole file)
  study_name: ${target}         # resumes the study of that name in `storage` if it exists
  processes: 1                  # worker processes on this machine, each running whole trials (n_jobs=1 each)
  pruner: median                # ppo: none | median (below the median at equal timesteps, after 3 trials) | halving
  pruner_warmup_steps: 0        # median: never prune before this many timesteps (e.g. 50000: not on the first evaluation)
  heartbeat_s: 60               # RDB only (the journal has none): a running trial's heartbeat period; null: off
  grace_s: 180                  # RDB: a trial without a heartbeat for this long is failed and queued again
  retries: 3                    # RDB: times one killed trial is queued again; null: no limit
  trials_dir: null              # ppo: where trial run dirs <number>/ go; null: <run dir>/trials
  trial_budget:                 # ppo: each trial's budget; null: the sweep file's `budget` (sweeps/ppo.yaml: 100000, 25000, 6)
    timesteps: null             #   train.timesteps of a trial, rounded up to whole rollouts (trials.md shows what it trained)
    eval_every_steps: null      #   its periodic evaluation's period, each reported to the pruner (longer than the trial: no pruning)
    eval_episodes: null         #   flights of each evaluation (train.eval.episodes)
  episodes: null                # pid: fly only the first N tuning scenarios; null: all
  workers: null                 # pid: processes flying each trial's scenarios; null: the CPUs available
  eval_seed: 0                  # pid: wind seeds of the tuning flights (as eval.seed)
  weights:                      # pid: cost = sum_c w_c mean(RMSE_c / band_c) + w_cv mean(control var.) + w_fail (1 - success)
    roll: 1.0
    pitch: 1.0
    airspeed: 1.0
    control_variation: 0.05
    failure: 2.0
