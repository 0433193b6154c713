"""`+experiment=paper` holds every setting the paper fixes (Zhen, Hao & Sun 2020), and its grids
measure that setup as composed, not a variant of it."""
import numpy as np
import pytest
import yaml

from omegaconf import OmegaConf

from fwexp import config
from fwexp.cli import compose_config
from fwexp.envs import make_env
from fwexp.resources import SWEEPS_DIR
from fwexp.rl.curriculum import build_curriculum

DIVE = np.array([0.0, 1.0, 1.0])  # full down elevator (+ is nose down), full throttle


@pytest.fixture(scope="module")
def paper():
    return compose_config("train", ["+experiment=paper"])


def test_the_reward_is_eq_9_with_the_papers_start_values(paper):
    reward = paper.reward
    assert dict(reward.mu) == {"roll": 50.0, "pitch": 25.0, "airspeed": 40.0}
    assert dict(reward.lam) == {"roll": 0.5, "pitch": 0.25, "airspeed": 0.25}
    assert (reward.alive, reward.smoothness.lam, reward.band) == (0.0, 0.0, 0.0)  # no term but eq. (9)


def test_mu_shrinks_and_lambda_adapts_by_the_papers_rules(paper):
    budget = paper.train.timesteps
    curriculum = build_curriculum(OmegaConf.to_container(paper.reward, resolve=True), budget)
    start, end = curriculum.params(0)["mu"], curriculum.params(budget)["mu"]
    assert start == dict(paper.reward.mu)
    assert all(end[c] < start[c] for c in start)  # "reduce the μ values gradually"
    assert curriculum.params(budget // 2)["mu"]["pitch"] < start["pitch"]
    # "when the controller can't control precisely for certain variable, we should increase λ"
    curriculum.observe({"roll": 1.0, "pitch": 1.0, "airspeed": 6.0})  # airspeed 3 bands off, the others inside
    lam = curriculum.params(budget)["lam"]
    assert lam["airspeed"] > 0.25 and lam["roll"] < 0.5 and lam["pitch"] < 0.25
    assert sum(lam.values()) == pytest.approx(1.0)  # R stays in [-1, 0]
    assert paper.train.eval.every_steps > 0  # the evaluations the λ rule moves on


def test_the_fixed_mu_ablation_is_one_override():
    cfg = compose_config("train", ["+experiment=paper", "reward.schedule.name=constant"])
    curriculum = build_curriculum(OmegaConf.to_container(cfg.reward, resolve=True), cfg.train.timesteps)
    assert curriculum.params(cfg.train.timesteps)["mu"] == dict(cfg.reward.mu)


def test_policy_task_and_learner_are_the_papers(paper):
    assert (paper.policy.name, paper.policy.squash, paper.policy.residual) == ("cnn_mlp", "tanh_mean", None)
    assert paper.task.flatten is False  # the CNN convolves the m x N matrix
    assert paper.algo.ppo.clip_range == 0.2 and paper.algo.caps.temporal == paper.algo.caps.spatial == 0.0
    task = paper.task
    assert (task.control_hz, task.episode_s, task.altitude_m, task.termination) == (100, 20.0, 1000.0, "none")
    setpoint = task.setpoint
    assert list(setpoint.roll_deg) == list(setpoint.pitch_deg) == [-30.0, 30.0]  # Table I's target ranges
    assert setpoint.airspeed_mps is None and tuple(paper.aircraft.airspeed_mps) == (15.0, 25.0)  # 15-25 m/s
    assert (setpoint.envelope, list(setpoint.changes)) == ("ignore", [0, 0])  # one independent draw an episode
    assert paper.train.task_curriculum.start == 1.0  # no widening of the ranges: the paper's is the reward's


def test_the_grids_fly_the_experiment_as_composed(paper):
    """The literal grids sweep one key each and pin only what the final evaluation flies: the budget,
    the schedule and the evaluations the λ rule moves on are the experiment's, measured as typed."""
    assert paper.train.timesteps == 600_000
    for name, swept in (("paper_literal_c4", "reward.schedule.name"), ("paper_literal_c5", "policy")):
        grid = yaml.safe_load((SWEEPS_DIR / "grid" / f"{name}.yaml").read_text())
        assert set(grid["params"]) == {swept, "seed"} and grid["params"]["seed"] == "0,1,2"
        assert grid["fixed"]["+experiment"] == "paper"
        assert {k for k in grid["fixed"] if k != "+experiment"} <= {"train.final_eval.also", "train.final_eval.compare"}


def test_the_m1_arm_keeps_its_one_row():
    cfg = compose_config("train", ["+experiment=paper", "policy=mlp_m1"])
    assert (cfg.task.history, cfg.policy.squash) == (1, "tanh_mean")


def test_no_flight_of_the_literal_setup_reaches_the_ground(paper):
    """``termination=none`` ends a flight only at the ground or on a non-finite state, charged so that
    ending never pays (fwexp/envs/task.py). From 1000 m a full-power dive of a whole episode stays far above
    the ground, so the charge can only meet a failed simulation, never a flight the paper would fly."""
    env = make_env({**config.env_kwargs(paper), "wind": "calm"})
    env.reset(seed=0)
    lowest, end = np.inf, None
    for _ in range(env.unwrapped.episode_steps):
        _, _, terminated, truncated, info = env.step(DIVE)
        lowest = min(lowest, info["state"]["altitude_m"])
        if terminated or truncated:
            end = info["termination"]
            break
    assert truncated and end is None  # the episode's full 20 s, no early end
    assert lowest > 300.0, lowest
