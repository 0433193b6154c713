"""Termination modes, setpoint changes within an episode, exploration per channel by name, the held-out set."""
import json

import numpy as np
import pytest

from fwexp.envs.attitude import AttitudeEnv
from fwexp.eval import heldout
from fwexp.eval.scenarios import load_set
from fwexp.resources import load_option
from fwexp.nets.policies import channel_log_std
from fwexp.sim.envelope import envelope_for_roll

PULL_UP = np.array([0.0, -1.0, 1.0])  # full up elevator (+ is nose down), full throttle: a loop


def fly(env, action, seed=0, steps=2000):
    """(rewards, infos) of one episode flown with a constant action."""
    env.reset(seed=seed)
    rewards, infos = [], []
    for _ in range(steps):
        _, r, terminated, truncated, info = env.step(action)
        rewards.append(r)
        infos.append(info)
        if terminated or truncated:
            break
    return rewards, infos


@pytest.mark.parametrize("reward", [{"alive": 0.0}, {"alive": 0.4}, {"alive": 1.0}])
def test_penalty_charges_the_worst_of_every_step_left(reward):
    ended, _ = fly(AttitudeEnv(wind="calm", reward=reward, termination="end"), PULL_UP)
    charged, infos = fly(AttitudeEnv(wind="calm", reward=reward, termination="penalty"), PULL_UP)
    assert infos[-1]["termination"] == "pitch_limit" and len(charged) == len(ended) < 2000
    assert charged[:-1] == ended[:-1]  # the same flight: only the ending step differs
    steps_left = 2000 - len(charged)
    worst_step = min(-1.0 + reward["alive"], 0.0)  # the paper's λ sum to 1, no smoothness term
    assert charged[-1] == pytest.approx(ended[-1] + steps_left * worst_step)


def test_with_the_paper_reward_an_early_end_pays_only_under_end():
    """Eq. (9) alone is never positive: ending early beats flying on under ``end``, never under ``penalty``."""
    hold = np.array([0.0, 0.0, 0.0])
    for mode, crash_pays in (("end", True), ("penalty", False)):
        env = AttitudeEnv(wind="calm", reward={"alive": 0.0}, termination=mode)
        crash_return = sum(fly(env, PULL_UP)[0])
        flown_return = sum(fly(env, hold)[0])
        assert len(fly(env, hold)[0]) == 2000  # the hold flies the whole episode
        assert (crash_return > flown_return) is crash_pays, (mode, crash_return, flown_return)


def test_none_flies_on_past_the_pitch_limit():
    rewards, infos = fly(AttitudeEnv(wind="calm", termination="none"), PULL_UP)
    assert len(rewards) == 2000 and all(i["termination"] is None for i in infos)
    assert max(abs(i["state"]["pitch_deg"]) for i in infos) > 85.0


def test_setpoint_changes_are_held_long_enough():
    env = AttitudeEnv(wind="calm", setpoint={"changes": [1, 2], "min_hold_s": 3.0})
    counts = set()
    for seed in range(12):
        env.reset(seed=seed)
        starts = [*env.segment_starts, env.episode_steps]
        counts.add(len(starts) - 2)
        assert min(np.diff(starts)) >= 300  # 3 s at 100 Hz
        values = np.array(env._setpoints)
        assert len({tuple(values[k]) for k in env.segment_starts}) == len(env.segment_starts)
    assert counts == {1, 2}


def test_no_changes_draws_as_before():
    """``changes: [0, 0]`` spends no draw: the same seed gives the same start and setpoint."""
    plain, zero = AttitudeEnv(wind="calm"), AttitudeEnv(wind="calm", setpoint={"changes": [0, 0]})
    for env in (plain, zero):
        env.reset(seed=3)
    assert plain._setpoints[0] == zero._setpoints[-1] and zero.segment_starts == (0,)
    assert np.array_equal(plain.state, zero.state)
    changed = AttitudeEnv(wind="calm", setpoint={"changes": [1, 1]})  # changes are drawn after the first setpoint
    changed.reset(seed=3)
    assert changed._setpoints[0] == zero._setpoints[0] and np.array_equal(changed.state, zero.state)
    assert changed._setpoints[-1] != zero._setpoints[-1]


def test_log_std_by_channel_name():
    x8, c172 = ["aileron", "elevator", "throttle"], ["aileron", "elevator", "throttle", "rudder"]
    assert channel_log_std({"default": -1.0, "throttle": -0.5}, x8) == [-1.0, -1.0, -0.5]
    assert channel_log_std({"default": -1.0, "throttle": -0.5}, c172) == [-1.0, -1.0, -0.5, -1.0]
    assert channel_log_std([-1, -2, -3], x8) == [-1.0, -2.0, -3.0]
    assert channel_log_std(-1.0, x8) is None
    with pytest.raises(ValueError, match=r"^policy.log_std_init.rudder: not a channel"):
        channel_log_std({"default": -1.0, "rudder": -0.5}, x8)
    with pytest.raises(ValueError, match=r"^policy.log_std_init: no value for aileron, elevator"):
        channel_log_std({"throttle": -0.5}, x8)
    with pytest.raises(ValueError, match=r"^policy.log_std_init: 2 values for 3 action channels"):
        channel_log_std([-1.0, -0.5], x8)


def test_heldout_file_is_what_its_command_draws(tmp_path):
    out = tmp_path / "heldout.json"
    heldout.main(["--out", str(out)])
    assert out.read_bytes() == heldout.PATH.read_bytes()


def test_heldout_flights_are_feasible_multi_setpoint_flights():
    name, flights = load_set(load_option("scenarios", "heldout"), [15.0, 25.0])
    assert name == "heldout" and len(flights) == 60
    holds = envelope_for_roll("x8", 1000.0, 500, 30.0).holds
    for f in flights:
        assert f.duration_s == 20.0 and len(f.setpoints) in (2, 3)
        for p in f.setpoints:
            assert abs(p["roll_deg"]) <= 30.0 and holds(p["pitch_deg"], p["airspeed_mps"], 2.0)
    assert {len(f.setpoints) for f in flights} == {2, 3}
    seeds = json.dumps([load_option("scenarios", s).get("seed") for s in ("steps", "tuning", "table1")])
    assert str(heldout.SEED) not in seeds


def test_select_is_heldouts_kind_of_flight_and_none_of_its_draws(tmp_path):
    out = tmp_path / "select.json"
    heldout.main(["--select", "--out", str(out)])
    assert out.read_bytes() == heldout.SELECT_PATH.read_bytes()
    name, flights = load_set(load_option("scenarios", "select"), [15.0, 25.0])
    _, held = load_set(load_option("scenarios", "heldout"), [15.0, 25.0])
    assert name == "select" and len(flights) == len(held) == 60
    assert [len(f.setpoints) for f in flights] == [len(f.setpoints) for f in held]
    draws = lambda fs: {(p["roll_deg"], p["pitch_deg"], p["airspeed_mps"]) for f in fs for p in f.setpoints}
    assert not draws(flights) & draws(held)
    seeds = json.dumps([load_option("scenarios", s).get("seed") for s in ("steps", "tuning", "table1")])
    assert heldout.SELECT_SEED != heldout.SEED and str(heldout.SELECT_SEED) not in seeds


def test_select_flies_air_of_its_own_and_heldout_keeps_its_air():
    from fwexp.eval.rollout import wind_seed

    _, flights = load_set(load_option("scenarios", "select"), [15.0, 25.0])
    _, held = load_set(load_option("scenarios", "heldout"), [15.0, 25.0])
    assert {f.wind_salt for f in flights} == {1} and {f.wind_salt for f in held} == {0}
    select_seeds = {wind_seed(0, i, f.wind_salt) for i, f in enumerate(flights)}
    held_seeds = [wind_seed(0, i, f.wind_salt) for i, f in enumerate(held)]
    assert not select_seeds & set(held_seeds)
    # heldout's air is what every figure measured on it flew: SeedSequence([eval seed, i])
    assert held_seeds[:2] == [int(np.random.SeedSequence([0, i]).generate_state(1)[0]) for i in range(2)]


def test_finite_actions_whose_sum_overflows_are_clipped_not_refused():
    env = AttitudeEnv(wind="calm")
    env.reset(seed=0)
    env.step(np.array([1e308, 1e308, -1e308]))  # the sum is inf; every value is finite
    assert env.action.tolist() == [1.0, 1.0, -1.0]
    with pytest.raises(ValueError, match=r"^action for channel 'elevator' is nan"):
        env.step(np.array([1e308, np.nan, 0.0]))
