# python -m fwexp envelope: the pitch an aircraft holds in steady flight at each airspeed (table + figure).
defaults:
  - envelope_schema
  - aircraft: x8
  - task: attitude            # altitude_m and sim_hz of the trims
  - wind: calm                # not used by the envelope; the env every command checks needs one
  - reward: paper             # likewise
  - paths: default            # hydra run/sweep dirs (conf/paths/)
  - _self_

seed: 0
envelope:
  bank_deg: [15.0, 30.0]      # steady coordinated turns whose limits are drawn beside wings level
  scenarios: [steps, table1]  # conf/scenarios/ sets whose setpoints are drawn over the envelope and counted
  margin_deg: 0.0             # a setpoint closer than this to the edge counts as outside
hydra:
  job:
    name: envelope                  # names its run dirs (outputs/envelope/..., conf/paths/default.yaml) and its --help
