# stable-baselines3 PPO, vectorised (python -m fwexp train algo.n_envs=8 algo.ppo.learning_rate=1e-4).
name: ppo
n_envs: 4                # parallel training envs
vec_env: sharded         # sharded: n_procs workers fly whole rollouts (1.4x dummy's samples/s on 2 cores, learning alike over
                         #   3 seeds: docs/BENCHMARKS.md) | dummy (one process) | subproc (a process per env)
n_procs: 2               # sharded: worker processes the envs are shared over, one per core (the learner waits while they fly)
torch_threads: 1         # torch threads of the learner: 2 shared cores, more threads only contend
lr_end_frac: 1.0         # learning rate falls linearly to this fraction of ppo.learning_rate over the budget; 1: constant
caps:                    # CAPS (Mysore et al. 2021): PPO's loss also pays the change of the mean action (LeanPPO only;
                         #   algo.caps.temporal=0 with algo.ppo._target_=stable_baselines3.PPO)
  temporal: 0.5          #   weight of its mean |change| from one step to the next; 0: off. With curriculum_airspeed:
                         #   held-out strict success 81 % (PID 80), docs/TRAINING_NOTES.md
  spatial: 0.0           #   weight of its mean |change| when the observation is perturbed; 0: off
  sigma: 0.05            #   that perturbation's std, in the env's scaled observation units
  channels: [aileron, elevator]  # the action channels they act on, by name; null: all. Not the throttle: on it
                         #   CAPS doubled the airspeed error (the throttle must move fast to hold airspeed)
  weights: null          # {channel: factor} on both weights per CAPS channel, unnamed ones 1: 'algo.caps.weights={elevator: 2}'
  spatial_weights: null  # {channel: factor} on the spatial weight alone, in place of weights there (0: off on that
                         #   channel): 'algo.caps.spatial_weights={elevator: 0}'; null: weights
normalize:               # VecNormalize (stats saved with every checkpoint and beside model.zip)
  obs: false             # the env already clips and scales every feature
  reward: false          # eq. (9) is already in [-1, 0]
ppo:                     # keyword arguments of stable_baselines3.PPO (env, policy, seed come from the run)
  _target_: fwexp.rl.lean_ppo.LeanPPO  # SB3's PPO acting through numpy, its update bit for bit, CAPS; stable_baselines3.PPO: SB3's own path
  _convert_: all         # plain lists and dicts reach SB3 (it checks isinstance(..., list))
  learning_rate: 3.0e-4  # Adam step size
  n_steps: 2048          # steps per env per rollout; a rollout is n_steps * n_envs samples
  batch_size: 256        # minibatch size
  n_epochs: 5            # passes over each rollout (5 learnt as well as 10 in half the update time)
  gamma: 0.99            # discount: a horizon of ~100 steps = 1 s
  gae_lambda: 0.95       # GAE bias/variance trade-off
  clip_range: 0.2        # PPO clip ε, the paper's
  ent_coef: 0.0          # entropy bonus
  vf_coef: 0.5           # value loss weight
  max_grad_norm: 0.5     # gradient clipping
  target_kl: null        # stop an update's epochs early above this KL; null: never
