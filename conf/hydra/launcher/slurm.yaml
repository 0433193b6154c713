# Hydra's submitit launcher on Slurm (pip install -e ".[slurm]"): each multirun job is one tune
# worker, all on one PostgreSQL study (docs/SWEEPS.md). E.g. eight workers, one seed each:
#   python -m fwexp tune -m target=ppo hydra/launcher=slurm 'tune.seed=range(0,8)' \
#     tune.storage=postgresql+psycopg2://USER:PASS@DBHOST/fwexp tune.study_name=ppo_x8 tune.study_trials=200
# Override any key here on the command line: hydra.launcher.partition=cpu hydra.launcher.timeout_min=600
defaults:
  - submitit_slurm           # the plugin's schema and defaults; the keys below override them
  - _self_

timeout_min: 720             # a worker's wall time; a killed worker's trial is retried by the others
cpus_per_task: 2             # PPO trains 4 envs in one process (algo.vec_env=dummy) plus the periodic evaluation
mem_gb: 4                    # one trial's training and evaluation fit well under this
nodes: 1
tasks_per_node: 1            # one worker process per job (n_jobs=1): Optuna's workers are processes
partition: null              # your cluster's CPU partition
array_parallelism: 64        # at most this many workers at once
setup: []                    # shell lines before each job, e.g. ["source ~/venvs/fwexp/bin/activate"]
