# @package _global_
# The MLP on the current state only (history m = 1): the ablation against the CNN over m = 5 rows
# (docs/PAPER.md, C5). Everything else is policy=mlp.
defaults:
  - mlp
task:
  history: 1                 # m = 1: no past rows
