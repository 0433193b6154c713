"""The feasibility labels of evaluate's flights (fwexp.eval.outputs.label_feasibility): a
segment is checked against the envelope held at every bank up to its largest |roll| setpoint."""
import numpy as np
import pytest

from fwexp.envs.channels import SETPOINT_KEYS
from fwexp.eval import outputs, rollout
from fwexp.sim.envelope import envelope


def flight(segments, n=50):
    """A flight whose setpoint rows follow ``segments`` [(roll, pitch, airspeed), ...], n samples each."""
    sp = np.concatenate([np.tile(seg, (n, 1)) for seg in segments]).astype(float)
    return rollout.EpisodeResult(0, "x", 1, None, np.arange(len(sp)) * 0.01, np.zeros((len(sp), 3)), sp,
                                 np.zeros((len(sp) - 1, 3)), tuple(range(0, len(sp), n)),
                                 state_names=SETPOINT_KEYS, action_names=("a", "e", "t"))


def test_a_left_bank_is_labelled_like_the_same_right_bank():
    # X8 at 1000 m, 20 m/s, the lowest holdable pitch: -2.180 deg wings level, -2.136 at 15 deg of
    # bank, -2.079 at 30 (the envelopes, checked first). A 20 deg bank is checked up to 30 deg
    # (15-deg steps, rounded up), so -2.10 deg holds wings level and not in a 20 deg turn, either way.
    lows = [envelope("x8", 1000.0, 500, bank).pitch_range(20.0)[0] for bank in (0.0, 15.0, 30.0)]
    assert lows == pytest.approx([-2.180, -2.136, -2.079], abs=0.001)
    right, left, level = flight([(20, -2.10, 20)]), flight([(-20, -2.10, 20)]), flight([(0, -2.10, 20)])
    mixed = flight([(-20, 5, 20), (-20, -2.10, 20), (-5, -2.10, 20), (-29, -2.10, 20)])
    outputs.label_feasibility([right, left, level, mixed], "x8", 1000.0, 500)
    assert right.summary["segments_feasible"] == left.summary["segments_feasible"] == (False,)
    assert level.summary["segments_feasible"] == (True,)
    # -5 deg is checked at 15 deg of bank (-2.136 < -2.10: holds), -29 at 30 (does not)
    assert mixed.summary["segments_feasible"] == (True, False, True, False)
    assert (left.summary["infeasible_segments"], mixed.summary["infeasible_segments"]) == (1, 2)


def test_a_segment_is_checked_at_its_largest_bank_of_either_sign():
    # a moving roll setpoint from +10 to -20: its largest |roll| is 20, checked up to 30 deg of bank
    sp = np.column_stack([np.linspace(10.0, -20.0, 60), np.full(60, -2.10), np.full(60, 20.0)])
    r = rollout.EpisodeResult(0, "x", 1, None, np.arange(60) * 0.01, np.zeros((60, 3)), sp, np.zeros((59, 3)), (0,),
                              state_names=SETPOINT_KEYS, action_names=("a", "e", "t"))
    outputs.label_feasibility([r], "x8", 1000.0, 500)
    assert r.summary["segments_feasible"] == (False,)
