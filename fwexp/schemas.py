"""Structured configs: the schema of each command, types only.

Hydra merges the YAML files of ``conf/`` into these dataclasses, so an unknown key or a wrong type fails at
composition. Every value lives once, in the YAML of ``conf/``: a field here has a type and a comment, never a
default (``MISSING``). :func:`register` stores each command's schema where its defaults list names it.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, make_dataclass
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from fwexp.sim.perturb import Perturbation


@dataclass
class ChannelValues:
    roll: float = MISSING      # deg
    pitch: float = MISSING     # deg
    airspeed: float = MISSING  # m/s


@dataclass
class SmoothnessConfig:
    mu: float = MISSING   # summed |action change| per step at which the penalty saturates
    lam: float = MISSING  # cap of the penalty; 0: off
    charge: str = MISSING # flown: the applied (clipped) action's change | sample: the learner's unclipped sample's (LeanPPO)
    weights: Optional[Any] = MISSING  # {action channel: factor} of its change in the sum, unnamed ones 1; null: 1 each


@dataclass
class RewardConfig:
    mu: ChannelValues = field(default_factory=ChannelValues)
    lam: ChannelValues = field(default_factory=ChannelValues)
    smoothness: SmoothnessConfig = field(default_factory=SmoothnessConfig)
    alive: float = MISSING  # added to every step that does not end the episode (fwexp/envs/rewards.py)
    band: float = MISSING  # weight of the charge for an error beyond a success band (fwexp/envs/rewards.py)
    mean_s: Any = MISSING  # {channel: s}: that channel's term reads its error's exponential mean (fwexp/envs/rewards.py)
    huber: Any = MISSING  # {channel: h}: that channel's term is quadratic within h of zero (fwexp/envs/rewards.py)
    schedule: Any = None  # the trainer's mu/lambda curriculum (fwexp.rl.curriculum); never reaches the env


@dataclass
class ChannelConfig:
    name: str = MISSING
    property: str = MISSING
    min: float = MISSING
    max: float = MISSING


# The perturbation's fields as fwexp.sim.perturb.Perturbation defines them (meaning, units), floats the YAML sets.
PerturbConfig = make_dataclass("PerturbConfig", [(f.name, {"float": float}[f.type], field(default=MISSING))
                                                 for f in fields(Perturbation)])


@dataclass
class AircraftConfig:
    name: str = MISSING
    model: str = MISSING
    root: str = MISSING
    airspeed_mps: List[float] = MISSING
    start_engines: bool = MISSING
    channels: List[ChannelConfig] = MISSING
    perturb: PerturbConfig = field(default_factory=PerturbConfig)


@dataclass
class InitialRanges:
    roll_deg: List[float] = MISSING
    pitch_deg: List[float] = MISSING
    airspeed_mps: Optional[List[float]] = MISSING  # null: the aircraft's airspeed range
    p_dps: List[float] = MISSING
    q_dps: List[float] = MISSING
    r_dps: List[float] = MISSING


@dataclass
class SetpointRanges:
    roll_deg: List[float] = MISSING
    pitch_deg: List[float] = MISSING
    airspeed_mps: Optional[List[float]] = MISSING
    envelope: str = MISSING     # ignore | resample | clamp (AttitudeEnv.ENVELOPE_MODES)
    margin_deg: float = MISSING  # inside the envelope by at least this pitch
    changes: List[int] = MISSING  # [min, max] further setpoints per episode, at random times
    min_hold_s: float = MISSING   # each setpoint is held this long at least


@dataclass
class TaskConfig:
    control_hz: int = MISSING
    sim_hz: int = MISSING
    episode_s: float = MISSING
    history: int = MISSING
    features: List[str] = MISSING
    flatten: bool = MISSING
    error_avg_s: float = MISSING  # time constant of the *_err_avg_* features
    action_delay_s: Any = MISSING  # s, or [min, max] drawn per reset: each action reaches the surfaces that much later
    altitude_m: float = MISSING
    altitude_floor_m: float = MISSING
    max_pitch_deg: float = MISSING
    max_rate_dps: float = MISSING
    termination: str = MISSING  # end | penalty | none (AttitudeEnv.TERMINATION_MODES)
    initial: InitialRanges = field(default_factory=InitialRanges)
    setpoint: SetpointRanges = field(default_factory=SetpointRanges)


@dataclass
class EnvConfig:
    """The part every command shares: what flies, where, and how it is scored."""

    aircraft: AircraftConfig = field(default_factory=AircraftConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    wind: Any = None  # a wind model: a mapping with _target_ (conf/wind/)
    reward: RewardConfig = field(default_factory=RewardConfig)
    seed: int = MISSING


@dataclass
class BenchEvalOptions:
    policy: Optional[str] = MISSING    # a policy.yaml written by train (target eval flies it beside the PID)
    scenarios: str = MISSING           # conf/scenarios option flown
    episodes: Optional[int] = MISSING  # its first N flights; None: all
    workers: int = MISSING             # processes flying them
    wind: str = MISSING                # conf/wind option
    seed: int = MISSING                # eval seed (wind seed of flight i from (seed, i))


@dataclass
class BenchOptions:
    steps: int = MISSING               # env steps per measurement
    repeats: int = MISSING             # alternating raw/env measurements; medians reported
    env_counts: List[int] = MISSING
    wind: List[str] = MISSING
    target: str = MISSING              # env | train | eval (fwexp/commands/bench.py TARGETS)
    train_steps: int = MISSING         # PPO samples per training measurement, rounded up to whole rollouts
    policies: List[str] = MISSING      # conf/policy options trained, in alternation
    train_wind: str = MISSING          # conf/wind option the training measurement flies in
    eval: BenchEvalOptions = field(default_factory=BenchEvalOptions)  # target eval


@dataclass
class EvalOptions:
    seed: int = MISSING                    # wind seed of scenario i derives from (seed, i)
    episodes: Optional[int] = MISSING      # fly only the first N scenarios; None: all
    workers: Optional[int] = MISSING       # processes; None: the CPUs available
    scenario_file: Optional[str] = MISSING  # a JSON scenario file instead of the scenarios group
    compare: List[str] = MISSING                      # conf/controller options flown beside `controller`
    compare_checkpoint: Optional[str] = MISSING  # sets `checkpoint` of compared controllers that have one
    label: Optional[str] = MISSING         # name of the controller in outputs; None: the option name
    plots: int = MISSING                   # tracking figures for the first N scenarios
    replays: int = MISSING                 # replay files (Tacview ACMI, HTML) of the first N scenarios
    video: int = MISSING                   # MP4 videos (RecordVideo) of each controller on the first N scenarios
    flightgear: Optional[str] = MISSING    # HOST:PORT: the flights streamed to FlightGear afterwards; None: not
    flightgear_speed: float = MISSING      # its pace: 1 real time, 2 twice as fast, 0 as fast as it flies
    progress: bool = MISSING               # tqdm bar
    controller_factory: str = MISSING                               # module:function(cfg, env)


@dataclass
class EvaluateConfig(EnvConfig):
    controller: Any = None  # conf/controller/ mapping, handed to eval.controller_factory
    scenarios: Any = None   # conf/scenarios/ set description (fwexp.eval.scenarios.generate)
    eval: EvalOptions = field(default_factory=EvalOptions)


@dataclass
class ReportOptions:
    out: Optional[str] = MISSING   # directory for report.md; None: this run's Hydra dir
    title: str = MISSING
    reference: bool = MISSING      # add the published Bøhn et al. rows
    include_tuning: bool = MISSING  # keep runs flown on a `purpose: tuning` scenario set
    paper: Optional[str] = MISSING  # a `make paper` folder: write docs/PAPER.md's tables from it instead
    page: Optional[str] = MISSING   # with paper: the page whose marked blocks get the tables
    figures: Optional[str] = MISSING  # with paper: the folder its figures are drawn into


@dataclass
class ReportConfig:
    runs: List[str] = MISSING                      # run dirs or multirun dirs holding metrics.json
    report: ReportOptions = field(default_factory=ReportOptions)


@dataclass
class TuneWeights:
    roll: float = MISSING
    pitch: float = MISSING
    airspeed: float = MISSING
    control_variation: float = MISSING
    failure: float = MISSING


@dataclass
class TrialBudget:
    """``tune target=ppo``: each trial's budget; None keeps the sweep file's ``budget`` value."""
    timesteps: Optional[int] = MISSING
    eval_every_steps: Optional[int] = MISSING
    eval_episodes: Optional[int] = MISSING


@dataclass
class TuneOptions:
    trials: int = MISSING
    seed: int = MISSING
    space: str = MISSING
    storage: Optional[str] = MISSING
    study_name: str = MISSING
    episodes: Optional[int] = MISSING
    workers: Optional[int] = MISSING
    eval_seed: int = MISSING
    weights: TuneWeights = field(default_factory=TuneWeights)
    pruner: str = MISSING                  # none | median | halving (fwexp/tuning/study.py)
    pruner_warmup_steps: int = MISSING     # median: no pruning before this many timesteps
    processes: int = MISSING               # local worker processes on the study (not `workers`)
    study_trials: Optional[int] = MISSING  # stop when the study holds this many finished trials
    heartbeat_s: Optional[int] = MISSING   # RDB storages: heartbeat period of a running trial
    grace_s: int = MISSING                 # RDB: a trial silent this long is failed and retried
    retries: Optional[int] = MISSING       # retries of one killed trial; null: no limit
    trials_dir: Optional[str] = MISSING    # where ppo trials' run dirs go; null: <run dir>/trials
    trial_budget: TrialBudget = field(default_factory=TrialBudget)  # ppo: over the sweep file's budget


@dataclass
class TuneConfig(EnvConfig):
    target: str = MISSING
    controller: Any = None
    scenarios: Any = None
    tune: TuneOptions = field(default_factory=TuneOptions)


@dataclass
class EnvelopeOptions:
    bank_deg: List[float] = MISSING    # banked-turn envelopes drawn beside the wings-level one
    scenarios: List[str] = MISSING     # conf/scenarios sets drawn over it
    margin_deg: float = MISSING        # closer than this to the edge counts as outside


# --------------------------------------------------------------------------- train (fwexp/commands/train.py)
@dataclass
class PolicyConfig:
    name: str = MISSING                      # the option's name (cnn_mlp, mlp)
    squash: str = MISSING                    # tanh_mean | clip | sde (fwexp/nets/policies.py)
    activation: str = MISSING                # tanh | relu | elu, in the heads (net_arch)
    net_arch: Any = MISSING                  # SB3 net_arch: {pi: [...], vf: [...]} or a list
    log_std_init: Any = MISSING              # initial log std of the Gaussian: one number, or one per action channel
    ortho_init: bool = MISSING               # SB3's orthogonal initialisation
    share_features_extractor: bool = MISSING  # one extractor for actor and critic
    extractor: Any = None                    # CnnMlpExtractor kwargs; null: SB3's flatten (MLP)
    lowpass_s: Any = None                    # {channel: time constant, s} of the low-pass on the policy's actions; null: none
    rate_per_s: Any = None                   # {channel: action units/s at |u| = 1}: the policy commands that channel's rate; null: none
    slew_per_s: Any = None                   # {channel: action units/s}: the most that channel moves per second (a servo's rate limit); null: none
    residual: Any = None                     # {on: conf/controller option, scale: authority}: the policy corrects that controller; null: none


@dataclass
class NormalizeConfig:
    obs: bool = MISSING     # VecNormalize observations
    reward: bool = MISSING  # VecNormalize rewards


@dataclass
class CapsConfig:
    temporal: float = MISSING  # weight of the mean |change of the mean action| between consecutive steps
    spatial: float = MISSING   # weight of the mean |change of the mean action| under observation noise
    sigma: float = MISSING     # that noise's std, in the env's scaled observation units
    channels: Optional[List[str]] = MISSING  # action channel names they act on; null: all
    weights: Optional[Any] = MISSING  # {channel: factor} of both weights, unnamed ones 1; null: 1 each
    spatial_weights: Optional[Any] = MISSING  # {channel: factor} of the spatial weight alone; null: weights


@dataclass
class AlgoConfig:
    name: str = MISSING       # ppo | sac: the learner, whose block of the same name below the trainer builds
    n_envs: int = MISSING
    vec_env: str = MISSING    # dummy | subproc | sharded
    n_procs: int = MISSING    # sharded: processes the envs are shared over
    torch_threads: int = MISSING
    lr_end_frac: float = MISSING  # the learning rate at the end of training, as a fraction of the learner's learning_rate
    normalize: NormalizeConfig = field(default_factory=NormalizeConfig)
    caps: Optional[CapsConfig] = None  # algo=ppo: CAPS smoothness terms (fwexp/rl/lean_ppo.py); none for SAC
    ppo: Any = None           # algo=ppo: stable_baselines3.PPO keyword arguments, with _target_
    sac: Any = None           # algo=sac: stable_baselines3.SAC keyword arguments, with _target_


@dataclass
class TrainEvalOptions:
    every_steps: int = MISSING          # periodic evaluation period, timesteps; 0: none
    scenarios: str = MISSING            # conf/scenarios option (not steps)
    episodes: Optional[int] = MISSING   # first N scenarios; null: all
    seed: int = MISSING                 # eval seed


@dataclass
class CheckpointOptions:
    every_steps: int = MISSING  # checkpoint period, timesteps; 0: only best and final
    keep_last: int = MISSING    # newest checkpoints kept (the best is kept too)


@dataclass
class FinalEvalOptions:
    scenarios: str = MISSING
    also: List[str] = MISSING     # further conf/scenarios sets flown the same way, each in <run dir>/<set>/
    episodes: Optional[int] = MISSING
    compare: List[str] = MISSING  # conf/controller options flown beside the policy
    workers: int = MISSING
    plots: int = MISSING
    replays: int = MISSING  # replay files of the first N flights, as evaluate's eval.replays
    seed: int = MISSING


@dataclass
class TaskCurriculumOptions:
    start: float = MISSING    # first level: the fraction of each range's width drawn, about its midpoint
    step: float = MISSING     # level gained per periodic evaluation that passes
    success: float = MISSING  # all-channel success (0..1) that passes


@dataclass
class TrainOptions:
    timesteps: int = MISSING
    progress: bool = MISSING
    task_curriculum: TaskCurriculumOptions = field(default_factory=TaskCurriculumOptions)
    eval: TrainEvalOptions = field(default_factory=TrainEvalOptions)
    checkpoint: CheckpointOptions = field(default_factory=CheckpointOptions)
    final_eval: FinalEvalOptions = field(default_factory=FinalEvalOptions)


@dataclass
class TrainConfig(EnvConfig):
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    train: TrainOptions = field(default_factory=TrainOptions)
    resume: Optional[str] = MISSING  # a train run dir to continue


@dataclass
class BenchConfig(EnvConfig):
    algo: AlgoConfig = field(default_factory=AlgoConfig)  # the PPO of `bench.target=train`
    policy: Optional[PolicyConfig] = None  # set in turn to each of bench.policies by fwexp/speed.py
    bench: BenchOptions = field(default_factory=BenchOptions)


@dataclass
class EnvelopeConfig(EnvConfig):
    envelope: EnvelopeOptions = field(default_factory=EnvelopeOptions)


# --------------------------------------------------------------------------- export (fwexp/commands/export.py)
@dataclass
class ExportOptions:
    run: Optional[str] = MISSING          # the train run dir (the bare word of `python -m fwexp export RUN_DIR`)
    checkpoint: Optional[str] = MISSING   # null: the final model.zip; best, or a dir under checkpoints/
    format: str = MISSING                 # onnx | torchscript | both (fwexp/commands/export.py FORMATS)
    out: Optional[str] = MISSING          # null: RUN_DIR/export/<final|step_N>/; never an existing dir
    parity_obs: int = MISSING             # real observations the exported actions are compared on
    seed: int = MISSING                   # reset seeds of the parity flights derive from it
    latency_steps: int = MISSING          # calls per latency measurement (batch 1)
    latency_repeats: int = MISSING        # measurements alternated between the runtimes; medians
    trust_pickle: bool = MISSING          # let SB3's loader unpickle a run trained before fwexp wrote its files as data


@dataclass
class ExportConfig:
    export: ExportOptions = field(default_factory=ExportOptions)


SCHEMAS = {"train": TrainConfig, "evaluate": EvaluateConfig, "tune": TuneConfig, "report": ReportConfig,
           "bench": BenchConfig, "envelope": EnvelopeConfig, "export": ExportConfig}  # by command


def register() -> None:
    """Store each command's schema as ``<command>_schema`` (the first entry of its defaults list)."""
    cs = ConfigStore.instance()
    for name, node in SCHEMAS.items():
        cs.store(name=f"{name}_schema", node=node)
