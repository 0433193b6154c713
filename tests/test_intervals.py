"""Wilson intervals against published values, and verdicts that need the intervals apart."""
import pytest

from fwexp.eval.intervals import Rate, compare, wilson


@pytest.mark.parametrize("k, n, low, high", [
    # Newcombe (1998), Statistics in Medicine 17:857, Table I, method 3 (the score interval)
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_matches_newcombes_table(k, n, low, high):
    assert wilson(k, n) == pytest.approx((low, high), abs=5e-5)


def test_wilson_is_symmetric_and_never_degenerate_at_the_bounds():
    low, high = wilson(30, 30)
    assert high == 1.0 and low == pytest.approx(1 - wilson(0, 30)[1]) and low < 0.9
    assert wilson(9, 10) == pytest.approx(tuple(1 - x for x in reversed(wilson(1, 10))))


@pytest.mark.parametrize("k, n", [(-1, 10), (11, 10), (0, 0)])
def test_wilson_refuses_what_is_no_count(k, n):
    with pytest.raises(ValueError, match=r"^wilson: need 0 <= successes"):
        wilson(k, n)


def test_rates_pool_the_flights_and_spread_the_seeds():
    rate = Rate.of([0.79, 0.95, 0.95], [100, 100, 100])
    assert rate.successes == (79, 95, 95) and rate.pooled == pytest.approx(269 / 300)
    assert rate.interval == pytest.approx(wilson(269, 300))
    assert rate.mean_std == pytest.approx((0.8967, 0.0924), abs=1e-4)
    assert rate.text() == "90 ± 9 [86, 93]"
    assert Rate.of([1.0], [4]).text() == "100 [51, 100]"  # one seed: no spread to show


def test_a_verdict_needs_both_intervals_apart():
    pid = Rate.of([0.95], [100])
    assert compare(Rate.of([0.70], [100]), pid) == "contradicted"
    assert compare(pid, Rate.of([0.70], [100])) == "supported"
    assert compare(Rate.of([0.91], [100]), pid) == "not resolved"  # 4 points in 100 flights
    # 47 against 33 % of 30 flights (docs/PAPER.md C3, elevator x0.1): inside the binomial error
    assert compare(Rate.of([14 / 30], [30]), Rate.of([10 / 30], [30])) == "not resolved"
    # apart over the pooled flights, not over the seeds: one seed far from the others
    spread = Rate.of([0.99, 0.99, 0.75], [300, 300, 300])
    steady = Rate.of([0.80, 0.80, 0.80], [300, 300, 300])
    assert spread.interval[0] > steady.interval[1] and compare(spread, steady) == "not resolved"
