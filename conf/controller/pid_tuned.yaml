# The PID of conf/controller/pid.yaml with the X8 gains found by
#   python -m fwexp tune target=pid tune.trials=60   (wind=moderate, scenarios=tuning, seed 0)
# cost 2.2300 (hand-set) -> 2.1542 (trial 47); results in docs/RESULTS.md.
defaults:
  - pid
  - _self_

gains:
  default:
    roll:
      tc_s: 0.2867
      rate_max_dps: 58.0196
      rate:
        p: 0.5103
        i: 0.1209
        ff: 1.0036
    pitch:
      tc_s: 0.6575
      rate_max_dps: 80.2044
      rate:
        p: 0.2228
        i: 0.342
        ff: 1.9358
    airspeed:
      p: 0.854
      i: 0.0566
    airspeed_filter_s: 0.2014
    climb_ff: 8.594
