"""The benchmark's verdict statistics against independent references: a percentile
bootstrap worked out by hand on two values, the coverage of the intervals on synthetic
normal data with a known mean and ratio, the tail by its definition, the gap share."""

from __future__ import annotations

import numpy as np
import pytest

from capsule_gym.studies import benchmark_stats as bs


def test_percentile_bootstrap_on_two_values_by_hand() -> None:
    """Two paired values: a resample is (1,1), (1,2), (2,1) or (2,2), so the resampled mean
    takes x1, (x1+x2)/2 or x2 with chances 1/4, 1/2, 1/4, and the 2.5 / 97.5 percentiles
    are x1 and x2; a ratio of means takes x1/y1, (x1+x2)/(y1+y2) or x2/y2, so its interval
    runs from the smaller to the larger of the two single ratios."""
    s = bs.summary([2.0, 5.0])
    assert s["mean"] == 3.5 and s["mean_ci"] == pytest.approx((2.0, 5.0))
    r = bs.paired_ratio([1.0, 3.0], [4.0, 2.0])
    assert r["ratio"] == pytest.approx(4.0 / 6.0)
    assert r["ci"] == pytest.approx((0.25, 1.5))
    assert bs.summary([2.0])["mean_ci"] is None  # no interval from one value


def test_tail_is_the_mean_of_the_worst_fifth() -> None:
    assert [bs.tail_count(n) for n in (1, 4, 5, 6, 10, 20, 30)] == [1, 1, 1, 2, 2, 4, 6]
    assert bs.tail_mean(np.arange(1.0, 11.0)) == pytest.approx(9.5)  # (9 + 10) / 2
    x = np.array([3.0, 9.0, 1.0, 7.0, 5.0] * 6)  # 30 values: the worst 6 are the six 9s
    assert bs.summary(x)["tail"] == pytest.approx(9.0) and bs.summary(x)["worst"] == 9.0


def test_intervals_cover_the_true_mean_and_ratio_about_95_percent_of_the_time() -> None:
    """On 300 synthetic data sets of 30 normal values (true mean 1.0) and paired values
    (true ratio of means 0.8), the 95 % intervals hold the true value in 88-99 % of the sets
    (a binomial 95 % band around the percentile bootstrap's ~93-95 % at n = 30)."""
    rng = np.random.default_rng(7)
    hit_mean = hit_ratio = 0
    sets = 300
    for _ in range(sets):
        x = rng.normal(1.0, 0.3, 30)
        y = 0.8 * rng.normal(1.0, 0.2, 30) + 0.1 * (x - 1.0)  # E[y] = 0.8, paired with x
        lo, hi = bs.summary(x, n_resamples=999)["mean_ci"]
        hit_mean += lo <= 1.0 <= hi
        rlo, rhi = bs.paired_ratio(y, x, n_resamples=999)["ci"]
        hit_ratio += rlo <= 0.8 <= rhi
    assert 0.88 <= hit_mean / sets <= 0.99, hit_mean / sets
    assert 0.88 <= hit_ratio / sets <= 0.99, hit_ratio / sets


def test_intervals_are_reproducible() -> None:
    x = np.random.default_rng(3).normal(1.0, 0.3, 20)
    assert bs.summary(x) == bs.summary(x)
    assert bs.paired_ratio(x, x[::-1], "tail") == bs.paired_ratio(x, x[::-1], "tail")


def test_gap_closed_by_its_definition() -> None:
    start, ref = [4.0, 6.0, 5.0], [1.0, 1.0, 1.0]
    assert bs.gap_closed(start, start, ref)["share"] == pytest.approx(0.0)
    assert bs.gap_closed(ref, start, ref)["share"] == pytest.approx(1.0)
    g = bs.gap_closed([3.0, 3.0, 3.0], start, ref)  # (5 - 3) / (5 - 1)
    assert g["share"] == pytest.approx(0.5) and g["ci"][0] <= 0.5 <= g["ci"][1]
    assert bs.gap_closed([], [], [])["share"] is None


def test_beats_needs_every_upper_bound_below_one_and_no_extra_endings() -> None:
    good = {"ratio": 0.8, "ci": (0.7, 0.95)}
    edge = {"ratio": 0.9, "ci": (0.8, 1.01)}
    assert bs.beats(set(), set(), [good, good])
    assert not bs.beats(set(), set(), [good, edge])
    assert not bs.beats({3}, set(), [good])  # ended a draw the rival ran through
    assert bs.beats({3}, {3, 4}, [good])  # the rival ended it too
    assert not bs.beats(set(), set(), [{"ratio": None, "ci": None}])
