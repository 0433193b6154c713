# Eq. (9) alone, as the paper trains it: μ shrinks as in conf/reward/curriculum.yaml, with no alive
# bonus and no smoothness term (the arm of C4 on the literal setup, sweeps/grid/paper_literal_c4.yaml).
#   python -m fwexp train +experiment=paper reward=paper_curriculum
defaults:
  - curriculum           # the schedule of μ (and the shaped reward's terms, switched off below)
  - _self_

alive: 0.0               # the paper's reward: no bonus (honest termination keeps an early end from paying)
smoothness:
  lam: 0.0               # no action-change term
