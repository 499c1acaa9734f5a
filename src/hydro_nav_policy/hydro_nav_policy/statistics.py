"""Statistics of results files: a mean with its Student-t confidence interval, exact McNemar,
and a paired SR difference pooled over seeds.

All come from scipy.stats (``t.ppf`` for the t quantile, ``binomtest`` for the exact binomial
test, ``bootstrap`` for the BCa interval); this module only states how the results tables use
them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy import stats


def mean_ci(values: Iterable[float | None], level: float = 0.95) -> tuple[float, float]:
    """(mean, half-width of the two-sided ``level`` Student-t interval) of the finite values;
    half-width 0 for a single value, (nan, nan) for none. ``None`` and non-finite values are
    left out."""
    if not 0.0 < level < 1.0:
        raise ValueError(f'level: {level!r} is outside the allowed range (0, 1)')
    arr = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if arr.size == 0:
        return math.nan, math.nan
    if arr.size == 1:
        return float(arr[0]), 0.0
    t = float(stats.t.ppf(0.5 + level / 2.0, arr.size - 1))
    return float(arr.mean()), float(t * arr.std(ddof=1) / math.sqrt(arr.size))


def mcnemar_p(only_a: int, only_b: int) -> float:
    """Exact two-sided McNemar p of a paired comparison: the binomial test of ``only_a``
    successes of one method alone out of ``only_a + only_b`` discordant pairs at 1/2; 1 when
    there is no discordant pair."""
    if only_a < 0 or only_b < 0:
        raise ValueError(f'only_a, only_b: counts must be >= 0, got {only_a}, {only_b}')
    n = only_a + only_b
    if n == 0:
        return 1.0
    return float(stats.binomtest(only_a, n, 0.5, alternative='two-sided').pvalue)


def seed_scenario_pair(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a``, ``b`` as float arrays, or ValueError unless they are equal, non-empty
    (seeds, scenarios) arrays."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.ndim != 2 or a.shape != b.shape or a.size == 0:
        raise ValueError(f'a, b: equal non-empty (seeds, scenarios) arrays, got {a.shape} '
                         f'and {b.shape}')
    return a, b


def scenario_flip_test(a: np.ndarray, b: np.ndarray, resamples: int = 9999,
                       seed: int = 0) -> tuple[int, int, float]:
    """(scenarios where A is ahead, where B is, two-sided p) of the paired permutation test
    over scenarios: each scenario's SR difference (its successes averaged over the seeds
    first) keeps or flips its sign, and p is the share of flips whose mean difference is at
    least as far from zero as the observed one (``scipy.stats.permutation_test``, exact when
    the scenarios allow, else ``resamples`` flips seeded by ``seed``). ``a``, ``b``: (seeds,
    scenarios) successes, as ``paired_sr_difference``'s. For a method whose seeds all meet one
    run of B (a baseline plays each scenario once) the seeds' discordant pairs at a scenario
    are not independent (B's one outcome points them the same way), so the scenario is the
    unit; the statistic is the interval's, the mean; with one seed it is McNemar's test."""
    a, b = seed_scenario_pair(a, b)
    per_scenario = a.mean(axis=0) - b.mean(axis=0)
    ahead, behind = int((per_scenario > 0).sum()), int((per_scenario < 0).sum())
    if ahead + behind == 0:
        return 0, 0, 1.0
    test = stats.permutation_test((per_scenario,), np.mean, permutation_type='samples',
                                  n_resamples=resamples, alternative='two-sided',
                                  rng=np.random.default_rng(seed))
    return ahead, behind, float(min(1.0, test.pvalue))


@dataclass(frozen=True)
class PairedDifference:
    """Method A against method B on the same scenarios, pooled over seed pairs."""

    diff: float       # SR of A minus SR of B (each averaged over its seeds and the scenarios)
    low: float        # the two-sided interval of ``diff`` (BCa bootstrap over scenarios)
    high: float
    only_a: int       # discordant pairs over all seed pairs: A succeeded, B did not
    only_b: int       # B succeeded, A did not
    p: float          # exact McNemar p of the pooled discordant pairs
    seeds: int        # seed pairs
    scenarios: int


def paired_sr_difference(a: np.ndarray, b: np.ndarray, level: float = 0.95,
                         resamples: int = 9999, seed: int = 0) -> PairedDifference:
    """A's SR minus B's with its ``level`` interval and a pooled McNemar test.

    ``a``, ``b``: (seeds, scenarios) successes (0/1); row s of A is paired with row s of B
    (the same training seed of two variants), column k is the same scenario in both. The
    difference averages each scenario over the seeds first; its interval is scipy's BCa
    bootstrap resampling the scenarios (the seeds are the ones trained: a fixed effect),
    seeded by ``seed``; a difference that is the same in every scenario has that value as
    its interval. The test is the exact McNemar test of the discordant pairs summed over the
    seed pairs (stratified by seed: under no difference each discordant pair is a fair coin
    in every stratum).
    """
    a, b = seed_scenario_pair(a, b)
    if not (np.isin(a, (0.0, 1.0)).all() and np.isin(b, (0.0, 1.0)).all()):
        raise ValueError('a, b: successes must be 0 or 1')
    if not 0.0 < level < 1.0:
        raise ValueError(f'level: {level!r} is outside the allowed range (0, 1)')
    per_scenario = a.mean(axis=0) - b.mean(axis=0)
    diff = float(per_scenario.mean())
    if np.ptp(per_scenario) == 0.0 or per_scenario.size < 2:
        low = high = diff
    else:
        ci = stats.bootstrap((per_scenario,), np.mean, n_resamples=resamples,
                             confidence_level=level, method='BCa',
                             rng=np.random.default_rng(seed)).confidence_interval
        low, high = float(ci.low), float(ci.high)
    only_a = int(((a == 1) & (b == 0)).sum())
    only_b = int(((a == 0) & (b == 1)).sum())
    return PairedDifference(diff, low, high, only_a, only_b, mcnemar_p(only_a, only_b),
                            seeds=a.shape[0], scenarios=a.shape[1])
