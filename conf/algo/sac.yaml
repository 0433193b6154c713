# stable-baselines3 SAC, off-policy (python -m fwexp train algo=sac algo.sac.gradient_steps=2); docs/TRAINING.md says
# what it supports: policy=mlp only, its replay buffer saved with every checkpoint (an exact resume), no export.
name: sac
n_envs: 4                # parallel training envs: one env step of all of them is 4 samples into the buffer
vec_env: dummy           # dummy (one process) | subproc; one process, as PPO: the envs are cheap beside the updates
n_procs: 2               # vec_env=sharded: its processes (SAC steps them one env step at a time: no gain)
torch_threads: 1         # torch threads of the learner: 2 shared cores, more threads only contend
lr_end_frac: 1.0         # learning rate falls linearly to this fraction of sac.learning_rate over the budget; 1: constant
caps:                    # CAPS smoothness terms: LeanPPO's (algo=ppo) only, so 0 here
  temporal: 0.0
  spatial: 0.0
  sigma: 0.05
  channels: null
  weights: null
  spatial_weights: null
normalize:               # VecNormalize (stats saved with every checkpoint and beside model.zip)
  obs: false             # the env already clips and scales every feature
  reward: false          # eq. (9) is already in [-1, 0]
sac:                     # keyword arguments of stable_baselines3.SAC (env, policy, seed come from the run)
  _target_: stable_baselines3.SAC
  _convert_: all         # plain lists and dicts reach SB3 (it checks isinstance(..., list))
  learning_rate: 3.0e-4  # Adam step size of actor, critics and entropy coefficient (SAC's usual)
  buffer_size: 100000    # transitions kept: about a ~5 min budget here; 56 MB of RAM and in each checkpoint
  learning_starts: 10000 # uniform random actions first: varied flight in the buffer before the first update
  batch_size: 256        # transitions per gradient step (SAC's usual)
  tau: 0.005             # target critics' soft-update rate (SAC's usual)
  gamma: 0.99            # discount: a horizon of ~100 steps = 1 s, as PPO's
  train_freq: 1          # env steps (of all n_envs) between updates: a rollout boundary every 4 samples
  gradient_steps: 1      # gradient steps per update: 1 per 4 samples, the update is most of a CPU second
  ent_coef: auto         # the entropy coefficient learnt towards target_entropy
  target_entropy: auto   # -(action channels)
  target_update_interval: 1  # soft-update the target critics after every gradient step
