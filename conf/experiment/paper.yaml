# @package _global_
# The paper's literal setup (Zhen, Hao & Sun 2020, sec. III-B and IV-A): eq. (9) alone, μ shrinking and
# λ adapting by the paper's rules, the CNN over the last m states, 20 s episodes from 1000 m, Table I's
# target ranges drawn independently (holdable or not: docs/ENVELOPE.md), no early end but the ground.
# Every value the paper fixes is marked "paper"; every other is marked "ours", with the reason.
#   python -m fwexp train +experiment=paper                                 # the literal setup
#   python -m fwexp train +experiment=paper reward.schedule.name=constant   # ablation: μ fixed (λ still adapts)
#   python -m fwexp train +experiment=paper reward.schedule.lam_adapt.step=0  # ablation: λ fixed
defaults:
  - override /reward: paper_curriculum  # paper: eq. (9), mu = 50, 25, 40 and lambda = 0.5, 0.25, 0.25 to start; no other term
  - override /policy: cnn_mlp   # paper: "CnnMlpPolicy ... two convolution layers, followed by two fully connected layers"
  - override /wind: moderate    # ours: "the wind disturbance term is added to the training environment", no level given
  - _self_

reward:
  schedule:
    # paper: "In the early stage of training, μ must be set to be larger ... we need to reduce the μ values
    # gradually to improve control accuracy. Besides, when the controller can't control precisely for certain
    # variable, we should increase λ." The paper gives the direction, not the schedule, so:
    name: exponential           # ours: the form of "gradually" (measured in docs/PAPER.md, C4 literal)
    end_mu:                     # ours: a fifth of the start, so each term saturates near the success band
      roll: 10.0                #   deg (saturates at λ·μ = 5 deg)
      pitch: 5.0                #   deg
      airspeed: 8.0             #   m/s (saturates at 2 m/s)
    span: [0.0, 0.7]            # ours: μ reaches its end at 70 % of the budget, leaving 30 % to train at it
    lam_adapt:                  # the paper's λ rule (fwexp.rl.curriculum.LambdaAdapter), at each periodic evaluation
      step: 0.02                # ours: λ moved per evaluation (at most 0.24 over the 12 evaluations of the budget)
      min: 0.1                  # ours: no channel is dropped from the reward
      above: 1.0                # ours: "can't control precisely" = its RMSE on the tuning flights beyond its success band
                                # Σλ stays 1 (the rule moves λ between channels): paper, R in [-1, 0]
policy:
  residual: null                # paper: the policy drives the surfaces directly
  squash: tanh_mean             # paper: "the output of the control network is normalized between [-1,1] using the tanh function"
  log_std_init: {default: -1.0, throttle: -0.5}  # ours: the measured exploration (docs/PAPER.md, the throttle), pinned here
algo:
  n_envs: 4                     # ours: the paper flew one env (Gazebo could not run in parallel), a limit of theirs, not a setting
  vec_env: sharded              # ours: pinned, the learning is the same as one process over 3 seeds (docs/BENCHMARKS.md)
  ppo:
    _target_: fwexp.rl.lean_ppo.LeanPPO  # ours: SB3's PPO update bit for bit, acting through numpy (the paper: Stable-Baselines PPO1)
    clip_range: 0.2             # paper: ε = 0.2
  caps:
    temporal: 0.0               # paper's PPO loss: no smoothness term of fwexp's
    spatial: 0.0
task:
  control_hz: 100               # paper: 100 Hz
  episode_s: 20.0               # paper: "2000 time steps in one episode, corresponding to 20 seconds"
  altitude_m: 1000.0            # paper: "we set the initial height of the UAV to 1000 meters"
  # history: ours, m = 5 rows (conf/task/attitude.yaml): the paper does not give m. Not set here, so that
  #   policy=mlp_m1 (m = 1) can still set it for the C5 ablation (sweeps/grid/paper_literal_c5.yaml)
  termination: none             # paper: no early end ("fly randomly ... without crushing"): only the ground or a
                                #   non-finite state end a flight. From 1000 m the X8 cannot reach the ground in 20 s
                                #   (tests/test_paper_experiment.py dives it), so the charge such an end carries
                                #   (fwexp/envs/task.py) fires only on a non-finite state, a failed simulation the
                                #   paper never sees; it is kept so that such a flight never pays under eq. (9) <= 0
  initial:                      # ours: the paper says only that the agent "gets a random initial value"; Table I
    roll_deg: [-30.0, 30.0]     #   lists constraints and targets, no initial ranges. Ours: the target ranges for
    pitch_deg: [-20.0, 20.0]    #   roll, pitch inside the X8's trim table, the aircraft's airspeeds, gentle rates
    airspeed_mps: null          #   (the X8's range, 15-25 m/s)
    p_dps: [-30.0, 30.0]
    q_dps: [-30.0, 30.0]
    r_dps: [-30.0, 30.0]
  setpoint:                     # paper, Table I target ranges: one target per episode ("randomly select a value")
    roll_deg: [-30.0, 30.0]
    pitch_deg: [-30.0, 30.0]
    airspeed_mps: null          # paper: 15-25 m/s, the X8's range
    envelope: ignore            # paper: independent draws
    changes: [0, 0]
train:
  timesteps: 600000             # ours: the budget docs/PAPER.md's tables are measured at (the paper trained ~4 h to converge)
  eval:
    every_steps: 50000          # ours: the periodic evaluation the λ rule moves on; 12 of them in the budget
