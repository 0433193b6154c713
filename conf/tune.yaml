# python -m fwexp tune target=pid: Optuna (TPE) tunes the PID gains on the `tuning` scenario set.
#   python -m fwexp tune target=pid wind=moderate tune.trials=60
#   python -m fwexp tune tune.storage=outputs/tune/<date>/<time>/study.journal   # resume that study
# Writes best_pid.yaml (take it with: python -m fwexp evaluate controller.file=PATH/best_pid.yaml),
# tune.json and, by default, the study as an Optuna journal file (optuna-dashboard PATH/study.journal).
defaults:
  - tune_schema
  - aircraft: x8
  - task: attitude
  - wind: moderate              # the tuning flights' wind: tune where the controller must work
  - reward: paper               # the env needs one; the objective below does not use it
  - controller: pid             # the starting gains (trial 0) and every key the search does not touch
  - scenarios: tuning           # never the set of the final report (steps)
  - paths: default            # hydra run/sweep dirs (conf/paths/)
  - _self_

seed: 0
target: pid                     # what is tuned: pid (PPO hyperparameters come with training)
tune:
  trials: 40                    # trials run by this invocation (added to a resumed study)
  seed: 0                       # TPE sampler seed
  space: sweeps/pid.yaml        # search space, relative to the repository (or absolute)
  storage: null                 # null: a journal file study.journal in the run dir; a path: that journal file;
                                # a URL (sqlite:///t.db, postgresql://...): an Optuna RDB storage
  study_name: pid               # resumes the study of that name in `storage` if it exists
  episodes: null                # fly only the first N tuning scenarios; null: all
  workers: null                 # processes flying each trial's scenarios; null: the CPUs available
  eval_seed: 0                  # wind seeds of the tuning flights (as eval.seed)
  weights:                      # cost = sum_c w_c mean(RMSE_c / band_c) + w_cv mean(control var.) + w_fail (1 - success)
    roll: 1.0
    pitch: 1.0
    airspeed: 1.0
    control_variation: 0.05
    failure: 2.0
