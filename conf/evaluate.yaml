# python -m fwexp evaluate: fly a controller through a scenario set and score it (Bøhn et al. 2019 metrics).
#   python -m fwexp evaluate controller=pid wind=moderate scenarios=steps
#   python -m fwexp evaluate controller=ppo controller.checkpoint=PATH eval.compare=[pid] scenarios=paper_steps
#   python -m fwexp evaluate controller=pid eval.scenario_file=my_flights.json
#   python -m fwexp evaluate -m controller=pid_tuned wind=moderate 'perturb=glob(*)'   # the robustness study (docs/ROBUSTNESS.md)
# Writes metrics.json, episodes.csv, trajectories.npz, plots/ (and with eval.replays=N replays/) into the run dir.
defaults:
  - evaluate_schema
  - aircraft: x8
  - perturb: null              # a model perturbation (conf/perturb/) over aircraft.perturb; null: the aircraft's own
  - task: attitude              # rates, limits, features; task.episode_s is unused: each scenario has its duration_s
  - wind: calm
  - reward: paper               # the env needs one; evaluate scores with fwexp.eval.metrics, not the reward
  - controller: pid             # what flies (conf/controller/), built by eval.controller_factory
  - scenarios: steps            # the bundled set flown, unless eval.scenario_file is given
  - paths: default            # hydra run/sweep dirs (conf/paths/)
  - _self_

seed: 0
eval:
  seed: 0                 # scenario i flies with wind seed SeedSequence([seed, i]): same seed, same numbers
  episodes: null          # fly only the first N scenarios of the set; null: all
  workers: null           # processes flying in parallel; null: the CPUs available; 1: in this process
  scenario_file: null     # a JSON file {"scenarios": [...]} (format: fwexp/eval/scenarios.py) instead of `scenarios`
  compare: []             # other conf/controller options flown on the same scenarios and winds, e.g. [pid]
  compare_checkpoint: null  # checkpoint for a compared controller that takes one (ppo)
  label: null             # name of the controller in outputs; null: the controller option chosen
  plots: 4                # tracking figures for the first N scenarios
  replays: 0              # replays of the first N scenarios in replays/: Tacview .acmi (docs/VISUALISE.md)
  video: 0                # videos of each controller on the first N scenarios in videos/ (MP4, real time)
  flightgear: null        # HOST:PORT, e.g. localhost:5550: the controller's flights then flown into FlightGear
  flightgear_speed: 1.0   #   at this pace: 1 real time, 2 twice as fast, 0 as fast as they fly
  progress: true          # tqdm progress bar on stderr
  controller_factory: fwexp.controllers:build_controller  # module:function(controller_cfg, env) -> Controller
hydra:
  job:
    name: evaluate                  # names its run dirs (outputs/evaluate/..., conf/paths/default.yaml) and its --help
