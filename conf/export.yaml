# python -m fwexp export RUN_DIR: the trained policy as ONNX and TorchScript for a flight computer (docs/EXPORT.md).
#   python -m fwexp export outputs/train/<date>/<time>                       # the final model, both formats
#   python -m fwexp export outputs/train/<date>/<time> export.checkpoint=best export.format=onnx
# Writes policy.onnx, policy.pt, obs_layout.json and export.json into RUN_DIR/export/<final|step_N>/.
defaults:
  - export_schema
  - paths: default            # hydra run/sweep dirs (conf/paths/): export.json lands there too
  - _self_

export:
  run: null                   # the train run dir; the bare word after `export` sets it
  checkpoint: null            # null: the final model.zip; best: the best checkpoint; or step_N / a checkpoint dir
  format: both                # onnx | torchscript | both
  out: null                   # null: RUN_DIR/export/final (or /step_N); an existing dir is refused, never overwritten
  parity_obs: 1000            # observations recorded in JSBSim (policy and PID flights in turn) for the parity check
  seed: 0                     # reset seed of parity flight i from (seed, i): the same flights every time
  latency_steps: 2000         # calls per latency measurement, batch 1
  latency_repeats: 5          # measurements alternated between SB3, ONNX Runtime and TorchScript; medians reported
  trust_pickle: false         # true: a run trained before fwexp wrote its network and normaliser as data is read by SB3's
                              #   loader, which unpickles: a crafted model.zip or vecnormalize.pkl runs its author's code.
                              #   Only for runs you made or trust (docs/EXPORT.md, "What is safe to load")
hydra:
  job:
    name: export                  # names its run dirs (outputs/export/..., conf/paths/default.yaml) and its --help
