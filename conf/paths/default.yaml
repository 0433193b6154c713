# @package _global_
# Where every command's outputs go; nothing else in fwexp knows these paths. Relative to the
# folder the command is run from (Hydra's way). hydra.job.name is the command (set in conf/<command>.yaml);
# ${hydra.job.name}, not ${hydra:...}: the sweep dir is resolved before HydraConfig is set.
defaults:
  - override /hydra/help: fwexp   # --help named for the command (conf/hydra/help/fwexp.yaml)

hydra:
  run:
    dir: outputs/${hydra.job.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${hydra.job.name}/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${cell_dir:${hydra:job.override_dirname},${hydra:job.num}}  # the cell's swept values, reward-curriculum__seed-1: a re-run finds the cells that finished
  job:
    chdir: false    # commands write into the run dir themselves; relative paths stay the user's
