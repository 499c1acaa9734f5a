"""hydro_nav_policy.statistics: Student-t intervals and the exact McNemar test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydro_nav_policy.statistics import (
    mcnemar_p,
    mean_ci,
    paired_sr_difference,
    scenario_flip_test,
)


def test_mean_ci_is_the_student_t_half_width():
    # t(0.975, 1) = 12.7062, t(0.975, 4) = 2.7764 (printed tables)
    m, h = mean_ci([0.4, 0.5])
    assert m == pytest.approx(0.45) and h == pytest.approx(12.7062 * 0.0707107 / math.sqrt(2),
                                                           rel=1e-4)
    values = [1.0, 2.0, 4.0, 8.0, 16.0]
    m, h = mean_ci(values)
    assert h == pytest.approx(2.7764 * np.std(values, ddof=1) / math.sqrt(5), rel=1e-4)
    # beyond any printed table: df = 99, t = 1.9842
    m, h = mean_ci(np.arange(100.0))
    assert h == pytest.approx(1.9842 * np.std(np.arange(100.0), ddof=1) / 10.0, rel=1e-4)
    _, h90 = mean_ci(values, level=0.90)
    assert h90 == pytest.approx(2.1318 * np.std(values, ddof=1) / math.sqrt(5), rel=1e-4)


def test_mean_ci_leaves_out_missing_values_and_states_a_bad_level():
    assert mean_ci([3.0, None, math.nan]) == (3.0, 0.0)
    m, h = mean_ci([None, math.inf])
    assert math.isnan(m) and math.isnan(h)
    with pytest.raises(ValueError, match=r'level: 1\.5 is outside the allowed range \(0, 1\)'):
        mean_ci([1.0, 2.0], level=1.5)


@pytest.mark.parametrize(('only_a', 'only_b'), [(4, 0), (0, 4), (3, 7), (10, 2), (5, 5), (1, 0)])
def test_mcnemar_p_is_the_two_sided_binomial_tail(only_a, only_b):
    n = only_a + only_b
    tail = sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2**n
    assert mcnemar_p(only_a, only_b) == pytest.approx(min(1.0, 2.0 * tail), rel=1e-12)


def test_mcnemar_p_without_discordant_pairs_is_one_and_negative_counts_raise():
    assert mcnemar_p(0, 0) == 1.0
    with pytest.raises(ValueError, match='only_a, only_b'):
        mcnemar_p(-1, 3)


def test_the_paired_difference_pools_seeds_and_brackets_the_difference():
    rng = np.random.default_rng(5)
    a = (rng.random((3, 200)) < 0.7).astype(float)
    b = (rng.random((3, 200)) < 0.5).astype(float)
    d = paired_sr_difference(a, b)
    assert d.diff == pytest.approx(a.mean() - b.mean())
    assert d.low < d.diff < d.high and d.low > 0.0  # a 0.2 difference on 600 pairs is clear
    # the interval is about the normal one of the per-scenario differences
    per = a.mean(0) - b.mean(0)
    half = 1.96 * per.std(ddof=1) / math.sqrt(per.size)
    assert d.high - d.low == pytest.approx(2 * half, rel=0.15)
    # the discordant pairs of all three seed pairs, and their exact test
    assert d.only_a == int(((a == 1) & (b == 0)).sum()) and d.seeds == 3
    assert d.p == mcnemar_p(d.only_a, d.only_b) and d.p < 1e-6
    # seeded: the same interval again; no difference: an interval around 0
    assert paired_sr_difference(a, b) == d
    same = paired_sr_difference(a, (rng.random((3, 200)) < 0.7).astype(float))
    assert same.low < 0.0 < same.high and same.p > 0.05


def test_the_paired_difference_of_identical_methods_is_exactly_zero():
    a = np.array([[1, 0, 1, 1], [0, 0, 1, 1]])
    d = paired_sr_difference(a, a)
    assert (d.diff, d.low, d.high, d.only_a, d.only_b, d.p) == (0.0, 0.0, 0.0, 0, 0, 1.0)


@pytest.mark.parametrize(('a', 'b', 'message'), [
    (np.ones((2, 3)), np.ones((1, 3)), 'equal non-empty'),
    (np.full((1, 3), 0.5), np.ones((1, 3)), 'must be 0 or 1'),
])
def test_the_paired_difference_refuses_bad_input(a, b, message):
    with pytest.raises(ValueError, match=message):
        paired_sr_difference(a, b)


def test_the_flip_test_takes_the_scenario_as_its_unit():
    base = np.array([1, 0, 0, 0, 1, 0], float)
    seeds = np.array([[1, 1, 1, 0, 1, 0], [1, 1, 1, 0, 0, 0], [1, 1, 1, 1, 1, 0]], float)
    ahead, behind, p = scenario_flip_test(seeds, np.tile(base, (3, 1)))
    # per scenario: 0, +1, +1, +1/3, -1/3, 0 (sum 2); a flip's sum is as far from zero when
    # the two 1s keep one sign and the thirds do not both oppose it: 6 of 16 patterns
    assert (ahead, behind) == (3, 1) and p == pytest.approx(6 / 16)
    # summed over the seeds, the discordant pairs would count 7 against 1: a smaller p
    assert paired_sr_difference(seeds, np.tile(base, (3, 1))).p < p
    # one seed: McNemar's test
    assert scenario_flip_test(seeds[:1], base[None]) == (2, 0, mcnemar_p(2, 0))
    assert scenario_flip_test(base[None], base[None]) == (0, 0, 1.0)
    with pytest.raises(ValueError, match='equal non-empty'):
        scenario_flip_test(seeds, base[None])
