"""`+experiment=model_free` is the recipe measured in docs/TRAINING_NOTES.md as typed there: the same
config as its overrides on the default `train`, the policy flying alone."""
from omegaconf import OmegaConf

from fwexp import config
from fwexp.cli import compose_config
from fwexp.envs import make_env

MEASURED = [  # the overrides of docs/TRAINING_NOTES.md, "Airspeed seen as the PID sees it"
    "policy.residual=null", "policy.lowpass_s={throttle: 0.03}",
    "task.features=[roll_deg,pitch_deg,p_dps,q_dps,r_dps,alpha_deg,beta_deg,roll_err_deg,pitch_err_deg,"
    "airspeed_err_avg_mps,airspeed_err_int_m,action]", "task.error_avg_s=0.5", "reward.schedule.end_mu.roll=15",
    "algo.caps.weights={elevator: 6}", "aircraft.perturb.random_pct=30", "aircraft.perturb.random_cg_m=0.03",
]


def _train_config(overrides: list) -> dict:
    """`train`'s composed config as plain data, without Hydra's own node."""
    cfg = OmegaConf.to_container(compose_config("train", overrides), resolve=True)
    cfg.pop("hydra", None)
    return cfg


def test_the_experiment_is_the_measured_overrides():
    experiment = _train_config(["+experiment=model_free"])
    assert experiment == _train_config(MEASURED)
    assert experiment["policy"]["residual"] is None  # no PID under the policy


def test_its_observation_reads_airspeed_only_through_the_errors_mean_and_integral():
    cfg = compose_config("train", ["+experiment=model_free"])
    env = make_env(config.env_kwargs(cfg))
    names = env.unwrapped.feature_names
    assert {"airspeed_err_avg_mps", "airspeed_err_int_m"} <= set(names)
    assert "airspeed_mps" not in names and "airspeed_err_mps" not in names
    assert env.unwrapped.observation.error_avg_s == 0.5
    env.close()


SMOOTH = MEASURED[:]  # "Below the PID's control variation": model_free's overrides, then these
SMOOTH[SMOOTH.index("reward.schedule.end_mu.roll=15")] = "reward.schedule.end_mu.roll=10"
SMOOTH += ["algo.caps.spatial=0.25", "algo.caps.spatial_weights={elevator: 0}", "reward.huber={airspeed: 1.0}",
           "reward.lam.roll=0.4", "reward.lam.pitch=0.2", "reward.lam.airspeed=0.4", "reward.schedule.end_mu.airspeed=5"]


def test_the_smooth_experiment_is_its_measured_overrides():
    experiment = _train_config(["+experiment=model_free_smooth"])
    assert experiment == _train_config(SMOOTH)
    assert sum(experiment["reward"]["lam"].values()) == 1.0


# "Filtered surfaces": the runs there were typed as model_free_smooth with these
FILTERED = SMOOTH + ["algo.caps.spatial=0", "+policy.lowpass_s.aileron=0.05", "policy.lowpass_s.throttle=0.1",
                     "reward.lam.pitch=0.4", "task.error_avg_s=0.3"]


def test_the_filtered_experiment_is_its_measured_overrides():
    experiment = _train_config(["+experiment=model_free_filtered"])
    assert experiment == _train_config(FILTERED)
    assert experiment["algo"]["caps"]["spatial"] == 0.0 and experiment["policy"]["lowpass_s"]["aileron"] == 0.05
