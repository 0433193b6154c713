# @package _global_
# The paper's own controller, tuned: the policy flies the surfaces alone (no PID under it), with the
# levers measured to bring it closest to the tuned PID on every axis (docs/TRAINING_NOTES.md, "Airspeed
# seen as the PID sees it"; its figures against the PID in docs/RESULTS.md). The default `train` flies
# the residual; this is what the paper, or a user who wants no PID in the loop, trains.
#   python -m fwexp train +experiment=model_free
#   python -m fwexp train +experiment=model_free aircraft.perturb.random_pct=0   # one aircraft only
policy:
  residual: null             # the policy alone drives aileron, elevator and throttle, as the paper's
  lowpass_s:                 # a 30 ms low-pass on the throttle: it leaves its bounds less often (TRAINING_NOTES,
    throttle: 0.03           #   "Why the throttle flies bang-bang")
task:
  # The default features with airspeed and its raw error replaced by that error's 0.5 s mean and its
  # integral: the throttle answers the gusts that last, as the PID's does through its 0.2 s airspeed
  # filter, and the integral keeps the seeds off a throttle that settles beside the setpoint.
  features: [roll_deg, pitch_deg, p_dps, q_dps, r_dps, alpha_deg, beta_deg, roll_err_deg, pitch_err_deg,
             airspeed_err_avg_mps, airspeed_err_int_m, action]
  error_avg_s: 0.5           # s: the mean's time constant, and the integral held within ±5 m/s x 0.5 s
reward:
  schedule:
    end_mu:
      roll: 15.0             # deg: roll's μ shrinks from 50 too (the default holds it): roll RMSE below the PID's
aircraft:
  perturb:                   # every training reset draws an aircraft: robustness on changed ones. train's final
                             #   evaluation flies the training's aircraft, so drawn ones; `evaluate` flies the X8 itself
    random_pct: 30.0         #   each factor within ±30 %
    random_cg_m: 0.03        #   the CG within ±3 cm
algo:
  caps:
    weights:
      elevator: 6.0          # CAPS 6x on the elevator (the aileron 1x): 1.5-1.8x the PID's elevator at 1x, 1.2x at 6x
