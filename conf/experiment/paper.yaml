# @package _global_
# The paper's literal setup (Zhen, Hao & Sun 2020): eq. (9) with fixed μ and λ, and the Table I
# setpoint ranges drawn independently, holdable or not (docs/ENVELOPE.md: most are not on the X8).
#   python -m fwexp train +experiment=paper
defaults:
  - override /reward: paper     # fixed μ = 50°, 25°, 40 m/s and λ = 0.5, 0.25, 0.25; no smoothness term
  - _self_

task:
  setpoint:
    envelope: ignore            # the literal independent draws
