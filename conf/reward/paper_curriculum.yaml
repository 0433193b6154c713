# Eq. (9) alone, as the paper trains it: μ shrinks as in conf/reward/curriculum.yaml, with no alive
# bonus and no smoothness term. The reward of +experiment=paper, which sets its schedule and λ rule.
#   python -m fwexp train +experiment=paper reward.schedule.name=constant   # the fixed-μ ablation
defaults:
  - curriculum           # the schedule of μ (and the shaped reward's terms, switched off below)
  - _self_

alive: 0.0               # the paper's reward: no bonus (honest termination keeps an early end from paying)
smoothness:
  lam: 0.0               # no action-change term
