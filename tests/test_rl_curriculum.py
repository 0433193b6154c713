"""The μ schedules and the λ rule of fwexp.rl.curriculum, by hand."""
import math

import pytest

from fwexp.rl.curriculum import SCHEDULES, Curriculum, LambdaAdapter, build_curriculum

MU = {"roll": 50.0, "pitch": 25.0, "airspeed": 40.0}
LAM = {"roll": 0.5, "pitch": 0.25, "airspeed": 0.25}
END = {"roll": 10.0, "pitch": 5.0, "airspeed": 4.0}


def reward(**schedule):
    return {"mu": MU, "lam": LAM, "schedule": schedule or None}


def test_the_registry_holds_the_four_kinds():
    assert set(SCHEDULES) == {"constant", "linear", "exponential", "gated"}


def test_paper_reward_without_schedule_is_constant():
    c = build_curriculum({"mu": MU, "lam": LAM}, 1000)
    assert c.params(0) == c.params(10**9) == {"mu": MU, "lam": LAM, "task_level": 1.0}  # the full task ranges
    c.observe({"roll": 0.0, "pitch": 0.0, "airspeed": 0.0})  # no gate, no λ rule
    assert c.params(500)["mu"] == MU


def test_linear_moves_within_its_span_and_holds_after():
    c = build_curriculum(reward(name="linear", end_mu=END, span=[0.2, 0.6]), 1000)
    assert c.params(0)["mu"] == MU and c.params(200)["mu"] == MU
    assert c.params(400)["mu"] == pytest.approx({"roll": 30.0, "pitch": 15.0, "airspeed": 22.0})  # halfway
    assert c.params(600)["mu"] == pytest.approx(END) and c.params(5000)["mu"] == pytest.approx(END)


def test_exponential_is_geometric_in_timesteps():
    c = build_curriculum(reward(name="exponential", end_mu=END, span=[0.0, 1.0]), 1000)
    assert c.params(500)["mu"]["roll"] == pytest.approx(math.sqrt(50.0 * 10.0))
    assert c.params(250)["mu"]["pitch"] == pytest.approx(25.0 * (5.0 / 25.0) ** 0.25)
    assert c.params(1000)["mu"] == pytest.approx(END)


def test_exponential_moves_within_its_span_as_configured():
    # conf/reward/curriculum.yaml's span [0, 0.7]: at step 250 of 1000 the move is 0.25 / 0.7 done,
    # μ_roll = 50 (10/50)^(0.25/0.7) = 50 exp(-1.6094 * 0.35714) = 50 * 0.56282 = 28.14
    c = build_curriculum(reward(name="exponential", end_mu=END, span=[0.0, 0.7]), 1000)
    assert c.params(250)["mu"] == pytest.approx({"roll": 50.0 * (10.0 / 50.0) ** (0.25 / 0.7),
                                                 "pitch": 25.0 * (5.0 / 25.0) ** (0.25 / 0.7),
                                                 "airspeed": 40.0 * (4.0 / 40.0) ** (0.25 / 0.7)})
    assert c.params(250)["mu"]["roll"] == pytest.approx(28.14, abs=0.005)
    assert c.params(700)["mu"] == pytest.approx(END) and c.params(1000)["mu"] == pytest.approx(END)  # held after b
    # span [0.2, 0.6]: nothing moves before 20 %; halfway (step 400) μ_roll = sqrt(50 * 10) = 22.36
    late = build_curriculum(reward(name="exponential", end_mu=END, span=[0.2, 0.6]), 1000)
    assert late.params(0)["mu"] == MU and late.params(200)["mu"] == MU
    assert late.params(400)["mu"]["roll"] == pytest.approx(math.sqrt(50.0 * 10.0))
    assert late.params(600)["mu"] == pytest.approx(END)


def test_gated_compares_with_the_current_mu_not_the_start():
    c = build_curriculum(reward(name="gated", end_mu=END, gate={"fraction": 0.5, "factor": 0.5}), 1000)
    c.observe({"roll": 20.0, "pitch": 20.0, "airspeed": 30.0})  # roll 20 < 0.5 * 50: μ_roll 50 -> 25
    assert c.params(0)["mu"]["roll"] == 25.0
    c.observe({"roll": 20.0, "pitch": 20.0, "airspeed": 30.0})  # 20 < 0.5 * 25 = 12.5? no: stays 25
    assert c.params(0)["mu"] == {"roll": 25.0, "pitch": 25.0, "airspeed": 40.0}
    c.observe({"roll": 12.0, "pitch": 20.0, "airspeed": 30.0})  # 12 < 12.5: 25 -> 12.5
    assert c.params(0)["mu"]["roll"] == 12.5


def test_gated_shrinks_a_channel_only_when_its_error_is_small_and_stops_at_the_floor():
    c = build_curriculum(reward(name="gated", end_mu=END, gate={"fraction": 0.5, "factor": 0.5}), 1000)
    c.observe({"roll": 20.0, "pitch": 20.0, "airspeed": 1.0})  # roll 20 < 25 yes, pitch 20 < 12.5 no, airspeed yes
    assert c.params(0)["mu"] == {"roll": 25.0, "pitch": 25.0, "airspeed": 20.0}
    for _ in range(5):
        c.observe({"roll": 0.1, "pitch": 0.1, "airspeed": float("nan")})  # NaN: no decision
    assert c.params(0)["mu"] == {"roll": 10.0, "pitch": 5.0, "airspeed": 20.0}


def test_lambda_rule_feeds_the_worst_channel_keeping_the_sum():
    a = LambdaAdapter(LAM, step=0.1, min=0.2)
    a.observe({"roll": 1.0, "pitch": 1.0, "airspeed": 3.0})  # airspeed 1.5 bands: the worst
    assert a.lam == pytest.approx({"roll": 0.45, "pitch": 0.2, "airspeed": 0.35})  # pitch limited by min 0.2
    assert sum(a.lam.values()) == pytest.approx(1.0)
    a.observe({"roll": 1.0, "pitch": 1.0, "airspeed": 3.0})
    assert a.lam == pytest.approx({"roll": 0.4, "pitch": 0.2, "airspeed": 0.4})
    off = LambdaAdapter(LAM)
    off.observe({"roll": 100.0, "pitch": 0.0, "airspeed": 0.0})
    assert off.lam == LAM


def test_lambda_rule_takes_nothing_from_a_channel_already_below_min():
    # airspeed worst (3 m/s = 1.5 bands, roll and pitch 0.2 bands); each other channel owes 0.1 / 2 = 0.05:
    # roll 0.5 - 0.05 = 0.45 (above min 0.3), pitch 0.25 is already below min 0.3: it gives 0, not -0.05
    a = LambdaAdapter(LAM, step=0.1, min=0.3)
    a.observe({"roll": 1.0, "pitch": 1.0, "airspeed": 3.0})
    assert a.lam == pytest.approx({"roll": 0.45, "pitch": 0.25, "airspeed": 0.30})
    a.observe({"roll": 1.0, "pitch": 1.0, "airspeed": 3.0})  # roll 0.45 -> 0.40, pitch still 0.25
    assert a.lam == pytest.approx({"roll": 0.40, "pitch": 0.25, "airspeed": 0.35})
    for _ in range(2):  # roll 0.40 -> 0.35 -> 0.30 = min
        a.observe({"roll": 1.0, "pitch": 1.0, "airspeed": 3.0})
    assert a.lam == pytest.approx({"roll": 0.30, "pitch": 0.25, "airspeed": 0.45})
    a.observe({"roll": 1.0, "pitch": 1.0, "airspeed": 3.0})  # both at or below min: nothing moves
    assert a.lam == pytest.approx({"roll": 0.30, "pitch": 0.25, "airspeed": 0.45})


def test_the_edges_of_the_schedule_settings():
    # end_mu equal to mu (nothing moves) and below 1 are both allowed; a one-timestep budget ends at once
    still = build_curriculum(reward(name="linear", end_mu={**MU, "airspeed": 0.5}), 1)
    assert still.params(0)["mu"] == MU and still.params(1)["mu"] == {**MU, "airspeed": 0.5}
    assert build_curriculum(reward(name="linear", end_mu=END, span=[0.0, 1.0]), 1000).params(1000)["mu"] == END


def test_gated_defaults_and_its_strict_gate():
    c = build_curriculum(reward(name="gated", end_mu=END), 1000)  # gate: fraction 0.5, factor 0.8
    c.observe({"roll": 25.0, "pitch": 12.0, "airspeed": 21.0})  # roll 25 < 25 no; pitch 12 < 12.5; airspeed 21 < 20 no
    assert c.params(0)["mu"] == pytest.approx({"roll": 50.0, "pitch": 20.0, "airspeed": 40.0})
    c.observe({"roll": 24.0})  # the channels it does not name take no decision
    assert c.params(0)["mu"] == pytest.approx({"roll": 40.0, "pitch": 20.0, "airspeed": 40.0})


def test_lambda_rule_defaults_bands_and_missing_errors():
    c = build_curriculum(reward(name="linear", end_mu=END, lam_adapt={"step": 0.1}), 1000)  # min 0.1
    # roll 4 deg = 0.8 bands, pitch 1 deg = 0.2, airspeed 1 m/s = 0.5: roll is the worst relative to its band
    c.observe({"roll": 4.0, "pitch": 1.0, "airspeed": 1.0})
    assert c.params(0)["lam"] == pytest.approx({"roll": 0.6, "pitch": 0.2, "airspeed": 0.2})
    c.observe({"roll": 4.0, "pitch": 1.0})  # an airspeed error missing: no decision
    c.observe({"roll": 4.0, "pitch": math.nan, "airspeed": 1.0})  # a NaN: no decision
    assert c.params(0)["lam"] == pytest.approx({"roll": 0.6, "pitch": 0.2, "airspeed": 0.2})
    # roll 2 deg = 0.4 bands, airspeed 1.5 m/s = 0.75 bands: airspeed is the worst, though its raw number is smaller
    banded = LambdaAdapter(LAM, step=0.1, min=0.1)
    banded.observe({"roll": 2.0, "pitch": 1.0, "airspeed": 1.5})
    assert banded.lam == pytest.approx({"roll": 0.45, "pitch": 0.2, "airspeed": 0.35})
    floor = LambdaAdapter(LAM, step=0.1, min=0.0)  # min 0 is allowed
    floor.observe({"roll": 0.0, "pitch": 0.0, "airspeed": 1.0})
    assert floor.lam == pytest.approx({"roll": 0.45, "pitch": 0.2, "airspeed": 0.35})


def test_lambda_moves_only_for_a_channel_not_controlled_precisely():
    # the paper raises λ "when the controller can't control precisely": above = 1 band
    rule = LambdaAdapter(LAM, step=0.1, min=0.1, above=1.0)
    rule.observe({"roll": 4.0, "pitch": 1.0, "airspeed": 1.9})  # worst airspeed, 0.95 bands: precise enough
    assert rule.lam == pytest.approx(LAM)
    rule.observe({"roll": 4.0, "pitch": 1.0, "airspeed": 2.2})  # airspeed 1.1 bands: it takes 0.05 from each
    assert rule.lam == pytest.approx({"roll": 0.45, "pitch": 0.2, "airspeed": 0.35})
    assert sum(rule.lam.values()) == pytest.approx(1.0)


def test_state_dicts_restore_a_curriculum_exactly():
    spec = reward(name="gated", end_mu=END, gate={"fraction": 1.0, "factor": 0.8}, lam_adapt={"step": 0.05, "min": 0.1})
    first = build_curriculum(spec, 1000)
    for e in (1.0, 2.0, 3.0):
        first.observe({"roll": e, "pitch": 3 * e, "airspeed": e})
    second = build_curriculum(spec, 1000)
    second.load_state_dict(first.state_dict())
    assert second.params(0) == first.params(0) != build_curriculum(spec, 1000).params(0)
    with pytest.raises(ValueError, match="reward.schedule.name: the checkpoint's curriculum is 'gated'"):
        build_curriculum(reward(name="linear", end_mu=END), 1000).load_state_dict(first.state_dict())
    assert isinstance(first, Curriculum)


@pytest.mark.parametrize("schedule,message", [
    ({"name": "cosine"}, "reward.schedule.name: unknown 'cosine' (allowed: constant, linear, exponential, gated)"),
    ({"end_mu": END}, "reward.schedule.name: unknown 'None'"),
    ({"name": "linear", "end_mu": {"roll": 1.0}}, "reward.schedule.end_mu: needs exactly roll, pitch, airspeed"),
    ({"name": "linear", "end_mu": {**END, "pitch": 0.0}}, "reward.schedule.end_mu.pitch must be in (0, mu.pitch=25.0]"),
    ({"name": "linear", "end_mu": END, "span": [0.3, 0.3]}, "reward.schedule.span"),
    ({"name": "linear", "end_mu": END, "span": [0.0, 1.5]}, "reward.schedule.span"),
    ({"name": "gated", "end_mu": END, "gate": {"fractoin": 0.5}},
     "reward.schedule.gate: unknown ['fractoin'] (allowed: factor, fraction)"),
    ({"name": "gated", "end_mu": END, "gate": {"fraction": 0.0}}, "reward.schedule.gate.fraction must be > 0 (got 0.0)"),
    ({"name": "gated", "end_mu": END, "gate": {"factor": 0.0}}, "reward.schedule.gate.factor must be in (0, 1) (got 0.0)"),
    ({"name": "gated", "end_mu": END, "gate": {"factor": 1.0}}, "reward.schedule.gate.factor must be in (0, 1) (got 1.0)"),
    ({"name": "linear", "end_mu": END, "lam_adapt": {"step": -0.1}},
     "reward.schedule.lam_adapt: step, min and above must be >= 0 (got -0.1, 0.1, 0)"),
    ({"name": "linear", "end_mu": END, "lam_adapt": {"step": 0.1, "min": -0.1}},
     "reward.schedule.lam_adapt: step, min and above must be >= 0 (got 0.1, -0.1, 0)"),
    ({"name": "linear", "end_mu": END, "lam_adapt": {"step": 0.1, "above": -1}},
     "reward.schedule.lam_adapt: step, min and above must be >= 0 (got 0.1, 0.1, -1)"),
    ({"name": "linear", "end_mu": {**END, "roll": 60.0}}, "reward.schedule.end_mu.roll must be in (0, mu.roll=50.0]"),
    ({"name": "linear", "end_mu": END, "span": [0.5, 0.2]}, "reward.schedule.span"),
    ({"name": "gated", "end_mu": END, "gate": {"factor": 1.5}}, "reward.schedule.gate.factor"),
    ({"name": "linear", "end_mu": END, "speed": 1},
     "reward.schedule: unknown ['speed'] (allowed: name, lam_adapt, end_mu, gate, span)"),
    ({"name": "linear", "end_mu": END, "lam_adapt": {"stp": 1}},
     "reward.schedule.lam_adapt: unknown ['stp'] (allowed: above, min, step)"),
])
def test_bad_schedules_name_the_key(schedule, message):
    with pytest.raises(ValueError) as err:
        build_curriculum(reward(**schedule), 1000)
    assert message in str(err.value) and "\n" not in str(err.value)
